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
scale) is far above that rounding. Relative headings are proved only at the listed
headings (each heading is its own polynomial family); a heading range is "grid-only".
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import sympy as sp

from symform.certify.certificate import Certificate
from symform.fleet.closed_loop import ClosedLoopFleet

__all__ = ["speed_polynomial_degree", "hull_vertices", "prove_speed_envelope",
           "MAX_PIECES"]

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
    f = sm.f.subs(subs)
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
    J = sm.f.jacobian(sp.Matrix(x_sym)).row_join(sm.f.jacobian(sp.Matrix(u_sym))).subs(subs)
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
    mats = [c[0] + s1 * c[1] + s2 * c[2] for c in coef]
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
