"""Argument checks and warning capture shared by the certify entry points.

**The decay-rate rule.** A requested decay rate ``alpha`` must be a finite real number
``> 0``: ``alpha <= 0`` is refused with a one-line :class:`CertifySpecError` before any work
starts (a Lyapunov function with ``V_dot <= -2 alpha V`` for ``alpha < 0`` allows growth and
proves nothing about stability; ``alpha = 0`` proves no rate either). ``alpha=None`` (the
default) maximises the decay rate. Whatever the path, ``certified`` is only ever true with a
verified decay rate ``> 0`` (:class:`symform.certify.certificate.Certificate` refuses
anything else).
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable
from typing import Any, TypeVar

import scipy.sparse as sps

from symform._checks import as_real, as_real_array, describe, one_line
from symform.errors import CertificateError, InputTypeError, ResourceLimitError, SpecError

__all__ = ["CertifySpecError", "CertifyTypeError", "CertifyResourceError", "check_alpha",
           "check_matrix", "check_name", "one_line", "captured_warnings", "as_closed_loop"]

T = TypeVar("T", bound=Callable)


class CertifySpecError(SpecError, CertificateError):
    """A certify argument has a bad value (also a :class:`CertificateError`, as before)."""


class CertifyTypeError(InputTypeError, CertificateError):
    """A certify argument has the wrong type (also a :class:`CertificateError`)."""


class CertifyResourceError(ResourceLimitError, CertificateError):
    """A certificate refused before it started: too large for the memory budget or the cap."""


def check_alpha(alpha: Any, where: str = "certify") -> float | None:
    """Validate a requested decay rate: ``None`` or a finite real ``> 0`` (see module doc)."""
    if alpha is None:
        return None
    try:
        value = as_real(alpha, "alpha", error=CertifySpecError)
    except InputTypeError as exc:
        raise CertifyTypeError(f"{where}: {exc}") from None
    if not value > 0:
        raise CertifySpecError(
            f"{where}: alpha = {value!r} is not a decay rate: it must be > 0, since a "
            "certificate at alpha <= 0 proves nothing about stability; give alpha > 0 or "
            "omit it to maximise the certified decay rate")
    return value


def check_name(value: Any, name: str, allowed: tuple[str, ...]) -> str:
    """A case-insensitive choice among ``allowed`` (a string, never anything else)."""
    if not isinstance(value, str):
        raise CertifyTypeError(f"{name} must be a string, one of {', '.join(allowed)}; "
                               f"got {describe(value)}")
    key = value.lower()
    if key not in allowed:
        raise CertifySpecError(f"unknown {name} {value!r}; use one of {', '.join(allowed)}")
    return key


def check_matrix(value: Any, name: str = "F_c"):
    """A real, finite, non-empty square matrix (dense array or scipy.sparse), else an error."""
    try:
        if sps.issparse(value):
            as_real_array(value.data, name, shape=None, error=CertifySpecError)
            shape, out = value.shape, value
        else:
            out = as_real_array(value, name, shape=None, error=CertifySpecError)
            shape = out.shape
    except InputTypeError as exc:
        if isinstance(exc, CertificateError):
            raise
        raise CertifyTypeError(str(exc)) from None
    if len(shape) != 2 or shape[0] != shape[1] or shape[0] == 0:
        raise CertifySpecError(f"{name} must be a non-empty square matrix, got shape "
                               f"{tuple(shape)}; pass the closed-loop matrix A + B K")
    return out


def captured_warnings(fn: T) -> T:
    """Run ``fn`` with every warning captured (none reaches stderr).

    The captured messages (one line each, deduplicated) go to ``extras["warnings"]`` of a
    returned certificate; a negative certificate's reason mentions them.
    """

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = fn(*args, **kwargs)
        texts = list(dict.fromkeys(f"{w.category.__name__}: {one_line(w.message)}"
                                   for w in caught))
        if texts and hasattr(result, "with_warnings"):
            result = result.with_warnings(texts)
        return result

    return wrapper  # type: ignore[return-value]


def as_closed_loop(closed_loop: Any):
    """The :class:`~symform.fleet.closed_loop.ClosedLoopFleet` to certify.

    Accepts a ``ClosedLoopFleet`` (``design(fleet).closed_loop``, or
    ``ClosedLoopFleet.from_blocks(...)`` for numpy blocks) or a ``Design`` (its
    ``closed_loop``); anything else is a :class:`CertifyTypeError`.
    """
    from symform.fleet.closed_loop import ClosedLoopFleet
    from symform.fleet.lqr import Design

    if isinstance(closed_loop, Design):
        closed_loop = closed_loop.closed_loop
    if isinstance(closed_loop, ClosedLoopFleet):
        return closed_loop
    raise CertifyTypeError(
        f"cannot certify a {type(closed_loop).__name__}; pass a ClosedLoopFleet "
        "(design(fleet).closed_loop, or ClosedLoopFleet.from_blocks(leader, followers, "
        "couplings)), or a matrix with method='monolithic'")
