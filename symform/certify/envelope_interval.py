r"""A speed (x heading) envelope proved by interval arithmetic, for any smooth model.

The fallback of :mod:`symform.certify.envelope` when SymPy cannot show the closed loop
polynomial in the speed.

**Method** (a mean-value form on sub-boxes). On a box ``S x H`` of speeds and relative
headings with centre ``(s_m, h_m)`` and half-widths ``(w_s, w_h)``, every block ``X`` of the
closed loop (``A, B`` of each vehicle through the trim curve, Eq 10's rows ``D, E``)
satisfies

    X(s, h) = X_c + (s - s_m) X_s + (h - h_m) X_h + Delta,
    |Delta| <= |X(s_m, h_m) - X_c| + w_s |dX/ds(box) - X_s| + w_h |dX/dh(box) - X_h|

(entrywise) for the float matrices ``X_c, X_s, X_h`` (midpoints of the enclosures), where
the enclosures of ``X(s_m, h_m)`` and of the derivatives over the box come from
:class:`symform.certify.interval.TrimCurve` (a Krawczyk-verified enclosure of the trim
curve) and mpmath intervals of Eq 10's SymPy rows. The closed loop ``F_c`` is linear in
the blocks with the fixed gains as coefficients, so ``F_c(s, h)`` lies in the convex hull
of the 2 (or 4) vertex fleets ``F_c(X_c +- w_s X_s +- w_h X_h)`` plus an entrywise
perturbation ``|Delta_F| <= R`` (``R`` assembled with ``|gains|``, plus a bound on the
float rounding of the vertices).

For the grid certificate's structured ``P = blkdiag(a0 P_0, w_i P_i)`` (the published
matrices, exact binary rationals) and ``T_b`` the float64 Cholesky factor of each block
(``P_b = T_b^T T_b + E_b``), ``Delta^T P + P Delta <= 2 beta P`` with
``beta = beta' (1 + 3 eps)``: ``beta' >= ||T Delta T^{-1}||`` blockwise
(``max_i || |T_i| R_i |T_i^{-1}| ||`` plus the couplings' ``sqrt(w_i / w_j)`` terms, bounded
by ``sqrt(||.||_1 ||.||_inf)``, ``|T^{-1}|`` from the exact inverse) bounds ``Delta`` in the
metric of ``T^T T``, and ``eps >= ||E_b||_F / lambda_b`` (``E_b`` exact, ``P_b - lambda_b I
> 0`` proved exactly) carries it to ``P``'s. So the vertex residuals proved in exact
rational arithmetic at the rate ``alpha + beta`` prove rate ``alpha`` for every ``F_c`` of
the box, with the published ``P``.
Sub-boxes that fail are halved until every piece is proved or the budget
(:data:`MAX_PIECES`) runs out.

**Assumptions.** The model's float64 coefficients are its exact values; numpy's float
products of nonnegative matrices are within ``(1 + 4 k eps)`` of exact (IEEE 754); the
Jacobian is continuous and piecewise smooth (checked by SymPy: ``|v| v`` terms), so the mean
value bound holds almost everywhere.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any

import numpy as np
from mpmath import iv

from symform.certify.envelope import _blocks_arrays, _fleet_of, _is_identical
from symform.certify.interval import NoEnclosure, TrimCurve, iv_eval, to_box
from symform.errors import SymformError

__all__ = ["prove_interval_envelope", "MAX_PIECES", "START_PIECES", "RATE_FRACTION"]

#: Most sub-boxes checked before the interval proof gives up.
MAX_PIECES = 512

#: Speed sub-intervals of the first partition.
START_PIECES = 8

#: The proved decay rate as a fraction of the grid certificate's (the rest is the margin
#: that absorbs the enclosure radii).
RATE_FRACTION = 0.5

_EPS = 2.0 ** -53


class _Factor:
    """One Lyapunov block ``P``: ``|T|`` and ``|T^{-1}|`` of its float Cholesky factor
    ``T`` (``P ~ T^T T``) and ``eps`` with ``-eps P <= P - T^T T <= eps P`` (exact)."""

    def __init__(self, P: np.ndarray, name: str) -> None:
        from symform.certify.exact import exact_positive_definite

        P = np.triu(P) + np.triu(P, 1).T
        try:
            L = np.linalg.cholesky(P)
            lam = 0.5 * float(np.linalg.eigvalsh(P)[0])
        except np.linalg.LinAlgError:
            raise NoEnclosure(f"{name} is not positive definite") from None
        T = L.T
        n = T.shape[0]
        Tq = [[Fraction(float(T[i, j])) for j in range(n)] for i in range(n)]
        Pq = [[Fraction(float(P[i, j])) for j in range(n)] for i in range(n)]
        # E = P - T^T T exactly; ||E||_F^2 as a rational
        e2 = Fraction(0)
        for i in range(n):
            for j in range(n):
                e = Pq[i][j] - sum((Tq[k][i] * Tq[k][j] for k in range(n)), Fraction(0))
                e2 += e * e
        # a proved lower bound of lambda_min(P): P - lam I > 0 in exact arithmetic
        for _ in range(4):
            if lam > 0:
                shifted = np.array([[Pq[i][j] - (Fraction(lam) if i == j else 0)
                                     for j in range(n)] for i in range(n)], dtype=object)
                if exact_positive_definite(shifted)[0]:
                    break
            lam *= 0.25
        else:
            raise NoEnclosure(f"{name}: no proved lower bound of its eigenvalues")
        self.eps = _up(Fraction(_up(_sqrt_up(e2))) / Fraction(lam))
        # exact inverse of the upper triangular T by back substitution
        inv = [[Fraction(0)] * n for _ in range(n)]
        for j in range(n):
            inv[j][j] = 1 / Tq[j][j]
            for i in range(j - 1, -1, -1):
                acc = sum((Tq[i][k] * inv[k][j] for k in range(i + 1, j + 1)), Fraction(0))
                inv[i][j] = -acc / Tq[i][i]
        self.P = P
        self.T_abs = np.abs(T)
        self.Tinv_abs = np.array([[_up(abs(v)) for v in row] for row in inv])


def _sqrt_up(q: Fraction) -> Fraction:
    """A rational ``>= sqrt(q)``."""
    x = Fraction(math.nextafter(math.sqrt(float(q)), math.inf))
    while x * x < q:
        x = Fraction(math.nextafter(float(x) * (1 + 1e-15), math.inf))
    return x


def _up(q: Fraction) -> float:
    """A float ``>= q``."""
    x = float(q)
    return x if Fraction(x) >= q else math.nextafter(x, math.inf)


def _norm_bound(M: np.ndarray, k: int) -> float:
    """Upper bound of ``||X||_2`` for any ``|X| <= M`` computed as float products of
    nonnegative factors with inner dimension ``k``."""
    if not M.size:
        return 0.0
    grow = 1.0 + 8.0 * (k + 2) * _EPS
    one = float(np.max(np.sum(M, axis=0))) * grow
    inf = float(np.max(np.sum(M, axis=1))) * grow
    fro = float(np.sqrt(np.sum(M * M))) * grow
    return min(math.sqrt(one * inf), fro) * (1.0 + 1e-12)


def _gamma(Ti: _Factor, R: np.ndarray, Tj: _Factor) -> float:
    """Bound of ``||T_i Delta T_j^{-1}||_2`` for ``|Delta| <= R``."""
    M = (Ti.T_abs @ R) @ Tj.Tinv_abs
    return _norm_bound(M, R.shape[0] + R.shape[1])


class _Enclosures:
    """Per-box enclosures of every vehicle's ``A, B`` and of Eq 10's rows."""

    def __init__(self, builder) -> None:
        from symform.certify.heading import _PATH_STATES, heading_rows_symbolic

        self.builder = builder
        self.curves: dict[str, TrimCurve] = {}
        for name, off, _, _ in builder._types:
            self._curve(name, builder.speed0 + off)
        self._curve(builder.spec.model, builder.speed0)
        D, E, sym = heading_rows_symbolic()
        self._U, self._h, self._y = sym["U"], sym["dpsi_bar"], sym["dbar_y"]
        self._rows = (D, E)
        self._drows = {"s": (D.diff(self._U), E.diff(self._U)),
                       "h": (D.diff(self._h), E.diff(self._h))}
        self._path_states = _PATH_STATES

    def _curve(self, name: str, speed: float) -> TrimCurve:
        if name not in self.curves:
            self.curves[name] = TrimCurve(self.builder.numeric_of(name), speed)
        return self.curves[name]

    def vehicle(self, name: str, off: float, a: float, c: float):
        """``(A, B)`` enclosures at the mid speed and of the speed slopes over ``[a, c]``
        (leader speeds; the vehicle's own are shifted by ``off``)."""
        tc = self.curves[name]
        m = 0.5 * (a + c) + off
        Zp = tc.enclose(m, m)
        pt = tc.jacobian(Zp, m, m)
        if c > a:
            lo, hi = _outward(a + off, c + off)
            Zs = tc.enclose(lo, hi)
            slope = tc.jacobian_slope(Zs, lo, hi)
        else:
            slope = None
        return pt, slope, tuple(tc.states)

    def rows(self, states, off: float, a: float, c: float, h_lo: float, h_hi: float):
        """Eq 10's ``D, E`` at the box centre and their slopes in ``s`` and ``h``."""
        lat = iv.mpf(float(self.builder.lateral))
        hm, sm = 0.5 * (h_lo + h_hi), 0.5 * (a + c) + off
        pt_env = {self._U: iv.mpf(sm), self._h: iv.mpf(hm), self._y: lat}
        box_env = {self._U: iv.mpf(list(_outward(a + off, c + off))),
                   self._h: iv.mpf([h_lo, h_hi]), self._y: lat}

        def place(exprs, env):
            memo: dict = {}
            out = []
            for M in exprs:
                box = to_box([[iv_eval(e, env, memo) for e in M]])
                lo = np.zeros((1, len(states)))
                hi = np.zeros((1, len(states)))
                for k, nm in enumerate(self._path_states):
                    j = list(states).index(nm)
                    lo[0, j], hi[0, j] = box.lo[0, k], box.hi[0, k]
                out.append(type(box)(lo, hi))
            return out

        return (place(self._rows, pt_env), place(self._drows["s"], box_env),
                place(self._drows["h"], box_env))


def _arrays_like(fleet, template) -> list[np.ndarray]:
    """The blocks of ``fleet`` in the order :func:`_fleet_of` rebuilds ``template`` from:
    grouped as ``template`` is (a slope or radius fleet of a heterogeneous spec may have
    followers that happen to be equal, which would group differently)."""
    if _is_identical(template):
        return _blocks_arrays(fleet)
    reps = [g.representative for g in template.groups]
    return ([fleet.leader_block] + [fleet.follower_blocks[r] for r in reps]
            + [E for _, E in fleet.couplings])


def _outward(lo: float, hi: float) -> tuple[float, float]:
    """``[lo, hi]`` widened by one ulp each way: it holds the exact ``a + off`` whose
    float sums ``lo, hi`` are."""
    return math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf)


def _mid_rad(box):
    mid = box.mid
    return mid, box.radius_about(mid)


def _factors(lyap: dict) -> tuple[_Factor, dict[int, _Factor]]:
    P0 = np.asarray(lyap["P0"], dtype=float)
    Pf = {int(k): np.asarray(v, dtype=float) for k, v in lyap["P_followers"].items()}
    return (_Factor(P0, "P_leader"),
            {k: _Factor(v, f"P_follower{k}") for k, v in Pf.items()})


def _beta(radius, template, f0: _Factor, ff: dict[int, _Factor], info: dict) -> float:
    """``beta`` with ``Delta^T P + P Delta <= 2 beta P`` for every ``|Delta| <= radius``."""
    reps = template.representatives
    n = template.n_followers
    diag = _gamma(f0, radius.leader_block, f0)
    for rep in sorted({int(r) for r in reps}):
        diag = max(diag, _gamma(ff[rep], radius.follower_blocks[rep], ff[rep]))
    a0 = float(info["a0"])
    weights = info.get("weights")
    ratio = info.get("ratio")

    def weight(i: int) -> float:  # follower i's weight in P; the leader's is a0
        if i < 0:
            return a0
        if template.topology != "chain":
            return 1.0
        if weights is not None:
            return float(np.asarray(weights, dtype=float)[i])
        return float(ratio) ** i if ratio is not None else 1.0

    cs, cols = [], {}
    for i in range(n):
        src, R = radius.couplings[i]
        Ti = ff[int(reps[i])]
        Tj = f0 if src < 0 else ff[int(reps[src])]
        c = math.sqrt(weight(i) / weight(src)) * (1 + 4 * _EPS) * _gamma(Ti, R, Tj)
        cs.append(c)
        cols[src] = cols.get(src, 0.0) + c
    coup = math.sqrt(max(cs, default=0.0) * max(cols.values(), default=0.0))
    return (diag + coup) * (1.0 + 1e-12)


def _check_box(builder, enc: _Enclosures, a: float, c: float, h_lo: float, h_hi: float,
               alpha: float, factors, info: dict, n: int | None) -> tuple[bool, str, float]:
    """Prove rate ``alpha`` on ``[a, c] x [h_lo, h_hi]``: ``(ok, reason, beta)``."""
    from symform.certify.exact import prove_structured

    keys = [(builder.spec.model, 0.0)] + [(nm, off) for nm, off, _, _ in builder._types]
    # half-widths that cover |s + off - fl(fl((a + c) / 2) + off)| for s in [a, c] despite
    # the rounding of the centre (a few ulps), likewise for the heading
    big = abs(a) + abs(c) + max(abs(off) for _, off in keys) + 1.0
    ws = 0.5 * (c - a) + 16 * _EPS * big if c > a else 0.0
    wh = (0.5 * (h_hi - h_lo) + 16 * _EPS * (abs(h_lo) + abs(h_hi) + 1.0)
          if h_hi > h_lo else 0.0)
    parts: dict[str, dict] = {k: {} for k in ("c", "s", "h", "r", "m")}
    states = {}
    for name, off in dict.fromkeys(keys):
        (Ap, Bp), slope, st = enc.vehicle(name, off, a, c)
        states[(name, off)] = st
        Ac, rAc = _mid_rad(Ap)
        Bc, rBc = _mid_rad(Bp)
        if slope is not None:
            As, rAs = _mid_rad(slope[0])
            Bs, rBs = _mid_rad(slope[1])
        else:
            As = rAs = np.zeros_like(Ac)
            Bs = rBs = np.zeros_like(Bc)
        parts["c"][(name, off)] = (Ac, Bc)
        parts["s"][(name, off)] = (As, Bs)
        parts["h"][(name, off)] = (np.zeros_like(Ac), np.zeros_like(Bc))
        parts["r"][(name, off)] = (rAc + ws * rAs, rBc + ws * rBs)
        parts["m"][(name, off)] = (np.abs(Ac) + ws * np.abs(As), np.abs(Bc) + ws * np.abs(Bs))
    rows: dict[str, dict] = {k: {} for k in ("c", "s", "h", "r", "m")}
    for name, off in dict.fromkeys(keys[1:]):
        (Dp, Ep), (Ds, Es), (Dh, Eh) = enc.rows(states[(name, off)], off, a, c, h_lo, h_hi)
        mids = [_mid_rad(x) for x in (Dp, Ep, Ds, Es, Dh, Eh)]
        (Dc, rDc), (Ec, rEc), (Dsm, rDs), (Esm, rEs), (Dhm, rDh), (Ehm, rEh) = mids
        if wh == 0:
            Dhm, rDh, Ehm, rEh = (np.zeros_like(Dc),) * 4
        key = (states[(name, off)], off)
        rows["c"][key] = (Dc, Ec)
        rows["s"][key] = (Dsm, Esm)
        rows["h"][key] = (Dhm, Ehm)
        rows["r"][key] = (rDc + ws * rDs + wh * rDh, rEc + ws * rEs + wh * rEh)
        rows["m"][key] = (np.abs(Dc) + ws * np.abs(Dsm) + wh * np.abs(Dhm),
                          np.abs(Ec) + ws * np.abs(Esm) + wh * np.abs(Ehm))

    def fleet(kind: str, absolute: bool = False):
        return builder.assemble(
            lambda name, off: (*parts[kind][(name, off)], states[(name, off)]),
            lambda st, off: rows[kind][(tuple(st), off)], n, absolute=absolute)

    center, slope_s, slope_h = fleet("c"), fleet("s"), fleet("h")
    rad, mag = fleet("r", True), fleet("m", True)
    def arrays(fleet):
        return _arrays_like(fleet, center)

    k_inner = 2 + max(x.shape[0] for x in arrays(center))
    grow = 8.0 * (k_inner + 4) * _EPS
    radius = _fleet_of([(R + grow * M) * (1.0 + 1e-12) for R, M in
                        zip(arrays(rad), arrays(mag))], center)
    f0, ff = factors
    # ||T Delta T^-1|| bounds Delta in the metric of T^T T; P = T^T T + E with
    # -eps P <= E <= eps P moves it to P's metric: beta' (1 + eps + eps sqrt((1+eps)/(1-eps)))
    eps = max([f0.eps] + [f.eps for f in ff.values()])
    if not eps < 0.1:
        raise NoEnclosure(f"the Cholesky factor of P is too inexact (eps = {eps:.3g})")
    beta = _beta(radius, center, f0, ff, info) * (1.0 + 3.0 * eps)
    C, Ss, Sh = (arrays(x) for x in (center, slope_s, slope_h))
    signs = [(x, y) for x in ((-1, 1) if ws > 0 else (0,))
             for y in ((-1, 1) if wh > 0 else (0,))]
    Pf = {k: v.P for k, v in ff.items()}
    for ss, sh in signs:
        mats = [Cm + ss * ws * Sm + sh * wh * Hm for Cm, Sm, Hm in zip(C, Ss, Sh)]
        rate = math.nextafter(alpha + beta, math.inf)  # never below the exact sum
        res = prove_structured(_fleet_of(mats, center), f0.P, Pf, rate, info)
        if not res.ok:
            why = ("exact verification unavailable: " if res.verification != "exact"
                   else "")
            return False, f"{why}{res.reason}", beta
    return True, "", beta


def prove_interval_envelope(builder, lo: float, hi: float, h_lo: float, h_hi: float,
                            grid, *, n: int | None = None, alpha: float | None = None,
                            max_pieces: int = MAX_PIECES) -> tuple[Any, dict]:
    """Prove the grid certificate's ``P`` on the whole box ``[lo, hi] x [h_lo, h_hi]``.

    Parameters
    ----------
    builder : symform.certify.robust.EnvelopeBuilder
        The spec's fixed gains and path-following model.
    lo, hi : float
        Speed interval (m/s), ``0 < lo <= hi``.
    h_lo, h_hi : float
        Relative-heading interval (rad) inside ``[-pi, pi]``.
    grid : Certificate
        A certified robust (grid) certificate: its common ``P0``, ``P_followers`` and
        weights are the Lyapunov function proved on the continuum.
    alpha : float, optional
        Decay rate to prove (default ``RATE_FRACTION`` x the grid's).
    max_pieces : int
        Sub-boxes checked before giving up.

    Returns
    -------
    (Certificate or None, dict)
        The grid certificate with the proved decay rate, or None; the dict holds
        ``speed_dependence``, ``envelope_pieces``, ``envelope_proof_reason``,
        ``interval_max_beta``.
    """
    info: dict[str, Any] = {"speed_dependence": "interval arithmetic (Krawczyk-enclosed "
                            "trim curve, mean-value form on sub-intervals)"}
    if grid is None or not grid.certified:
        info["envelope_proof_reason"] = "no interval proof: the grid is not certified"
        return None, info
    bl = grid.blocks
    lyap = {"P0": bl["P0"], "P_followers": bl["P_followers"]}
    weights = {k: bl[k] for k in ("a0", "ratio", "weights") if k in bl}
    rate = float(alpha) if alpha is not None else RATE_FRACTION * float(grid.decay_rate)
    try:
        enc = _Enclosures(builder)
        factors = _factors(lyap)
    except (NoEnclosure, SymformError) as exc:
        info["envelope_proof_reason"] = f"no interval proof: {exc}"
        return None, info
    h_pieces = max(1, int(math.ceil((h_hi - h_lo) / (math.pi / 4) - 1e-12)))
    s_edges = np.linspace(lo, hi, START_PIECES + 1) if hi > lo else np.array([lo, lo])
    h_edges = np.linspace(h_lo, h_hi, h_pieces + 1) if h_hi > h_lo else np.array([h_lo, h_lo])
    todo = [(float(a), float(c), float(p), float(q))
            for a, c in zip(s_edges[:-1], s_edges[1:])
            for p, q in zip(h_edges[:-1], h_edges[1:])]
    checked, proved, worst = 0, 0, 0.0
    while todo:
        a, c, p, q = todo.pop()
        checked += 1
        if checked > max_pieces:
            info["envelope_proof_reason"] = (
                f"no interval proof within {max_pieces} sub-boxes at alpha = {rate:.4g} "
                f"1/s ({proved} proved; the enclosures are too wide near "
                f"{0.5 * (a + c):.4g} m/s)")
            return None, info
        try:
            ok, why, beta = _check_box(builder, enc, a, c, p, q, rate, factors, weights, n)
        except NoEnclosure as exc:
            ok, why, beta = False, str(exc), math.inf
        except SymformError as exc:  # e.g. a speed of the box cannot be trimmed
            info["envelope_proof_reason"] = (f"no interval proof: [{a:.6g}, {c:.6g}] m/s: "
                                             f"{' '.join(str(exc).split())}")
            return None, info
        if ok:
            proved += 1
            worst = max(worst, beta)
            continue
        if why.startswith("exact verification unavailable"):
            info["envelope_proof_reason"] = f"no interval proof: {why}"
            return None, info
        split_s = c > a
        split_h = q > p
        if not (split_s or split_h) or (c - a) < 1e-6 * max(1.0, hi - lo):
            info["envelope_proof_reason"] = (f"no interval proof: [{a:.6g}, {c:.6g}] m/s "
                                             f"fails at alpha = {rate:.4g}: {why}")
            return None, info
        ss = [(a, 0.5 * (a + c)), (0.5 * (a + c), c)] if split_s else [(a, c)]
        hh = [(p, 0.5 * (p + q)), (0.5 * (p + q), q)] if split_h else [(p, q)]
        todo.extend((x, y, u, v) for x, y in ss for u, v in hh)
    where = (f"interval [{lo:.6g}, {hi:.6g}] m/s at relative heading "
             f"{math.degrees(h_lo):.6g} deg" if h_hi == h_lo else
             f"box [{lo:.6g}, {hi:.6g}] m/s x [{math.degrees(h_lo):.6g}, "
             f"{math.degrees(h_hi):.6g}] deg")
    info.update(
        envelope_vertices=proved * (2 if hi > lo else 1) * (2 if h_hi > h_lo else 1),
        envelope_pieces=proved, interval_max_beta=worst,
        envelope_proof_reason=(
            f"proven on the whole {where} by interval arithmetic: the trim curve "
            f"enclosed by Krawczyk's test, F_c on {proved} sub-boxes in a mean-value "
            f"form (vertices + entrywise remainder, largest "
            f"beta = {worst:.3g} 1/s), every vertex proved in exact rational arithmetic "
            f"at alpha + beta for the grid's P; decay rate {rate:.6g} 1/s"))
    cert = grid.replace(decay_rate=rate, reason=info["envelope_proof_reason"])
    return cert, info
