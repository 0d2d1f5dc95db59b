"""Turning user values into SymPy objects without ever parsing a string.

``sympy.sympify`` *evaluates* strings (``sympify("__import__('os')...")`` runs the
code), so every public symbolic entry converts its arguments here instead: numbers
(Python, NumPy, SymPy) and SymPy expressions pass, strings and bytes are refused with an
:class:`~symform.errors.InputTypeError`, and ``sympify(strict=True)`` refuses anything
else it would have to guess at.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp

from symform._checks import describe
from symform.errors import InputTypeError

__all__ = ["as_expr", "as_matrix", "refuse_strings"]


def _string_error(name: str, value: Any) -> InputTypeError:
    return InputTypeError(
        f"{name} must be a number or a SymPy expression, got the string {describe(value)}; "
        "strings are never parsed (build the expression with sympy.Symbol and operators)"
    )


def as_expr(value: Any, name: str, *, real: bool = False) -> sp.Basic:
    """``value`` as a SymPy object, refusing strings (never parsed).

    Parameters
    ----------
    value : number or sympy expression
    name : str
        What the value is, for the error message.
    real : bool
        Also refuse complex numbers (Python, NumPy, or SymPy numbers with an imaginary part).

    Raises
    ------
    InputTypeError
        For strings, bytes, complex values when ``real`` and anything SymPy cannot
        convert without parsing.
    """
    if isinstance(value, (str, bytes, np.str_, np.bytes_)):
        raise _string_error(name, value)
    if real and isinstance(value, (complex, np.complexfloating)):
        raise InputTypeError(f"{name} must be real, got the complex {describe(value)}")
    if isinstance(value, (bool, np.bool_)):
        raise InputTypeError(f"{name} must be a number or a SymPy expression, got {value!r}")
    try:
        expr = sp.sympify(value, strict=True)
    except (sp.SympifyError, TypeError, ValueError, AttributeError):
        raise InputTypeError(
            f"{name} must be a number or a SymPy expression, got {describe(value)}"
        ) from None
    if real and getattr(expr, "is_number", False) and expr.is_real is False:
        raise InputTypeError(f"{name} must be real, got the complex {describe(value)}")
    return expr


def refuse_strings(value: Any, name: str) -> None:
    """Raise :class:`InputTypeError` if ``value`` is or contains (nested) a string."""
    if isinstance(value, (str, bytes, np.str_, np.bytes_)):
        raise _string_error(name, value)
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "USO":
            for item in value.ravel():
                refuse_strings(item, name)
        return
    if isinstance(value, (list, tuple)):
        for item in value:
            refuse_strings(item, name)


def as_matrix(value: Any, name: str) -> sp.Matrix:
    """``sympy.Matrix(value)`` after refusing strings anywhere inside ``value``."""
    if isinstance(value, sp.MatrixBase):
        return sp.Matrix(value)
    refuse_strings(value, name)
    return sp.Matrix(value)
