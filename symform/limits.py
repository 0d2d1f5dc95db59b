"""Resource limits known before the work starts.

Every layer that allocates in proportion to its input (simulation samples, the dense
monolithic LMI, fleet arrays, sweep parameter lists, worker processes) estimates the
cost first and refuses, with a :class:`ResourceLimitError` that names the limit and
how to raise it, instead of letting the kernel or an allocator kill the process.

The memory budget is, in order of precedence:

1. an explicit value set with :func:`set_max_memory` (the CLI's ``--max-memory``),
2. the ``SYMFORM_MAX_MEMORY`` environment variable (bytes, or with a ``K``/``M``/``G``/``T``
   suffix, powers of 1024),
3. :data:`DEFAULT_MEMORY_FRACTION` of the physical memory.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from contextlib import contextmanager

from symform.errors import ResourceLimitError, SpecError

__all__ = [
    "DEFAULT_MEMORY_FRACTION",
    "MEMORY_ENV",
    "physical_memory",
    "max_memory",
    "set_max_memory",
    "memory_limit",
    "parse_size",
    "format_size",
    "check_memory",
    "check_count",
    "cpu_count",
    "cap_workers",
]

#: Fraction of the physical memory that one symform computation may plan to use.
DEFAULT_MEMORY_FRACTION = 0.5
#: Environment variable that overrides the memory budget.
MEMORY_ENV = "SYMFORM_MAX_MEMORY"

_UNITS = {"": 1, "B": 1, "K": 1024, "M": 1024**2, "G": 1024**3, "T": 1024**4}
_override: int | None = None


def physical_memory() -> int:
    """Physical memory of this machine in bytes (a conservative 4 GiB when unknown)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - exotic platforms
        return 4 * 1024**3


def parse_size(text: str | int | float, *, what: str = "memory size") -> int:
    """Parse ``'512M'``, ``'2G'``, ``'1.5G'`` or a number of bytes into bytes.

    Raises
    ------
    SpecError
        When the text is not a positive size.
    """
    if isinstance(text, bool):
        raise SpecError(f"{what} must be a size such as '2G' or a number of bytes, got {text!r}")
    if isinstance(text, (int, float)):
        value = float(text)
    else:
        match = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([KMGTB]?)i?B?\s*",
                             str(text), flags=re.IGNORECASE)
        if match is None:
            raise SpecError(f"{what} must be a size such as '512M', '2G' or a number of bytes, "
                            f"got {str(text)[:40]!r}")
        value = float(match.group(1)) * _UNITS[match.group(2).upper()]
    if not (value >= 1) or value != value or value == float("inf"):
        raise SpecError(f"{what} must be a positive finite size, got {str(text)[:40]!r}")
    return int(value)


def format_size(nbytes: float) -> str:
    """``1536`` -> ``'1.5 KiB'``: a size for messages."""
    value = float(nbytes)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(value) < 1024 or unit == "PiB":
            return f"{value:.0f} {unit}" if unit == "B" else f"{value:.3g} {unit}"
        value /= 1024
    return f"{value:.3g} PiB"  # pragma: no cover


def max_memory() -> int:
    """The memory budget in bytes (see the module docstring for its precedence)."""
    if _override is not None:
        return _override
    env = os.environ.get(MEMORY_ENV)
    if env:
        return parse_size(env, what=MEMORY_ENV)
    return int(DEFAULT_MEMORY_FRACTION * physical_memory())


def set_max_memory(limit: str | int | None) -> None:
    """Set (or with ``None`` clear) the process-wide memory budget."""
    global _override
    _override = None if limit is None else parse_size(limit, what="--max-memory")


@contextmanager
def memory_limit(limit: str | int | None) -> Iterator[None]:
    """Temporarily set the memory budget (``None`` leaves it unchanged)."""
    global _override
    previous = _override
    if limit is not None:
        set_max_memory(limit)
    try:
        yield
    finally:
        _override = previous


def check_memory(nbytes: float, what: str, *, hint: str = "") -> None:
    """Refuse work whose planned allocation ``nbytes`` exceeds the memory budget.

    Parameters
    ----------
    nbytes : float
        Estimated peak allocation of the work, in bytes.
    what : str
        What would be allocated, for the message (``"the dense monolithic LMI (F_c 40x40)"``).
    hint : str
        How to make the work smaller (``"use --method composite"``); the way to raise the
        budget is always added.

    Raises
    ------
    ResourceLimitError
    """
    limit = max_memory()
    if not (nbytes <= limit):  # also refuses NaN estimates
        advice = f"{hint}, or " if hint else ""
        raise ResourceLimitError(
            f"{what} needs about {format_size(nbytes)}, more than the memory limit of "
            f"{format_size(limit)}: {advice}raise the limit with --max-memory or "
            f"{MEMORY_ENV} (e.g. {MEMORY_ENV}=8G)"
        )


def check_count(count: float, limit: float, what: str, *, hint: str = "") -> None:
    """Refuse a count (steps, runs, vehicles) above ``limit`` before any work starts."""
    if not (count <= limit):
        advice = f": {hint}" if hint else ""
        raise ResourceLimitError(f"{what} is {count:.3g}, above the limit of {limit:.3g}{advice}")


def cpu_count() -> int:
    """CPUs this process may use (its affinity mask where the platform has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


def cap_workers(workers: int, *, remote: bool = False) -> tuple[int, str | None]:
    """Cap a local worker count at the CPU count.

    Returns
    -------
    (int, str or None)
        The number of workers to start and a note when it was capped. With
        ``remote=True`` (an existing cluster) nothing is started locally and the
        request is returned unchanged.
    """
    if remote:
        return workers, None
    cpus = cpu_count()
    if workers > cpus:
        return cpus, (f"--workers {workers} capped at the {cpus} CPUs of this machine "
                      "(point --scheduler at a cluster for more)")
    return workers, None
