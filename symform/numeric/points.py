"""Validation of the numbers handed to a :class:`~symform.numeric.NumericModel`.

Operating points and batches must be finite reals; strings are never parsed, complex
values and ``None`` are refused, and each message names the model, the argument and
(for batches) the first bad index.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from symform._checks import describe
from symform.errors import InputTypeError, SpecError

__all__ = ["real_array", "vector", "stack"]


def real_array(value: Any, what: str, model: str) -> np.ndarray:
    """``value`` as a float array; strings, ``None`` and complex values are refused.

    Parameters
    ----------
    value : array-like
    what : str
        The argument's description (``"state vector"``, ``"input batch"``).
    model : str
        Model name, for messages.
    """
    if value is None or isinstance(value, (str, bytes)):
        raise InputTypeError(f"{what} of {model!r} must be numbers, got {describe(value)}")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):
        raise InputTypeError(f"{what} of {model!r} must be numbers") from None
    if raw.dtype.kind == "f":
        return raw if raw.dtype == np.float64 else raw.astype(float)
    if np.iscomplexobj(raw) or (raw.dtype == object and any(
        isinstance(v, (complex, np.complexfloating)) for v in raw.ravel()
    )):
        raise InputTypeError(
            f"{what} of {model!r} must be real; complex values are refused (pass the "
            "real part explicitly if that is what you mean)"
        )
    if raw.dtype.kind not in "biu":
        if raw.dtype.kind in "USV" or any(
            isinstance(v, (str, bytes)) or v is None for v in raw.ravel()
        ):
            raise InputTypeError(
                f"{what} of {model!r} must be numbers, got dtype {raw.dtype} "
                "(strings are never parsed)"
            )
        try:
            raw = raw.astype(float)
        except (TypeError, ValueError):
            raise InputTypeError(f"{what} of {model!r} must be numbers") from None
    return np.asarray(raw, dtype=float)


def vector(value: Any, names: Sequence[str], what: str, model: str) -> np.ndarray:
    """``value`` as a finite 1-D float vector with one entry per name in ``names``."""
    n = len(names)
    arr = real_array(value, what, model)
    if arr.size != n or arr.ndim > 2 or (arr.ndim == 2 and 1 not in arr.shape):
        raise SpecError(f"{what} of {model!r} must have {n} entries, got shape {arr.shape}")
    arr = arr.ravel()
    if not np.all(np.isfinite(arr)):
        bad = [names[i] for i in np.flatnonzero(~np.isfinite(arr))]
        raise SpecError(
            f"{what} of {model!r} contains NaN or inf (in {bad}); pass finite values"
        )
    return arr


def stack(value: Any, names: Sequence[str], what: str, model: str) -> np.ndarray:
    """``value`` as a finite (N, len(names)) float array (one row per point)."""
    n = len(names)
    arr = real_array(value, what, model)
    if arr.ndim == 1 and arr.size == n:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != n:
        raise SpecError(f"{what} of {model!r} must have shape (N, {n}), got {arr.shape}")
    if not np.isfinite(arr).all():
        i, j = np.argwhere(~np.isfinite(arr))[0]
        raise SpecError(
            f"{what} of {model!r} contains NaN or inf at index {int(i)} ({names[j]}); "
            "pass finite values"
        )
    return arr
