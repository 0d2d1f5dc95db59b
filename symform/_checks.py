"""Argument checks shared by every public door (API, spec keys, CLI).

Each check accepts Python and NumPy scalars alike, refuses strings, booleans and
complex values where a real number belongs, and raises an :class:`InputTypeError`
(wrong type) or a :class:`SpecError` (right type, value out of range) whose message
names the argument and its documented range. The error class can be chosen by the
caller (e.g. :class:`ModelError` for vehicle data).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from symform.errors import InputTypeError, SpecError, SymformError

__all__ = ["as_int", "as_real", "as_real_array", "check_options", "describe", "one_line"]


def describe(value: Any, limit: int = 40) -> str:
    """A short one-line ``repr`` of a value for an error message (never a whole file or array)."""
    text = " ".join(repr(value).split())  # an ndarray's repr spans several lines
    return text if len(text) <= limit else text[: limit - 3] + "..."


def one_line(text: object, limit: int | None = None) -> str:
    """``text`` (or an exception's message) on one line: every run of whitespace, newlines
    included, becomes one space; cut to ``limit`` characters with ``...`` if given."""
    out = " ".join(str(text).split())
    if limit is not None and len(out) > limit:
        out = out[: max(limit - 3, 0)] + "..."
    return out


def _range_text(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo:g}"
    if hi is not None:
        return f"{'<' if hi_open else '<='} {hi:g}"
    return "finite"


def as_int(value: Any, name: str, *, minimum: int | None = None, maximum: int | None = None,
           error: type[SymformError] = SpecError) -> int:
    """``value`` as a Python ``int`` (``int`` or NumPy integer; not bool, float or str)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Integral,)):
        raise InputTypeError(f"{name} must be an integer, got {describe(value)}")
    result = int(value)
    if (minimum is not None and result < minimum) or (maximum is not None and result > maximum):
        raise error(f"{name} must be an integer "
                    f"{_range_text(minimum, maximum, False, False)}, got {describe(result)}")
    return result


def as_real(value: Any, name: str, *, lo: float | None = None, hi: float | None = None,
            lo_open: bool = False, hi_open: bool = False,
            error: type[SymformError] = SpecError) -> float:
    """``value`` as a finite Python ``float`` within the given range.

    Accepts ``int``, ``float``, NumPy real scalars and SymPy real numbers; refuses
    strings (never parsed), booleans and complex numbers.
    """
    if isinstance(value, (bool, np.bool_, str, bytes)) or value is None:
        raise InputTypeError(f"{name} must be a real number, got {describe(value)}")
    if isinstance(value, (complex, np.complexfloating)):
        raise InputTypeError(f"{name} must be a real number, got the complex {describe(value)}")
    if not isinstance(value, numbers.Real):
        # SymPy numbers are not registered as numbers.Real; accept them if real.
        is_number = getattr(value, "is_number", False)
        if not is_number or getattr(value, "is_real", False) is not True:
            raise InputTypeError(f"{name} must be a real number, got {describe(value)}")
    try:
        result = float(value)
    except (TypeError, ValueError, OverflowError):
        raise InputTypeError(f"{name} must be a real number, got {describe(value)}") from None
    if not math.isfinite(result):
        raise error(f"{name} must be finite, got {describe(result)}")
    if ((lo is not None and (result < lo or (lo_open and result == lo)))
            or (hi is not None and (result > hi or (hi_open and result == hi)))):
        raise error(f"{name} must be {_range_text(lo, hi, lo_open, hi_open)}, "
                    f"got {describe(result)}")
    return result


def as_real_array(value: Any, name: str, *, shape: tuple[int | None, ...] | None = None,
                  error: type[SymformError] = SpecError) -> np.ndarray:
    """``value`` as a finite float64 array, refusing complex, object and string input.

    ``shape`` may contain ``None`` for a free dimension.
    """
    if value is None or isinstance(value, (str, bytes)):
        raise InputTypeError(f"{name} must be an array of real numbers, got {describe(value)}")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InputTypeError(f"{name} must be an array of real numbers ({exc})") from None
    if np.iscomplexobj(raw):
        raise InputTypeError(f"{name} must be real; complex values are refused "
                             "(pass the real part explicitly if that is what you mean)")
    if raw.dtype.kind not in "biuf":
        if raw.dtype.kind in "USV" or any(isinstance(v, (str, bytes)) for v in raw.ravel()):
            raise InputTypeError(f"{name} must be an array of real numbers, got dtype "
                                 f"{raw.dtype} (strings are never parsed)")
        try:
            raw = raw.astype(float)
        except (TypeError, ValueError):
            raise InputTypeError(f"{name} must be an array of real numbers, got dtype "
                                 f"{raw.dtype}") from None
    array = np.asarray(raw, dtype=float)
    if shape is not None:
        ok = array.ndim == len(shape) and all(
            want is None or want == got for want, got in zip(shape, array.shape))
        if not ok:
            want_text = "x".join("N" if s is None else str(s) for s in shape)
            raise error(f"{name} must have shape {want_text}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise error(f"{name} must be finite (it contains NaN or inf)")
    return array


def check_options(options: Mapping[str, Any], allowed: Iterable[str], where: str) -> None:
    """Refuse unknown keyword options with an :class:`InputTypeError` listing the known ones."""
    allowed = sorted(set(allowed))
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise InputTypeError(f"{where} got unknown option(s) {', '.join(unknown)}; "
                             f"known options: {', '.join(allowed) or 'none'}")
