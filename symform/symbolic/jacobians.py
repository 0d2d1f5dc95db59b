"""Symbolic Jacobians ``df/dx``, ``df/du`` with optional common-subexpression elimination.

The linearization ``A = df/dx``, ``B = df/du`` of ``x_dot = f(x, u)`` (how Eq 19 and
Eq 24 come out of the nonlinear model) is taken symbolically here; for code
generation, ``cse=True`` returns :func:`sympy.cse` output, so shared subexpressions
(the trigonometric products of J1/J2, the rows of ``M^-1``) are computed once.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from symform.errors import ModelError
from symform.symbolic._safe import as_matrix
from symform.symbolic.model import SymbolicModel

__all__ = ["jacobian", "jacobians"]


def _column(expr) -> sp.Matrix:
    if isinstance(expr, sp.Expr):
        m = sp.Matrix([expr])
    else:
        m = as_matrix(expr, "jacobian: expression")
    if m.cols != 1 and m.rows == 1:
        m = m.T
    if m.cols != 1:
        raise ModelError(f"jacobian: expression must be a scalar or a vector, got shape {m.shape}")
    return m


def _variables(variables) -> sp.Matrix:
    if isinstance(variables, sp.Symbol):
        variables = [variables]
    variables = list(variables)
    for v in variables:
        if not isinstance(v, sp.Symbol):
            raise ModelError(
                f"jacobian: differentiate with respect to sympy Symbols, got {v!r}"
            )
    names = [str(v) for v in variables]
    if len(set(names)) != len(names):
        raise ModelError(f"jacobian: variables must be distinct, got {names}")
    return sp.Matrix(variables)


def jacobian(expr, variables: Sequence[sp.Symbol] | sp.Symbol, cse: bool = False):
    """Jacobian of a scalar or column ``expr`` with respect to ``variables``.

    Parameters
    ----------
    expr : sympy expression or Matrix (column or row vector)
    variables : Symbol or sequence of Symbols
    cse : bool
        If True, return ``sympy.cse([J])``: ``(replacements, [J_reduced])``.

    Returns
    -------
    sympy.Matrix or tuple
        Shape ``(len(expr), len(variables))``.
    """
    J = _column(expr).jacobian(_variables(variables))
    if cse:
        return sp.cse([J])
    return J


def jacobians(model: SymbolicModel, cse: bool = False, substitute: bool = False):
    """``(A_sym, B_sym) = (df/dx, df/du)`` of a :class:`SymbolicModel`.

    Parameters
    ----------
    model : SymbolicModel
    cse : bool
        If True, return ``sympy.cse([A, B])``: ``(replacements, [A_reduced, B_reduced])``
        with replacement symbols ``cse0, cse1, ...`` (evaluate the replacements in order).
    substitute : bool
        Put the parameter values in first (``model.substituted()``).

    Returns
    -------
    (sympy.Matrix, sympy.Matrix) or tuple
        ``A`` is ``nx x nx``, ``B`` is ``nx x nu``.
    """
    if not isinstance(model, SymbolicModel):
        raise ModelError(f"jacobians: expected a SymbolicModel, got {type(model).__name__}")
    if substitute:
        model = model.substituted()
    A = model.f.jacobian(sp.Matrix(model.x))
    B = model.f.jacobian(sp.Matrix(model.u)) if model.u else sp.zeros(model.nx, 0)
    if cse:
        taken = {str(s) for s in model.f.free_symbols}
        symbols = (sp.Symbol(f"cse{k}") for k in range(10**9) if f"cse{k}" not in taken)
        return sp.cse([A, B], symbols=symbols)
    return A, B
