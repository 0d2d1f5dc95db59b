"""SymPy -> CasADi translation of a model's right-hand side.

The translation walks the SymPy expression tree once, after common-subexpression
elimination (``sympy.cse``), and builds the matching CasADi ``SX`` graph. Every
SymPy node is translated once (memoised), so a subexpression shared by many
entries of ``f`` becomes one shared CasADi node and the graph does not blow up.

Supported: numbers and the constants pi and E, ``Add``, ``Mul``, ``Pow`` (integer,
half-integer and general exponents), ``exp``, ``log``, ``sqrt``, trigonometric and
hyperbolic functions and their inverses, ``atan2``, ``Abs``, ``sign``, ``Min``,
``Max``, ``Heaviside``, ``floor``, ``ceiling``, ``Piecewise`` with relational and
Boolean conditions. Anything else raises :class:`~symform.errors.ModelError`
naming the construct.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import casadi as ca
import sympy as sp

from symform.errors import ModelError
from symform.symbolic._safe import as_expr

__all__ = ["SympyToCasadi", "to_casadi"]

_UNARY: dict[type, Callable] = {
    sp.sin: ca.sin,
    sp.cos: ca.cos,
    sp.tan: ca.tan,
    sp.asin: ca.asin,
    sp.acos: ca.acos,
    sp.atan: ca.atan,
    sp.sinh: ca.sinh,
    sp.cosh: ca.cosh,
    sp.tanh: ca.tanh,
    sp.asinh: ca.asinh,
    sp.acosh: ca.acosh,
    sp.atanh: ca.atanh,
    sp.exp: ca.exp,
    sp.Abs: ca.fabs,
    sp.sign: ca.sign,
    sp.floor: ca.floor,
    sp.ceiling: ca.ceil,
    sp.sec: lambda a: 1 / ca.cos(a),
    sp.csc: lambda a: 1 / ca.sin(a),
    sp.cot: lambda a: 1 / ca.tan(a),
    sp.erf: ca.erf,
}

_RELATIONAL: dict[type, Callable] = {
    sp.StrictLessThan: lambda a, b: a < b,
    sp.LessThan: lambda a, b: a <= b,
    sp.StrictGreaterThan: lambda a, b: a > b,
    sp.GreaterThan: lambda a, b: a >= b,
    sp.Equality: lambda a, b: a == b,
    sp.Unequality: lambda a, b: a != b,
}

_COMPOUND = (
    sp.Add, sp.Mul, sp.Pow, sp.log, sp.atan2, sp.Min, sp.Max, sp.Heaviside, sp.And, sp.Or,
    sp.Not, sp.Piecewise, *_RELATIONAL,
)


class SympyToCasadi:
    """Translate SymPy expressions over given symbols into CasADi ``SX``.

    Parameters
    ----------
    symbols : mapping sympy.Symbol -> casadi.SX
        The CasADi scalar standing for each free symbol.
    context : str
        Prefix of error messages (e.g. ``"model 'remus100'"``).
    """

    def __init__(self, symbols: Mapping[sp.Symbol, ca.SX], context: str = "model") -> None:
        self._memo: dict[sp.Basic, ca.SX] = dict(symbols)
        self._context = context

    def __call__(self, expr: sp.Basic) -> ca.SX:
        return self._translate(as_expr(expr, f"expression of {self._context}"))

    # ------------------------------------------------------------------ walk
    def _translate(self, expr: sp.Basic) -> ca.SX:
        # Iterative post-order walk: deep expressions must not hit Python's recursion limit.
        memo = self._memo
        if expr in memo:
            return memo[expr]
        stack: list[tuple[sp.Basic, bool]] = [(expr, False)]
        while stack:
            node, children_done = stack.pop()
            if node in memo:
                continue
            if node.is_Atom or children_done:
                memo[node] = self._node(node)
                continue
            self._check_supported(node)
            stack.append((node, True))
            for arg in self._children(node):
                if arg not in memo:
                    stack.append((arg, False))
        return memo[expr]

    def _unsupported(self, node: sp.Basic) -> ModelError:
        return ModelError(
            f"{self._context}: cannot translate SymPy construct {type(node).__name__} "
            f"(in {sp.sstr(node)[:80]}) to CasADi; rewrite it with supported functions "
            "(sin, cos, tan, sqrt, exp, log, Abs, sign, Min, Max, Piecewise, Pow, atan2)"
        )

    def _check_supported(self, node: sp.Basic) -> None:
        if not isinstance(node, _COMPOUND) and type(node) not in _UNARY:
            raise self._unsupported(node)

    @staticmethod
    def _children(node: sp.Basic) -> Sequence[sp.Basic]:
        if isinstance(node, sp.Piecewise):
            out: list[sp.Basic] = []
            for value, cond in node.args:
                out.append(value)
                out.append(cond)
            return out
        return node.args

    def _node(self, node: sp.Basic) -> ca.SX:
        memo = self._memo
        if isinstance(node, sp.Symbol):
            raise ModelError(
                f"{self._context}: symbol {node} has no value; declare it as a state, input "
                "or parameter"
            )
        if node is sp.I:
            raise ModelError(
                f"{self._context}: the imaginary unit I (a complex constant) is not supported; "
                "the right-hand side must be real"
            )
        if node is sp.true or node is sp.false:
            return ca.SX(1.0 if node is sp.true else 0.0)
        if node.is_Number or isinstance(node, sp.NumberSymbol):
            if not node.is_real:
                raise ModelError(
                    f"{self._context}: complex constant {node} is not supported; the right-hand "
                    "side must be real"
                )
            if node in (sp.oo, -sp.oo, sp.zoo, sp.nan):
                raise ModelError(
                    f"{self._context}: non-finite constant {node} in the right-hand side; "
                    "replace it by a finite value"
                )
            return ca.SX(float(node))
        args = [memo[a] for a in self._children(node)]
        if isinstance(node, sp.Add):
            total = args[0]
            for a in args[1:]:
                total = total + a
            return total
        if isinstance(node, sp.Mul):
            prod = args[0]
            for a in args[1:]:
                prod = prod * a
            return prod
        if isinstance(node, sp.Pow):
            return self._pow(node, args[0], args[1])
        func = type(node)
        if func in _UNARY and len(args) == 1:
            return _UNARY[func](args[0])
        if func is sp.log:
            if len(args) == 2:
                return ca.log(args[0]) / ca.log(args[1])
            return ca.log(args[0])
        if func is sp.atan2:
            return ca.atan2(args[0], args[1])
        if func is sp.Min:
            return _fold(ca.fmin, args)
        if func is sp.Max:
            return _fold(ca.fmax, args)
        if func is sp.Heaviside:
            # H(0) is sympy's second argument (default 1/2).
            h0 = args[1] if len(args) > 1 else ca.SX(0.5)
            return ca.if_else(args[0] > 0, 1.0, ca.if_else(args[0] < 0, 0.0, h0))
        if func in _RELATIONAL:
            return _RELATIONAL[func](args[0], args[1])
        if isinstance(node, sp.And):
            return _fold(ca.logic_and, args)
        if isinstance(node, sp.Or):
            return _fold(ca.logic_or, args)
        if isinstance(node, sp.Not):
            return ca.logic_not(args[0])
        if isinstance(node, sp.Piecewise):
            return self._piecewise(node, args)
        raise self._unsupported(node)

    @staticmethod
    def _pow(node: sp.Pow, base: ca.SX, exponent: ca.SX) -> ca.SX:
        e = node.exp
        if e.is_Integer:
            n = int(e)
            if n == -1:
                return 1 / base
            if n == 2:
                return base * base
            return ca.constpow(base, float(n))
        if e == sp.Rational(1, 2):
            return ca.sqrt(base)
        if e == sp.Rational(-1, 2):
            return 1 / ca.sqrt(base)
        if e.is_Number:
            return ca.constpow(base, float(e))
        return ca.power(base, exponent)

    @staticmethod
    def _piecewise(node: sp.Piecewise, args: list[ca.SX]) -> ca.SX:
        values = args[0::2]
        conds = args[1::2]
        if node.args[-1][1] is not sp.true:
            # sympy leaves a Piecewise without a default undefined (nan) outside its pieces.
            result = ca.SX(float("nan"))
        else:
            result = values[-1]
            values, conds = values[:-1], conds[:-1]
        for value, cond in zip(reversed(values), reversed(conds)):
            result = ca.if_else(cond, value, result)
        return result


def _fold(op: Callable, args: Sequence[ca.SX]) -> ca.SX:
    out = args[0]
    for a in args[1:]:
        out = op(out, a)
    return out


def to_casadi(
    exprs: sp.Matrix | Sequence[sp.Basic],
    symbols: Mapping[sp.Symbol, ca.SX],
    *,
    context: str = "model",
    cse: bool = True,
) -> ca.SX:
    """Translate a column of SymPy expressions into one CasADi ``SX`` column.

    Parameters
    ----------
    exprs : sympy.Matrix or sequence of sympy expressions
        The entries to translate, e.g. the right-hand side ``f`` of Eq 1.
    symbols : mapping sympy.Symbol -> casadi.SX
        CasADi scalar for every free symbol of ``exprs``.
    context : str
        Prefix of error messages.
    cse : bool
        Run ``sympy.cse`` first (recommended; keeps the graph compact).

    Returns
    -------
    casadi.SX
        Column of length ``len(exprs)``.

    Raises
    ------
    ModelError
        If an expression uses a construct with no CasADi counterpart, or a symbol
        without a value.
    """
    entries = list(exprs) if not isinstance(exprs, sp.MatrixBase) else list(exprs)
    entries = [as_expr(e, f"expression of {context}") for e in entries]
    translator = SympyToCasadi(symbols, context=context)
    if cse:
        replacements, reduced = sp.cse(entries, order="none")
        for sym, sub in replacements:
            translator._memo[sym] = translator(sub)
        entries = reduced
    return ca.vertcat(*[translator(e) for e in entries]) if entries else ca.SX(0, 1)
