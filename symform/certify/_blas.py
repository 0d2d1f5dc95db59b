"""Run small dense linear algebra single-threaded.

The certificates work on many tiny matrices (5x5 to ~100x100); multi-threaded BLAS only adds
thread synchronisation overhead there (timings: benchmarks/RESULTS.md).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import TypeVar

from symform.fleet.linalg import single_threaded_blas

__all__ = ["small_blas"]

T = TypeVar("T", bound=Callable)


def small_blas(fn: T) -> T:
    """Decorator: call ``fn`` inside :func:`symform.fleet.linalg.single_threaded_blas`."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with single_threaded_blas():
            return fn(*args, **kwargs)

    return wrapper  # type: ignore[return-value]
