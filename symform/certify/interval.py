r"""Interval-arithmetic enclosures of the straight-line trim curve and its linearization.

Used by :func:`symform.certify.envelope_interval.prove_interval_envelope` when SymPy cannot
show the closed loop polynomial in the speed. Everything here is rigorous (mpmath's
``iv`` context, 53-bit endpoints rounded outward), given the model's float64 coefficients
as exact binary rationals:

* :meth:`TrimCurve.enclose` encloses the trim of every speed ``s`` of an interval ``S``
  in a box ``Z`` by the parametric **Krawczyk** test: with ``z_c`` the numeric trim at the
  mid speed and ``Y ~ g_z(z_c)^{-1}``, ``K(Z) = z_c - Y g(z_c, S) + (I - Y g_z(Z, S))
  (Z - z_c) subset int Z`` proves that for each ``s`` in ``S`` the trim equations
  ``g(z, s) = f(x, u) = 0`` have exactly one solution in ``Z``.
* :meth:`TrimCurve.jacobian` encloses ``[A B](s)`` over the box, and
  :meth:`TrimCurve.jacobian_slope` encloses ``d[A B]/ds`` along the curve, with
  ``z'(s) = -g_z^{-1} g_s`` enclosed by a preconditioned interval fixed point.

The unknowns of the trim are the states and inputs that appear in ``f``, except the surge
speed ``u = s``; states that ``f`` does not contain (the cross-track error) keep their
numeric trim value. The system must be square with a regular Jacobian at the trim.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp
from mpmath import iv

__all__ = ["IntervalBox", "TrimCurve", "NoEnclosure", "iv_eval", "iv_abs", "iv_sign", "to_box"]


class NoEnclosure(Exception):
    """No rigorous enclosure (the reason is the message); the proof is not attempted."""


_UNARY = {sp.sin: iv.sin, sp.cos: iv.cos, sp.exp: iv.exp, sp.tan: iv.tan,
          sp.log: iv.log}


def _iv_const(e: sp.Basic):
    if isinstance(e, sp.Integer):
        return iv.mpf(int(e))
    if isinstance(e, sp.Rational):
        return iv.mpf(int(e.p)) / iv.mpf(int(e.q))
    if isinstance(e, sp.Float):
        # a Float of the model is the float64 coefficient: exactly representable
        return iv.mpf(float(e))
    if e is sp.pi:
        return iv.pi
    raise NoEnclosure(f"constant {e} has no interval form")


def iv_sign(x):
    """Enclosure of ``sign`` over the interval ``x``."""
    x = iv.mpf(x)
    if x.a > 0:
        return iv.mpf(1)
    if x.b < 0:
        return iv.mpf(-1)
    return iv.mpf([-1, 1])


def iv_abs(x):
    """Enclosure of ``|.|`` over the interval ``x``."""
    x = iv.mpf(x)
    if x.a >= 0:
        return x
    if x.b <= 0:
        return -x
    return iv.mpf([0, max(-x.a, x.b)])


def iv_eval(expr: sp.Basic, env: dict, memo: dict | None = None):
    """Enclosure of the SymPy expression ``expr`` with the symbols' intervals ``env``."""
    memo = {} if memo is None else memo
    hit = memo.get(expr)
    if hit is not None:
        return hit
    if expr.is_Symbol:
        try:
            out = env[expr]
        except KeyError:
            raise NoEnclosure(f"symbol {expr} has no interval") from None
    elif expr.is_Number or expr is sp.pi:
        out = _iv_const(expr)
    elif expr.is_Add:
        out = iv.mpf(0)
        for a in expr.args:
            out = out + iv_eval(a, env, memo)
    elif expr.is_Mul:
        out = iv.mpf(1)
        for a in expr.args:
            out = out * iv_eval(a, env, memo)
    elif expr.is_Pow:
        base, ex = expr.args
        b = iv_eval(base, env, memo)
        if ex.is_Integer:
            k = int(ex)
            out = b ** k if k >= 0 else iv.mpf(1) / (b ** (-k))
        elif ex == sp.Rational(1, 2):
            out = iv.sqrt(b)
        else:
            out = iv.exp(iv_eval(ex, env, memo) * iv.log(b))
    elif isinstance(expr, sp.Abs):
        out = iv_abs(iv_eval(expr.args[0], env, memo))
    elif isinstance(expr, sp.sign):
        out = iv_sign(iv_eval(expr.args[0], env, memo))
    elif type(expr) in _UNARY:
        out = _UNARY[type(expr)](iv_eval(expr.args[0], env, memo))
    else:
        raise NoEnclosure(f"{type(expr).__name__} has no interval evaluation")
    memo[expr] = out
    return out


def _check_continuous(J: sp.Matrix) -> None:
    """Refuse a Jacobian with a jump: every ``sign(a)`` must multiply a term that vanishes
    at ``a = 0`` (``v sign(v)`` from ``d(v |v|)/dv``), so that the mean value bound holds."""
    for e in J:
        for sg in e.atoms(sp.sign):
            a = sg.args[0]
            if not a.is_Symbol:
                raise NoEnclosure(f"the Jacobian entry {e} has sign({a}) of an expression")
            jump = sp.simplify((e.subs(sg, 1) - e.subs(sg, -1)).subs(a, 0))
            if jump != 0:
                raise NoEnclosure(f"the Jacobian entry {e} jumps at {a} = 0")
        if e.atoms(sp.DiracDelta, sp.Heaviside):
            raise NoEnclosure(f"the Jacobian entry {e} is not continuous")


def _drop_delta(M: sp.Matrix) -> sp.Matrix:
    return M.replace(sp.DiracDelta, lambda *args: sp.Integer(0))


@dataclass(frozen=True)
class IntervalBox:
    """An interval array as float64 ``lo <= hi`` (entrywise)."""

    lo: np.ndarray
    hi: np.ndarray

    @property
    def mid(self) -> np.ndarray:
        return 0.5 * (self.lo + self.hi)

    def radius_about(self, center: np.ndarray) -> np.ndarray:
        """Entrywise ``r`` with ``[lo, hi] subset center +- r`` (rounded up)."""
        r = np.maximum(self.hi - center, center - self.lo)
        return np.nextafter(np.maximum(r, 0.0), np.inf)


def to_box(values) -> IntervalBox:
    """``IntervalBox`` of a (nested) list or object array of ``iv.mpf``."""
    arr = np.asarray(values, dtype=object)
    lo = np.vectorize(lambda x: float(x.a), otypes=[float])(arr) if arr.size else arr
    hi = np.vectorize(lambda x: float(x.b), otypes=[float])(arr) if arr.size else arr
    return IntervalBox(np.asarray(lo, dtype=float), np.asarray(hi, dtype=float))


def _point(x: float):
    return iv.mpf(float(x))


def _span(a: float, b: float):
    return iv.mpf([float(a), float(b)])


class TrimCurve:
    """The straight-line trim of a path-following model as a function of the speed.

    Parameters
    ----------
    numeric : symform.numeric.NumericModel
        The path-following model (its ``symbolic`` model gives ``f``; its ``trim`` the
        numeric trims the enclosures start from).
    speed : float
        A trimmable speed (m/s) used to check the structure.
    """

    def __init__(self, numeric, speed: float) -> None:
        sm = numeric.symbolic
        self.numeric = numeric
        self.states = [str(x) for x in sm.x]
        if "u" not in self.states:
            raise NoEnclosure("no surge speed state u")
        x_sym, u_sym = list(sm.x), list(sm.u)
        f = sm.f
        used = f.free_symbols
        self._iu = self.states.index("u")
        self._vars = x_sym + u_sym
        self._u = x_sym[self._iu]
        self._fixed = [k for k, v in enumerate(self._vars) if v not in used and k != self._iu]
        self._unknown = [k for k in range(len(self._vars))
                         if k != self._iu and k not in self._fixed]
        if len(self._unknown) != f.shape[0]:
            raise NoEnclosure(f"the trim has {len(self._unknown)} unknowns for {f.shape[0]} "
                              "equations")
        z = [self._vars[k] for k in self._unknown]
        self._f = list(f)
        self._gz = f.jacobian(sp.Matrix(z))
        self._gs = f.diff(self._u)
        J = f.jacobian(sp.Matrix(self._vars))
        self._n, self._m = len(x_sym), len(u_sym)
        self._J = J
        _check_continuous(J)
        # J is continuous (checked) and piecewise smooth: its derivative exists almost
        # everywhere and the x DiracDelta(x) terms SymPy writes vanish there
        self._dJz = [_drop_delta(J.diff(v)) for v in z]
        self._dJs = _drop_delta(J.diff(self._u))
        t = numeric.trim(speed=float(speed))
        self._fixed_values = {k: float(self._row(t)[k]) for k in self._fixed}
        G = self._point_gz(t)
        if not np.all(np.isfinite(G)) or np.linalg.cond(G) > 1e12:
            raise NoEnclosure("the trim Jacobian g_z is singular at the trim")

    # ---------------------------------------------------------------- helpers
    def _row(self, trim) -> np.ndarray:
        return np.concatenate([np.asarray(trim.x, dtype=float).ravel(),
                               np.asarray(trim.u, dtype=float).ravel()])

    def _env(self, z, s) -> dict:
        env = {self._u: s}
        for k, val in self._fixed_values.items():
            env[self._vars[k]] = _point(val)
        for k, zk in zip(self._unknown, z):
            env[self._vars[k]] = zk
        return env

    def _point_gz(self, trim) -> np.ndarray:
        row = self._row(trim)
        env = {v: float(row[k]) for k, v in enumerate(self._vars)}
        return np.array(self._gz.subs(env).evalf(), dtype=float)

    def _trim_z(self, speed: float) -> np.ndarray:
        return self._row(self.numeric.trim(speed=float(speed)))[self._unknown]

    # ---------------------------------------------------------------- enclosures
    def enclose(self, lo: float, hi: float, max_steps: int = 12) -> list:
        """Box (list of ``iv.mpf``) holding the unique trim of every speed of ``[lo, hi]``.

        Raises
        ------
        NoEnclosure
            The Krawczyk test did not succeed within ``max_steps`` inflations.
        """
        s_m = 0.5 * (lo + hi)
        zc = self._trim_z(s_m)
        S = _span(lo, hi)
        zc_iv = [_point(v) for v in zc]
        G = np.array([[float(iv_eval(e, self._env(zc_iv, _point(s_m))).mid)
                       for e in row] for row in self._gz.tolist()])
        Y = np.linalg.inv(G)
        gs = np.array([float(iv_eval(e, self._env(zc_iv, _point(s_m))).mid)
                       for e in self._gs])
        slope = np.abs(Y @ gs)
        r = 2.0 * slope * 0.5 * (hi - lo) + 1e-12 * (1.0 + np.abs(zc))
        memo: dict = {}
        g_c = [iv_eval(e, self._env(zc_iv, S), memo) for e in self._f]
        Yg = [sum((_point(Y[i, j]) * g_c[j] for j in range(len(zc))), iv.mpf(0))
              for i in range(len(zc))]
        for _ in range(max_steps):
            Z = [zc_iv[i] + _span(-r[i], r[i]) for i in range(len(zc))]
            env = self._env(Z, S)
            memo = {}
            Jz = [[iv_eval(e, env, memo) for e in row] for row in self._gz.tolist()]
            K = []
            for i in range(len(zc)):
                acc = zc_iv[i] - Yg[i]
                for j in range(len(zc)):
                    c = (iv.mpf(1) if i == j else iv.mpf(0)) - sum(
                        (_point(Y[i, l]) * Jz[l][j] for l in range(len(zc))), iv.mpf(0))
                    acc = acc + c * (Z[j] - zc_iv[j])
                K.append(acc)
            if all(K[i].a > Z[i].a and K[i].b < Z[i].b for i in range(len(zc))):
                return K
            grow = np.array([float(max(abs(K[i].a - zc_iv[i].a), abs(K[i].b - zc_iv[i].b)))
                             for i in range(len(zc))])
            r = np.maximum(2.0 * r, 1.5 * grow)
            if not np.all(np.isfinite(r)):
                break
        raise NoEnclosure(f"the Krawczyk test did not enclose the trim curve on "
                          f"[{lo:.6g}, {hi:.6g}] m/s")

    def jacobian(self, Z: list, lo: float, hi: float) -> tuple[IntervalBox, IntervalBox]:
        """Enclosures of ``A`` and ``B`` over the trim box ``Z`` and speeds ``[lo, hi]``."""
        env = self._env(Z, _span(lo, hi))
        memo: dict = {}
        J = to_box([[iv_eval(e, env, memo) for e in row] for row in self._J.tolist()])
        return self._split(J)

    def jacobian_slope(self, Z: list, lo: float, hi: float) -> tuple[IntervalBox, IntervalBox]:
        """Enclosures of ``dA/ds`` and ``dB/ds`` along the trim curve over ``[lo, hi]``."""
        S = _span(lo, hi)
        env = self._env(Z, S)
        memo: dict = {}
        gz = [[iv_eval(e, env, memo) for e in row] for row in self._gz.tolist()]
        gs = [iv_eval(e, env, memo) for e in self._gs]
        dz = self._solve(gz, gs, Z)
        rows = []
        for i in range(self._J.shape[0]):
            row = []
            for j in range(self._J.shape[1]):
                acc = iv_eval(self._dJs[i, j], env, memo)
                for k, D in enumerate(self._dJz):
                    e = D[i, j]
                    if e != 0:
                        acc = acc + iv_eval(e, env, memo) * dz[k]
                row.append(acc)
            rows.append(row)
        return self._split(to_box(rows))

    def _solve(self, gz: list, gs: list, Z: list) -> list:
        """Enclosure of ``y = -g_z^{-1} g_s`` for every ``g_z, g_s`` in the intervals."""
        k = len(gz)
        G = np.array([[float(x.mid) for x in row] for row in gz])
        Y = np.linalg.inv(G)
        Yiv = [[_point(Y[i, j]) for j in range(k)] for i in range(k)]
        # C = I - Y g_z, b = -Y g_s; y = b + C y  =>  |y| <= ||b|| / (1 - ||C||) (inf norm)
        C = [[(iv.mpf(1) if i == j else iv.mpf(0))
              - sum((Yiv[i][l] * gz[l][j] for l in range(k)), iv.mpf(0)) for j in range(k)]
             for i in range(k)]
        b = [-sum((Yiv[i][l] * gs[l] for l in range(k)), iv.mpf(0)) for i in range(k)]
        q = max(float(sum((abs(C[i][j]).b for j in range(k)), iv.mpf(0)).b) for i in range(k))
        if not q < 0.5:
            raise NoEnclosure("the trim Jacobian varies too much on the sub-interval")
        bmax = max(float(abs(x).b) for x in b)
        rho = iv.mpf(bmax) / (iv.mpf(1) - iv.mpf(q))
        y0 = [iv.mpf([-float(rho.b), float(rho.b)])] * k
        return [b[i] + sum((C[i][j] * y0[j] for j in range(k)), iv.mpf(0)) for i in range(k)]

    def _split(self, J: IntervalBox) -> tuple[IntervalBox, IntervalBox]:
        n = self._n
        return (IntervalBox(J.lo[:, :n], J.hi[:, :n]), IntervalBox(J.lo[:, n:], J.hi[:, n:]))
