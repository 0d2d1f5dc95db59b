r"""A speed envelope proved over the whole interval, not on a grid.

**Method.** SymPy shows that the path-following closed loop is a polynomial of degree
``p <= 2`` in the trim speed ``s`` (:func:`speed_polynomial_degree`): the straight-line trim
is solved symbolically (the states other than ``u`` and the inputs that vanish at the
numeric trim are set to zero, the others solved from ``f = 0``), then every entry of the
Jacobians ``A(s)``, ``B(s)`` is checked to be a polynomial in ``s``. Eq 10's coupling rows
are affine in the speed (:mod:`symform.certify.heading`), and the fixed gains enter linearly,
so every block of ``F_c(s)`` is ``C0 + s C1 + s^2 C2``: affine in ``(s, s^2)``.

On ``[a, b]`` the arc ``(s, s^2)`` lies in the triangle with vertices ``(a, a^2)``,
``(b, b^2)`` (chord above the convex arc) and ``((a + b) / 2, a b)`` (where the end
tangents meet, below it). The residual ``-(F^T P + P F + 2 alpha P)`` of a *fixed* weighted
``P`` is affine in the blocks, so a common certificate at the triangle's vertices holds at
every convex combination, i.e. at every speed of ``[a, b]``. The interval is split into
2, 4, ... pieces (one triangle each) until the common LMI is feasible
(:func:`prove_speed_envelope`). For ``p = 1`` the vertices are the end speeds.

**Assumptions.** The coefficient matrices ``C0, C1, C2`` are computed from the float64
linearizations at three speeds and checked at two more (relative discrepancy stated in
``polynomial_fit_error``); the vertex check's relative margin (``MARGIN``, 1e-9 of the
scale) is far above that rounding.

**Relative headings** (:func:`prove_envelope`). Eq 10's coupling rows are affine in
``(c, sn) = (cos dpsi, sin dpsi)`` with coefficients affine in ``s``
(:func:`heading_dependence`, by SymPy), so every block is
``sum_ij C_ij p_i q_j`` with ``p = (1, s, s^2)`` and ``q = (1, c, sn)``: bilinear, which
covers the products ``s sn`` of Eq 10. If ``p`` ranges over a triangle with vertices
``v_i`` and ``q`` over a polygon with vertices ``w_j``, then ``p q^T = sum_ij lambda_i mu_j
v_i w_j^T`` is a convex combination of the products of vertices, so a common certificate
at the ``|T| |Q|`` vertex pairs holds on the whole box ``[lo, hi] x [h_lo, h_hi]``. The arc
``{(cos t, sin t): t in [a, b]}``, ``b - a < 180 deg``, lies in the triangle of its chord and
its two end tangents (:func:`arc_vertices`); the heading interval is split into pieces of
at most :data:`MAX_ARC` until the common LMI is feasible. The 9 coefficient matrices
``C_ij`` are fitted from float64 linearizations at 3 x 3 (speed, heading) nodes and checked
at extra off-node points (``heading_fit_error``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import sympy as sp

from symform.certify.certificate import Certificate
from symform.fleet.closed_loop import ClosedLoopFleet

__all__ = ["speed_polynomial_degree", "hull_vertices", "prove_speed_envelope",
           "MAX_PIECES", "heading_dependence", "arc_vertices", "prove_envelope",
           "MAX_ARC", "MAX_VERTICES"]

#: Largest number of sub-intervals (triangles) tried.
MAX_PIECES = 8

#: Largest relative discrepancy between the quadratic fit and the linearization.
FIT_TOLERANCE = 1e-10


def speed_polynomial_degree(builder) -> tuple[int | None, str]:
    """Degree of the path-following linearization ``A(s), B(s)`` in the trim speed ``s``.

    Returns ``(degree, basis)``; ``degree`` is None when SymPy cannot show a polynomial
    dependence (the basis says why).
    """
    worst, basis = 0, ""
    for nm, s0 in builder.models():
        degree, basis = _model_degree(nm, s0)
        if degree is None:
            return None, f"{nm.name}: {basis}"
        worst = max(worst, degree)
    return worst, (f"SymPy: straight-line trim solved symbolically, A(s) and B(s) are "
                   f"polynomials of degree {worst} in the trim speed s")


def _model_degree(nm, s0: float) -> tuple[int | None, str]:
    sm = nm.symbolic
    states = [str(x) for x in sm.states]
    if "u" not in states:
        return None, "no surge speed state u"
    s = sp.Symbol("s", positive=True)
    trims = [nm.trim(speed=v) for v in (s0, 0.8 * s0)]
    x_sym = list(sm.x)
    u_sym = list(sm.u)
    subs: dict[Any, Any] = {}
    for k, name in enumerate(states):
        if name == "u":
            subs[x_sym[k]] = s
        elif all(abs(float(t.x[k])) < 1e-12 for t in trims):
            subs[x_sym[k]] = sp.Integer(0)
        else:
            return None, f"trim state {name} is nonzero: not the straight-line trim"
    unknown = []
    for k in range(len(u_sym)):
        if all(abs(float(t.u[k])) < 1e-12 for t in trims):
            subs[u_sym[k]] = sp.Integer(0)
        else:
            unknown.append(u_sym[k])
    # the coefficients as the exact binary rationals of their float64 values: a Float
    # coefficient would leave round-off residuals (~1e-18 s^2) in the symbolic trim check
    exact = {a: sp.Rational(a) for a in sm.f.atoms(sp.Float)}
    f_exact = sm.f.xreplace(exact)
    f = f_exact.subs(subs)
    eqs = [sp.simplify(e) for e in f if sp.simplify(e) != 0]
    if unknown:
        sol = sp.solve(eqs, unknown, dict=True)
        if len(sol) != 1:
            return None, f"the trim inputs {unknown} have {len(sol)} symbolic solutions"
        subs.update(sol[0])
        if any(sp.simplify(e.subs(sol[0])) != 0 for e in eqs):
            return None, "the symbolic trim leaves a nonzero residual"
    elif eqs:
        return None, "the symbolic trim leaves a nonzero residual"
    # the symbolic trim must be the numeric one
    for t in trims:
        for k, sym in enumerate(u_sym):
            val = float(subs[sym].subs(s, float(t.speed)))
            if abs(val - float(t.u[k])) > 1e-7 * max(1.0, abs(val)):
                return None, "the symbolic trim disagrees with the numeric trim"
    J = f_exact.jacobian(sp.Matrix(x_sym)).row_join(f_exact.jacobian(sp.Matrix(u_sym))).subs(subs)
    degree = 0
    for e in J:
        e = sp.simplify(e)
        if e.free_symbols - {s}:
            return None, f"the Jacobian entry {e} depends on more than the speed"
        try:
            degree = max(degree, sp.Poly(e, s).degree())
        except sp.PolynomialError:
            return None, f"the Jacobian entry {e} is not polynomial in the speed"
    return degree, (f"SymPy: straight-line trim solved symbolically, A(s) and B(s) are "
                    f"polynomials of degree {degree} in the trim speed s")


def hull_vertices(a: float, b: float, degree: int) -> list[tuple[float, float]]:
    """Vertices ``(s, s^2)`` of a polygon containing the arc ``(s, s^2)``, ``s in [a, b]``."""
    if degree <= 1 or b <= a:
        return [(a, a * a), (b, b * b)] if b > a else [(a, a * a)]
    return [(a, a * a), (b, b * b), (0.5 * (a + b), a * b)]


def _is_identical(b: ClosedLoopFleet) -> bool:
    return len(b.groups) == 1 or (b.topology == "chain" and len(b.groups) == 2
                                  and b.groups[1].count == b.n_followers - 1
                                  and np.array_equal(b.follower_blocks[0],
                                                     b.follower_blocks[1]))


def _blocks_arrays(b: ClosedLoopFleet) -> list[np.ndarray]:
    """Every matrix of the fleet's blocks: leader, one per distinct follower, couplings
    (identical followers: the first coupling to the leader and to a follower)."""
    if _is_identical(b):
        E0 = b.couplings[0][1]
        Ef = b.couplings[1][1] if b.topology == "chain" and b.n_followers > 1 else None
        return [b.leader_block, b.follower_blocks[0], E0] + ([Ef] if Ef is not None else [])
    reps = [g.representative for g in b.groups]
    return ([b.leader_block] + [b.follower_blocks[r] for r in reps]
            + [E for _, E in b.couplings])


def _fit(builder, lo: float, hi: float, heading: float, n: int | None
         ) -> tuple[list[list[np.ndarray]], float, ClosedLoopFleet]:
    """Coefficients ``[C0, C1, C2]`` of every block in ``(1, s, s^2)``, the fit error."""
    nodes = [lo, 0.5 * (lo + hi), hi]
    checks = [lo + 0.3 * (hi - lo), lo + 0.85 * (hi - lo)]
    builder.prefetch(nodes + checks)
    per = [_blocks_arrays(builder.blocks(v, heading, n)) for v in nodes]
    V = np.vander(nodes, 3, increasing=True)
    Vinv = np.linalg.inv(V)
    coef = []
    for k in range(len(per[0])):
        X = np.stack([p[k] for p in per])
        coef.append([sum(Vinv[i, j] * X[j] for j in range(3)) for i in range(3)])
    err = 0.0
    for v in checks:
        got = _blocks_arrays(builder.blocks(v, heading, n))
        for k, G in enumerate(got):
            pred = coef[k][0] + v * coef[k][1] + v * v * coef[k][2]
            scale = max(float(np.max(np.abs(G))), 1e-300)
            err = max(err, float(np.max(np.abs(pred - G))) / scale)
    return coef, err, builder.blocks(lo, heading, n)


def _vertex_fleet(coef, vertex: tuple[float, float], template: ClosedLoopFleet
                  ) -> ClosedLoopFleet:
    s1, s2 = vertex
    return _fleet_of([c[0] + s1 * c[1] + s2 * c[2] for c in coef], template)


def _fleet_of(mats: list[np.ndarray], template: ClosedLoopFleet) -> ClosedLoopFleet:
    if _is_identical(template):
        Ef = mats[3] if len(mats) > 3 else None
        return ClosedLoopFleet.identical(mats[0], mats[1], mats[2], template.n_followers,
                                         template.topology, Ef, template.leader_states,
                                         template.follower_states)
    reps = [g.representative for g in template.groups]
    F_of = {r: mats[1 + k] for k, r in enumerate(reps)}
    rep_of = template.representatives
    Es = mats[1 + len(reps):]
    Fs = [F_of[int(rep_of[i])] for i in range(template.n_followers)]
    couplings = [(src, Es[i]) for i, (src, _) in enumerate(template.couplings)]
    return ClosedLoopFleet.from_blocks(mats[0], Fs, couplings)


def prove_speed_envelope(builder, lo: float, hi: float, headings: Sequence[float], *,
                         solver: str = "clarabel", n: int | None = None,
                         alpha: float | None = None, max_pieces: int = MAX_PIECES
                         ) -> tuple[Certificate | None, dict]:
    """A common certificate valid at every speed of ``[lo, hi]`` (see the module doc).

    Parameters
    ----------
    builder : symform.certify.robust.EnvelopeBuilder
        The spec's fixed gains and path-following model.
    lo, hi : float
        The speed interval (m/s); every speed must be trimmable.
    headings : sequence of float
        Relative path headings (rad), each proved over the whole speed interval.
    n : int, optional
        Number of followers of the template fleet (default: the spec's).
    alpha : float, optional
        Certify this decay rate only (default: the largest common one, by bisection).

    Returns
    -------
    (Certificate or None, dict)
        The certificate (``method="robust"``) when proved, else None; the dict holds
        ``speed_dependence``, ``polynomial_fit_error``, ``envelope_pieces`` and
        ``envelope_proof_reason`` (why it is or is not proved).
    """
    from symform.certify.exact import prove_structured
    from symform.certify.robust import certify_robust
    from symform.errors import SymformError

    info: dict[str, Any] = {}
    cached = getattr(builder, "_speed_degree", None)
    if cached is None:
        cached = speed_polynomial_degree(builder)
        builder._speed_degree = cached
    degree, basis = cached
    info["speed_dependence"] = basis
    if degree is None or degree > 2:
        info["envelope_proof_reason"] = (f"no continuum proof: {basis}" if degree is None else
                                         f"no continuum proof: degree {degree} > 2")
        return None, info
    fits = []
    try:
        for h in headings:
            coef, err, template = _fit(builder, lo, hi, h, n)
            fits.append((coef, template))
            info["polynomial_fit_error"] = max(info.get("polynomial_fit_error", 0.0), err)
    except SymformError as exc:
        info["envelope_proof_reason"] = (f"[{lo:.4g}, {hi:.4g}] m/s cannot be linearized: "
                                         f"{' '.join(str(exc).split())}")
        return None, info
    if info["polynomial_fit_error"] > FIT_TOLERANCE:
        info["envelope_proof_reason"] = (
            f"no continuum proof: the linearizations deviate from the degree-{degree} "
            f"polynomial by {info['polynomial_fit_error']:.3g} (relative)")
        return None, info
    pieces = 1
    last = ""
    while pieces <= max_pieces:
        edges = np.linspace(lo, hi, pieces + 1)
        verts, labels = [], []
        for (coef, template), h in zip(fits, headings):
            for a, b in zip(edges[:-1], edges[1:]):
                for v in hull_vertices(float(a), float(b), degree):
                    verts.append(_vertex_fleet(coef, v, template))
                    labels.append(f"(s, s^2) = ({v[0]:.4g}, {v[1]:.4g}), dpsi = "
                                  f"{np.degrees(h):.4g} deg")
        cert = certify_robust(verts, labels=labels, solver=solver, alpha=alpha)
        if cert.certified:
            bl = cert.blocks
            inf = {k: v for k, v in bl.items() if k in ("a0", "ratio")}
            for vb in verts:
                res = prove_structured(vb, bl["P0"], bl["P_followers"], cert.decay_rate, inf)
                if not res.ok and res.verification == "exact":
                    return None, {**info, "envelope_proof_reason":
                                  f"vertex certificate failed the exact check: {res.reason}"}
            kind = "triangles" if degree == 2 else "segments"
            info.update(envelope_pieces=pieces, envelope_vertices=len(verts),
                        envelope_proof_reason=(
                            f"proven on the whole interval [{lo:.6g}, {hi:.6g}] m/s: F_c is "
                            f"affine in (s, s^2) ({basis}); one common Lyapunov function at "
                            f"the {len(verts)} vertices of {pieces} convex hull {kind} of "
                            f"the curve (s, s^2), every vertex re-checked"))
            return cert, info
        last = cert.reason
        pieces *= 2
    info["envelope_proof_reason"] = (f"no common Lyapunov function on the convex hull with "
                                     f"up to {max_pieces} pieces: {last}")
    return None, info


# --------------------------------------------------------------------- relative headings
#: Widest heading piece (rad): the end tangents of a wider arc meet too far out.
MAX_ARC = np.pi / 2

#: Most common-LMI vertices tried (speed vertices x heading vertices).
MAX_VERTICES = 160


def heading_dependence() -> tuple[bool, str]:
    """Whether SymPy shows Eq 10's rows affine in ``(cos dpsi, sin dpsi)``, affine in ``U``.

    Returns ``(ok, basis)``; ``basis`` says what was shown or why not.
    """
    from symform.certify.heading import heading_rows_symbolic

    D, E, sym = heading_rows_symbolic()
    h, U = sym["dpsi_bar"], sym["U"]
    c, sn = sp.symbols("c sn", real=True)
    for e in list(D) + list(E):
        e = sp.expand(sp.expand_trig(e)).subs({sp.cos(h): c, sp.sin(h): sn})
        if h in e.free_symbols:
            return False, f"Eq 10 entry {e} depends on dpsi other than via cos and sin"
        try:
            poly = sp.Poly(e, c, sn, U)
        except sp.PolynomialError:
            return False, f"Eq 10 entry {e} is not polynomial in (cos dpsi, sin dpsi, U)"
        if any(m[0] + m[1] > 1 or m[2] > 1 for m in poly.monoms()):
            return False, f"Eq 10 entry {e} is not affine in (cos dpsi, sin dpsi)"
    return True, ("SymPy: Eq 10's rows are affine in (cos dpsi, sin dpsi) with coefficients "
                  "affine in U")


def arc_vertices(a: float, b: float) -> list[tuple[float, float]]:
    """Vertices ``(c, sn)`` of a triangle containing ``{(cos t, sin t): t in [a, b]}``.

    The chord and the two end tangents (``0 <= b - a < pi``); a point for ``a == b``.
    """
    if not 0 <= b - a < np.pi:
        raise ValueError(f"arc [{a}, {b}] must have 0 <= width < pi")
    if b == a:
        return [(float(np.cos(a)), float(np.sin(a)))]
    m, r = 0.5 * (a + b), 1.0 / np.cos(0.5 * (b - a))
    return [(float(np.cos(a)), float(np.sin(a))), (float(np.cos(b)), float(np.sin(b))),
            (float(r * np.cos(m)), float(r * np.sin(m)))]


def _basis(s: float, h: float) -> np.ndarray:
    return np.kron([1.0, s, s * s], [1.0, np.cos(h), np.sin(h)])


def _fit_heading(builder, lo: float, hi: float, h_lo: float, h_hi: float, n: int | None):
    """Coefficients of every block in the basis ``p (x) q`` and the relative fit error."""
    speeds = [lo, 0.5 * (lo + hi), hi]
    # well-spread fitting headings keep the 3 x 3 system well conditioned; the model is
    # exact in (c, sn) (heading_dependence), so they need not lie in the range.
    heads = [-2 * np.pi / 3, 0.0, 2 * np.pi / 3]
    rng = np.random.default_rng(0)
    checks = [(lo + t * (hi - lo), h_lo + u * (h_hi - h_lo))
              for t, u in rng.uniform(0.05, 0.95, size=(3, 2))]
    builder.prefetch(speeds + [s for s, _ in checks])
    nodes = [(s, h) for s in speeds for h in heads]
    per = [_blocks_arrays(builder.blocks(s, h, n)) for s, h in nodes]
    Minv = np.linalg.inv(np.array([_basis(s, h) for s, h in nodes]))
    coef = []
    for k in range(len(per[0])):
        X = np.stack([p[k] for p in per])
        coef.append(np.tensordot(Minv, X, axes=(1, 0)))
    err = 0.0
    for s, h in checks:
        got = _blocks_arrays(builder.blocks(s, h, n))
        w = _basis(s, h)
        for k, G in enumerate(got):
            pred = np.tensordot(w, coef[k], axes=(0, 0))
            scale = max(float(np.max(np.abs(G))), 1e-300)
            err = max(err, float(np.max(np.abs(pred - G))) / scale)
    return coef, err, builder.blocks(lo, 0.0, n)


def _box_vertices(lo, hi, h_lo, h_hi, sp_pieces, h_pieces, degree):
    sv = {}
    for a, b in zip(*(lambda e: (e[:-1], e[1:]))(np.linspace(lo, hi, sp_pieces + 1))):
        for v in hull_vertices(float(a), float(b), degree):
            sv[tuple(np.round(v, 12))] = v
    hv = {}
    for a, b in zip(*(lambda e: (e[:-1], e[1:]))(np.linspace(h_lo, h_hi, h_pieces + 1))):
        for v in arc_vertices(float(a), float(b)):
            hv[tuple(np.round(v, 12))] = v
    return list(sv.values()), list(hv.values())


def prove_envelope(builder, lo: float, hi: float, h_lo: float, h_hi: float, *,
                   solver: str = "clarabel", n: int | None = None,
                   alpha: float | None = None, max_vertices: int = MAX_VERTICES
                   ) -> tuple[Certificate | None, dict]:
    """A common certificate valid on the whole box ``[lo, hi] x [h_lo, h_hi]``.

    Parameters
    ----------
    builder : symform.certify.robust.EnvelopeBuilder
        The spec's fixed gains and path-following model.
    lo, hi : float
        The speed interval (m/s), ``lo < hi``; every speed must be trimmable.
    h_lo, h_hi : float
        The relative-heading interval (rad), ``-pi <= h_lo <= h_hi <= pi``.
    n : int, optional
        Number of followers of the template fleet (default: the spec's).
    alpha : float, optional
        Certify this decay rate only (default: the largest common one).
    max_vertices : int
        Refinement stops before the common LMI would have more vertices than this.

    Returns
    -------
    (Certificate or None, dict)
        The certificate when proved, else None; the dict holds ``heading_dependence``,
        ``heading_fit_error``, ``envelope_pieces`` (speed, heading),
        ``envelope_vertices`` and ``envelope_proof_reason``.
    """
    from symform.certify.exact import prove_structured
    from symform.certify.robust import certify_robust
    from symform.errors import SymformError

    info: dict[str, Any] = {}
    if not (-np.pi - 1e-12 <= h_lo <= h_hi <= np.pi + 1e-12) or not 0 < lo < hi:
        info["envelope_proof_reason"] = ("no box proof: need 0 < lo < hi and -180 <= h_lo "
                                         "<= h_hi <= 180 deg")
        return None, info
    cached = getattr(builder, "_speed_degree", None)
    if cached is None:
        cached = speed_polynomial_degree(builder)
        builder._speed_degree = cached
    degree, basis = cached
    ok, hbasis = heading_dependence()
    info["speed_dependence"], info["heading_dependence"] = basis, hbasis
    if degree is None or degree > 2 or not ok:
        info["envelope_proof_reason"] = f"no continuum proof: {basis if ok else hbasis}"
        return None, info
    try:
        coef, err, template = _fit_heading(builder, lo, hi, h_lo, h_hi, n)
    except SymformError as exc:
        info["envelope_proof_reason"] = (f"[{lo:.4g}, {hi:.4g}] m/s cannot be linearized: "
                                         f"{' '.join(str(exc).split())}")
        return None, info
    info["heading_fit_error"] = err
    if err > FIT_TOLERANCE:
        info["envelope_proof_reason"] = (
            f"no continuum proof: the linearizations deviate from the model bilinear in "
            f"(1, s, s^2) x (1, cos, sin) by {err:.3g} (relative)")
        return None, info
    width = h_hi - h_lo
    h_pieces = max(1, int(np.ceil(width / MAX_ARC - 1e-12)))
    tries = []
    for sp_pieces in (1, 2, 4):
        for hp in (h_pieces, 2 * h_pieces, 4 * h_pieces):
            tries.append((sp_pieces, hp))
    tries.sort(key=lambda t: t[0] * t[1])
    last = "the vertex budget is too small"
    for sp_pieces, hp in tries:
        sv, hv = _box_vertices(lo, hi, h_lo, h_hi, sp_pieces, hp, degree)
        if len(sv) * len(hv) > max_vertices:
            continue
        verts, labels = [], []
        for s1, s2 in sv:
            for c, sn in hv:
                w = np.kron([1.0, s1, s2], [1.0, c, sn])
                mats = [np.tensordot(w, C, axes=(0, 0)) for C in coef]
                verts.append(_fleet_of(mats, template))
                labels.append(f"(s, s^2, cos, sin) = ({s1:.4g}, {s2:.4g}, {c:.4g}, {sn:.4g})")
        cert = certify_robust(verts, labels=labels, solver=solver, alpha=alpha)
        if not cert.certified:
            last = cert.reason
            continue
        bl = cert.blocks
        inf = {k: v for k, v in bl.items() if k in ("a0", "ratio")}
        for vb in verts:
            res = prove_structured(vb, bl["P0"], bl["P_followers"], cert.decay_rate, inf)
            if not res.ok and res.verification == "exact":
                return None, {**info, "envelope_proof_reason":
                              f"vertex certificate failed the exact check: {res.reason}"}
        info.update(envelope_pieces=[sp_pieces, hp], envelope_vertices=len(verts),
                    envelope_proof_reason=(
                        f"proven on the whole box [{lo:.6g}, {hi:.6g}] m/s x "
                        f"[{np.degrees(h_lo):.6g}, {np.degrees(h_hi):.6g}] deg: F_c is "
                        f"bilinear in (1, s, s^2) x (1, cos dpsi, sin dpsi) ({basis}; "
                        f"{hbasis}); one common Lyapunov function at the {len(verts)} "
                        f"products of the vertices of {sp_pieces} (s, s^2) hull triangles "
                        f"and {hp} arc triangles, every vertex re-checked"))
        return cert, info
    info["envelope_proof_reason"] = (f"no common Lyapunov function on the box with up to "
                                     f"{max_vertices} vertices: {last}")
    return None, info
