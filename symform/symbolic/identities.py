"""Fast, exact proofs of trigonometric identities.

``sympy.simplify`` on rotation matrices takes seconds per entry. The identities in
this package are polynomial in ``sin`` and ``cos`` of a few angles, so they are
decided exactly by replacing ``sin(a) -> s_a``, ``cos(a) -> c_a`` (``tan = s/c``),
clearing denominators and reducing the numerator modulo ``s_a**2 + c_a**2 - 1``
(a Groebner basis, since the relations are in disjoint variables). An expression is
identically zero exactly when the remainder is zero.
"""

from __future__ import annotations

import sympy as sp

from symform.symbolic._safe import as_expr

__all__ = ["trig_reduce", "is_trig_zero", "assert_trig_zero"]


def _angles(expr: sp.Basic) -> list[sp.Basic]:
    found = set()
    for f in expr.atoms(sp.sin, sp.cos, sp.tan, sp.sec, sp.csc, sp.cot):
        found.add(f.args[0])
    return sorted(found, key=sp.default_sort_key)


def _compound(arg: sp.Expr) -> bool:
    if arg.is_Add:
        return True
    coeff, _ = arg.as_coeff_Mul()
    return coeff.is_Integer and abs(coeff) > 1


def trig_reduce(expr) -> sp.Expr:
    """Canonical numerator of ``expr`` modulo ``sin^2 + cos^2 = 1``.

    Parameters
    ----------
    expr : sympy expression
        Rational in ``sin``/``cos``/``tan`` of any number of arguments and in other
        symbols.

    Returns
    -------
    sympy.Expr
        The remainder of the numerator (in ``s_k, c_k`` placeholder symbols); zero if
        and only if ``expr`` is identically zero.
    """
    expr = as_expr(expr, "expression")
    # sin(a + b), cos(2 a), ... become polynomials in sin/cos of the parts first.
    expr = expr.replace(
        lambda e: isinstance(e, (sp.sin, sp.cos, sp.tan)) and _compound(e.args[0]),
        lambda e: sp.expand_trig(e),
    )
    angles = _angles(expr)
    if not angles:
        return sp.expand(sp.numer(sp.together(expr)))
    s = [sp.Dummy(f"s{k}") for k in range(len(angles))]
    c = [sp.Dummy(f"c{k}") for k in range(len(angles))]
    rules = {}
    for a, sk, ck in zip(angles, s, c):
        rules.update(
            {
                sp.sin(a): sk,
                sp.cos(a): ck,
                sp.tan(a): sk / ck,
                sp.sec(a): 1 / ck,
                sp.csc(a): 1 / sk,
                sp.cot(a): ck / sk,
            }
        )
    poly_expr = expr.xreplace(rules)
    numerator = sp.expand(sp.numer(sp.together(poly_expr)))
    if numerator == 0:
        return sp.Integer(0)
    relations = [sk**2 + ck**2 - 1 for sk, ck in zip(s, c)]
    _, remainder = sp.reduced(numerator, relations, *(s + c), order="lex")
    return sp.expand(remainder)


def is_trig_zero(expr) -> bool:
    """True if ``expr`` (scalar or Matrix) is identically zero (see :func:`trig_reduce`)."""
    if isinstance(expr, sp.MatrixBase):
        return all(trig_reduce(e) == 0 for e in expr)
    return trig_reduce(expr) == 0


def assert_trig_zero(expr, what: str = "identity") -> None:
    """Raise ``AssertionError`` naming ``what`` unless ``expr`` is identically zero."""
    if not is_trig_zero(expr):
        raise AssertionError(f"{what} does not hold: residual {expr}")
