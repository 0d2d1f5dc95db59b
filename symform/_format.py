"""Number and table formatting shared by every layer's ``format_table`` and the reports.

One rule everywhere: a nonzero value never prints as ``0`` and keeps its sign (a tiny
positive eigenvalue must not look stable), an exact zero prints as ``0``, and values whose
magnitude is below the computation's precision (``zero_below``) print as ``0`` on purpose.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["fmt", "fmt_complex", "fmt_fixed", "fmt_fixed_complex", "fmt_quantity",
           "format_matrix", "format_pairs"]


def fmt(value: float | None, digits: int = 6, *, zero_below: float = 0.0) -> str:
    """``value`` with ``digits`` significant digits (``None`` -> ``-``).

    Parameters
    ----------
    value : float or None
    digits : int
        Significant digits (``%g``: an exponent for small and large magnitudes).
    zero_below : float
        Magnitudes strictly below this print as ``0``: use the precision the value was
        computed to (e.g. a trim residual tolerance), never more than that.
    """
    if value is None:
        return "-"
    value = float(value)
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if value == 0.0 or abs(value) < zero_below:
        return "0"
    text = f"{value:.{max(int(digits), 1)}g}"
    if float(text) == 0.0 or (float(text) > 0) != (value > 0):  # pragma: no cover - defensive
        text = repr(value)
    return text


def fmt_complex(z: complex, digits: int = 6, *, zero_below: float = 0.0) -> str:
    """``-0.37`` or ``-1.2+0.5j`` (each part formatted by :func:`fmt`)."""
    z = complex(z)
    if z.imag == 0.0 or abs(z.imag) < zero_below:
        return fmt(z.real, digits, zero_below=zero_below)
    sign = "+" if z.imag >= 0 else "-"
    return (f"{fmt(z.real, digits, zero_below=zero_below)}{sign}"
            f"{fmt(abs(z.imag), digits, zero_below=zero_below)}j")


def fmt_fixed(x: float, digits: int = 4) -> str:
    """Fixed point for aligned tables: ``-0.3700``; ``1.000e-12`` when fixed point would print
    a nonzero value as 0."""
    x = float(x)
    if x != 0 and abs(x) < 10.0 ** (1 - digits):
        return f"{x:.{digits - 1}e}"
    return f"{x:.{digits}f}"


def fmt_fixed_complex(z: complex, digits: int = 4) -> str:
    """``-0.3700`` or ``-1.2000+0.5000j`` (each part by :func:`fmt_fixed`)."""
    z = complex(z)
    if z.imag == 0:
        return fmt_fixed(z.real, digits)
    sign = "+" if z.imag >= 0 else "-"
    return f"{fmt_fixed(z.real, digits)}{sign}{fmt_fixed(abs(z.imag), digits)}j"


def fmt_quantity(value: float | None, unit: str, digits: int = 6, *,
                 zero_below: float = 0.0) -> str:
    """A value with its unit: ``1.5 m/s``, ``0.0820 1/s`` (``-`` for ``None``)."""
    if value is None:
        return "-"
    text = fmt(value, digits, zero_below=zero_below)
    return f"{text} {unit}" if unit else text


def format_matrix(name: str, M: Any, rows: Sequence[str], cols: Sequence[str], *,
                  digits: int = 6, zero_below: float = 0.0) -> str:
    """A labelled, right-aligned text table of a matrix (row names x column names)."""
    values = np.atleast_2d(np.asarray(M))
    cells = [[fmt_complex(v, digits, zero_below=zero_below) if np.iscomplexobj(values)
              else fmt(v, digits, zero_below=zero_below) for v in row] for row in values]
    width = max([len(str(c)) for c in cols] + [len(c) for r in cells for c in r] + [1])
    label = max([len(str(r)) for r in rows] + [len(name)])
    lines = [f"{name:<{label}}  " + "  ".join(f"{c:>{width}}" for c in cols)]
    for r, row in zip(rows, cells):
        lines.append(f"{r:<{label}}  " + "  ".join(f"{c:>{width}}" for c in row))
    return "\n".join(lines)


def format_pairs(pairs: Mapping[str, Any] | Iterable[tuple[str, Any]], *,
                 title: str | None = None, indent: int = 2) -> str:
    """Aligned ``key: value`` lines (values already formatted or formatted with :func:`fmt`)."""
    items = list(pairs.items() if isinstance(pairs, Mapping) else pairs)
    width = max((len(k) for k, _ in items), default=0)
    pad = " " * (indent if title else 0)
    lines = [title] if title else []
    for key, value in items:
        if isinstance(value, float):
            value = fmt(value)
        lines.append(f"{pad}{key + ':':<{width + 1}} {value}")
    return "\n".join(lines)
