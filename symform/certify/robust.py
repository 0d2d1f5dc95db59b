r"""Robust certificate: one Lyapunov function for the gains over an operating envelope.

The gains are designed once (at the spec's speed, 1.5 m/s for the paper). The closed loop is
then rebuilt with those fixed gains from the linearizations at a grid of speeds (the
path-following model of Eq 20-23 compiled once by the numeric layer, trimmed at each speed
and linearized in one ``linearize_batch`` call) and relative path headings
(:mod:`symform.certify.heading`, Eq 10 without Eq 11's parallel-frame simplification).
A *common* structured Lyapunov function
``V = a0 zeta0^T P0 zeta0 + sum_i w_i z_i^T P_i z_i`` is sought for all grid points:

* ``P0`` solves the common LMI ``P0 >= I``, ``L_k^T P0 + P0 L_k + 2 alpha P0 <= -I`` over the
  leader blocks ``L_k``; each distinct follower block gets its common ``P`` the same way
  (cvxpy + clarabel, :class:`symform.certify.lmi.LyapunovLMI`), alpha maximised by bisection;
* the weights are the worst case over the grid (largest ``a0``, smallest chain ratio);
* every grid point is re-checked block-wise in numpy (:mod:`symform.certify.verify`).

**Between the grid points** (:func:`between_grid_bound`). The closed loop is not affine in
the speed (trim and damping enter nonlinearly), so the grid LMIs alone prove nothing between
grid points. In the weighted coordinates of :func:`symform.certify.composite.scaled_dense`
(``Ft(s)``, fixed ``Pt``) the residual ``M(s) = -(Ft^T Pt + Pt Ft + 2 alpha Pt)`` is affine in
``Ft``; on ``[s_j, s_j + d]`` write ``Ft(s)`` as the linear interpolation of the end points
plus ``e(s)`` with ``||e|| <= d^2 / 8 max ||Ft''||``. A convex combination of the end
residuals has ``lambda_min >= min_j lambda_min(M(s_j))``, so

    lambda_min(M(s)) >= min_j lambda_min(M(s_j)) - 2 ||Pt|| d^2 / 8 * kappa

proves every speed in between when positive. ``kappa`` is twice the largest second
difference ``||Ft(s_{j-1}) - 2 Ft(s_j) + Ft(s_{j+1})|| / d^2`` on the grid (an *estimate*
of ``max ||Ft''||`` with a factor-2 safety margin: sound for a closed loop whose curvature
varies by less than that between grid points, which holds for the smooth trim of an
analytic model but is not itself proven). The grid is refined until the bound closes.
When the loop is polynomial in the speed and Eq 10 affine in ``(cos, sin)`` of the relative
heading, a speed x heading box is proved on its whole continuum instead
(:func:`symform.certify.envelope.prove_envelope`), also inside the searches
(:func:`largest_speed_interval`, :func:`largest_heading`); otherwise headings are checked
at grid points only.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from symform._checks import as_real
from symform._progress import progress as progress_bar
from symform.certify._args import (
    CertifySpecError,
    CertifyTypeError,
    as_closed_loop,
    captured_warnings,
    check_alpha,
    check_name,
)
from symform.certify._blas import small_blas
from symform.certify.certificate import Certificate, SpeedEnvelope
from symform.certify.composite import (
    DENSE_CHECK_MAX_STATES,
    chain_weights,
    scaled_dense,
    star_weight,
    structured_check,
)
from symform.certify.envelope import prove_envelope, prove_speed_envelope
from symform.certify.envelope_interval import prove_interval_envelope
from symform.certify.exact import prove_structured, transient_bound, with_exact
from symform.certify.heading import heading_coupling
from symform.certify.lmi import LyapunovLMI, solver_name
from symform.certify.verify import check_dense
from symform.errors import SymformError
from symform.fleet.closed_loop import ClosedLoopFleet

__all__ = [
    "common_lyapunov",
    "certify_robust",
    "EnvelopeBuilder",
    "certify_spec_robust",
    "largest_speed_interval",
    "largest_heading",
    "between_grid_bound",
    "ENVELOPE_PROOFS",
]


def common_lyapunov(matrices: Sequence[np.ndarray], *, solver: str = "clarabel",
                    alpha: float | None = None, rel_tol: float = 1e-2, max_iter: int = 20
                    ) -> tuple[float | None, np.ndarray | None, str]:
    """Common ``P`` for all ``matrices`` with the largest verified decay rate.

    Returns ``(alpha, P, reason)`` with ``alpha > 0``; ``(None, None, reason)`` when the LMI
    has no verified solution at a positive decay rate. With ``alpha`` given (it must be
    ``> 0``, else :class:`~symform.errors.SpecError`) only that level is tried.
    """
    alpha = check_alpha(alpha, "common_lyapunov")
    unique: dict[bytes, np.ndarray] = {}
    for F in matrices:
        F = np.asarray(F, dtype=float)
        unique.setdefault(F.tobytes() + repr(F.shape).encode(), F)
    # Repeated constraints make the interior-point solve degenerate ("inaccurate").
    mats = list(unique.values())
    lmi = LyapunovLMI(mats, solver=solver)

    def attempt(a: float):
        res = lmi.solve(a)
        if res.P is None:
            return None, f"common LMI at alpha = {a:.6g}: solver status {res.status}"
        for k, F in enumerate(mats):
            ver = check_dense(F, res.P, a)
            if not ver.ok:
                return None, f"common LMI at alpha = {a:.6g}, grid point {k}: {ver.reason}"
        return res.P, "ok"

    if alpha is not None:
        P, why = attempt(float(alpha))
        return (float(alpha), P, why) if P is not None else (None, None, why)
    hi = min(-float(np.max(np.linalg.eigvals(F).real)) for F in mats)
    if not hi > 0:
        return None, None, (f"a grid matrix has an eigenvalue with real part {-hi:.6g} >= 0 "
                            "(not exponentially stable)")
    P, why = attempt(0.0)
    if P is None:
        return None, None, why
    best, bestP = 0.0, P
    lo, it = 0.0, 0
    while hi - lo > rel_tol * hi and it < max_iter:
        mid = 0.5 * (lo + hi)
        P, _ = attempt(mid)
        it += 1
        if P is None:
            hi = mid
        else:
            lo, best, bestP = mid, mid, P
    if not best > 0:
        return None, None, "common LMI feasible at alpha = 0 only: no positive decay rate"
    return best, bestP, "ok"


def _block_keys(vertex_blocks: list[ClosedLoopFleet]) -> dict[int, int]:
    """Map each follower group representative to the first one whose blocks agree at
    every grid point (so e.g. the chain's first follower shares P with the others)."""
    groups = [(g.representative, g.count) for g in vertex_blocks[0].groups]
    for b in vertex_blocks[1:]:
        if [(g.representative, g.count) for g in b.groups] != groups:
            raise CertifySpecError("the envelope's grid points have different fleet "
                                   "structures; build every vertex from the same fleet")
    key_of: dict[int, int] = {}
    reps: list[int] = []
    for rep, _ in groups:
        for other in reps:
            if all(np.array_equal(b.follower_blocks[rep], b.follower_blocks[other])
                   for b in vertex_blocks):
                key_of[rep] = other
                break
        else:
            key_of[rep] = rep
            reps.append(rep)
    return key_of


@captured_warnings
@small_blas
def certify_robust(vertices: Sequence, *, labels: Sequence[Any] | None = None,
                   solver: str = "clarabel", alpha: float | None = None,
                   rel_tol: float = 1e-2, progress: bool = False,
                   extras: dict[str, Any] | None = None) -> Certificate:
    """Common structured Lyapunov certificate for the closed loops at the grid points.

    Parameters
    ----------
    vertices : sequence of ClosedLoopFleet or Design
        One closed loop per grid point, same fleet structure.
    labels : sequence, optional
        Description of each grid point (e.g. ``{"speed": 1.0, "heading_deg": 0}``).
    alpha : float, optional
        Certify only this decay rate (fastest; a small value such as :data:`SEARCH_ALPHA`
        asks for plain exponential stability). Must be ``> 0``: ``alpha <= 0`` raises
        :class:`~symform.errors.SpecError` (it would prove nothing about stability).

    Returns
    -------
    Certificate
        ``certified`` only with a verified decay rate ``> 0`` at every grid point.
    """
    t0 = time.perf_counter()
    solver = solver_name(solver)
    alpha = check_alpha(alpha, "certify_robust")
    rel_tol = as_real(rel_tol, "rel_tol", lo=0.0, hi=1.0, lo_open=True, error=CertifySpecError)
    if isinstance(vertices, (str, bytes)) or not hasattr(vertices, "__iter__"):
        raise CertifyTypeError(f"vertices must be a sequence of closed loops, got "
                               f"{type(vertices).__name__}")
    vb = [as_closed_loop(v) for v in vertices]
    if not vb:
        raise CertifySpecError("no grid points to certify; give at least one vertex")
    labels = list(labels) if labels is not None else list(range(len(vb)))
    topology = vb[0].topology
    if topology == "general" or any(b.topology != topology for b in vb):
        raise CertifySpecError("robust certificates need one star or chain topology at every "
                               "grid point")
    info_extra: dict[str, Any] = {"grid_points": len(vb), "topology": topology,
                                  "n_followers": vb[0].n_followers, "solver": solver,
                                  **(extras or {})}
    unstable, culprit = [], ""
    for k, b in enumerate(vb):
        rates = b.block_decay_rates()
        worst = min(rates, key=rates.get)
        if not rates[worst] > 0:
            unstable.append(labels[k])
            culprit = culprit or (f"the {worst} block at grid point {labels[k]} has an "
                                  f"eigenvalue with real part {-rates[worst]:.6g} >= 0")
    info_extra["eigenvalue_unstable_points"] = [str(x) for x in unstable]

    def fail(reason: str) -> Certificate:
        info_extra["solve_seconds"] = time.perf_counter() - t0
        return Certificate.not_certified("robust", reason, extras=info_extra)

    if unstable:
        return fail(f"not exponentially stable at {len(unstable)} grid point(s): {culprit}")
    a_L, P0, why = common_lyapunov([b.leader_block for b in vb], solver=solver, alpha=alpha,
                                   rel_tol=rel_tol)
    if P0 is None:
        return fail(f"no common leader Lyapunov function over the envelope: {why}")
    key_of = _block_keys(vb)
    Pf: dict[int, np.ndarray] = {}
    rate = a_L
    keys = sorted(set(key_of.values()))
    with progress_bar(progress, total=len(keys),
                      description="robust: common follower Lyapunov functions") as bar:
        for key in keys:
            a_k, P, why = common_lyapunov([b.follower_blocks[key] for b in vb], solver=solver,
                                          alpha=alpha, rel_tol=rel_tol)
            if P is None:
                return fail(f"no common follower Lyapunov function over the envelope: {why}")
            Pf[key] = P
            rate = min(rate, a_k)
            bar.advance()
    Pf = {rep: Pf[key_of[rep]] for rep in key_of}
    # Feasible levels are nested (a P valid at alpha is valid below it), so the slowest
    # common rate works for every block.
    if topology == "star":
        info = {"a0": max(star_weight(b, P0, Pf, rate) for b in vb)}
    else:
        per = [chain_weights(b, P0, Pf, rate) for b in vb]
        if any("ratio" not in p for p in per):
            return fail("robust chain certificates need identical followers")
        info = {"a0": max(p["a0"] for p in per), "ratio": min(p["ratio"] for p in per)}
    worst: dict[str, Any] = {}
    for k, b in enumerate(vb):
        ver = structured_check(b, P0, Pf, rate, info)
        if not ver.ok:
            return fail(f"common certificate fails at grid point {labels[k]}: {ver.reason}")
        worst = ver.checks
    info_extra["a0"] = float(info["a0"])
    if "ratio" in info:
        info_extra["weight_ratio"] = float(info["ratio"])
    # Exact rational proof at every grid point (per distinct block: cheap).
    exact = None
    for k, b in enumerate(vb):
        res = prove_structured(b, P0, Pf, rate, info)
        if not res.ok and res.verification == "exact":
            return fail(f"common certificate fails the exact check at grid point "
                        f"{labels[k]}: {res.reason}")
        exact = res if exact is None or exact.ok else exact
    bound = max((transient_bound(blocks=b, P0=P0, Pf=Pf, info=info) for b in vb),
                key=lambda x: x[1])
    info_extra["solve_seconds"] = time.perf_counter() - t0
    cert = Certificate.proven(
        "robust", float(rate), f"verified at all {len(vb)} grid points: common P0, P_i "
        f"re-checked block-wise in numpy; decay rate {rate:.6g} 1/s",
        blocks={"P0": P0, "a0": float(info["a0"]), "P_followers": Pf,
                **{k: v for k, v in info.items() if k != "a0"}},
        checks=worst, extras=info_extra)
    return with_exact(cert, exact, bound)


# --------------------------------------------------------------------------- envelope
class EnvelopeBuilder:
    """Closed loops of a spec's fixed gains at other speeds and relative headings.

    Parameters
    ----------
    spec : symform.fleet.spec.FleetSpec
        A 3DOF path-following spec (the paper's default). Its design (at ``spec.speed``)
        gives the gains ``K0`` and ``[K1 K2]`` used at every grid point. A heterogeneous
        ``[[followers]]`` spec works too: each follower keeps its own model and gain and is
        linearized at its design speed shifted by the same amount as the leader's (the
        envelope's speed is the leader's).
    lateral_separation : float
        ``dbar_y`` of Eq 10's rotation term (0 = dropped, as in Eq 11).
    """

    def __init__(self, spec, lateral_separation: float = 0.0) -> None:
        if getattr(spec, "is_6dof", False):
            raise CertifySpecError("the robust envelope is built for 3DOF path-following "
                                   "specs (paper-remus-3dof, remus100-3dof); 6DOF is not "
                                   "supported yet")
        self.spec = spec
        self.design = spec.design()
        fleet = self.design.fleet
        self.n = fleet.n_followers
        self.topology = spec.topology
        self.K0 = np.asarray(self.design.leader_gain, dtype=float)
        self.C0 = np.asarray(fleet.leader.C, dtype=float)
        self.lateral = float(lateral_separation)
        self.feedforward = bool(getattr(self.design, "leader_speed_feedforward", False))
        self.speed0 = float(spec.speed)
        # follower types: (model name, speed offset from the leader's, gain, C)
        entries = [{"model": spec.model, "speed": spec.speed, **e}
                   for e in (getattr(spec, "follower_specs", None) or ())
                   for _ in range(int(e.get("count", 1)))] or \
            [{"model": spec.model, "speed": spec.speed}] * self.n
        self._types: list[tuple[str, float, np.ndarray, np.ndarray]] = []
        self._type_of: list[int] = []
        for entry, K, blk in zip(entries, self.design.follower_gains, fleet.followers):
            t = (str(entry["model"]), float(entry["speed"]) - self.speed0,
                 np.asarray(K, dtype=float), np.asarray(blk.C, dtype=float))
            for k, u in enumerate(self._types):
                if u[0] == t[0] and u[1] == t[1] and np.array_equal(u[2], t[2]) \
                        and np.array_equal(u[3], t[3]):
                    self._type_of.append(k)
                    break
            else:
                self._type_of.append(len(self._types))
                self._types.append(t)
        self.heterogeneous = len(self._types) > 1
        self.K = self._types[0][2]
        self.Cf = self._types[0][3]
        self._lin: dict[tuple[str, float], Any] = {}
        self._numerics: dict[str, Any] = {}

    def numeric_of(self, model: str):
        """The path-following model (Eq 20-23) of vehicle ``model``, compiled once."""
        if model not in self._numerics:
            from symform.fleet.vehicle import path_following_model

            vm = self.spec.vehicle_model if model == self.spec.model else None
            if vm is None:
                from symform.vehicles import load

                vm = load(model)
            self._numerics[model] = path_following_model(vm)
        return self._numerics[model]

    @property
    def numeric(self):
        """The leader's path-following model (Eq 20-23) compiled once by the numeric layer."""
        return self.numeric_of(self.spec.model)

    def models(self) -> list[tuple[Any, float]]:
        """``(numeric model, design speed)`` of every distinct vehicle model."""
        out = {self.spec.model: (self.numeric, self.speed0)}
        for name, off, _, _ in self._types:
            out.setdefault(name, (self.numeric_of(name), self.speed0 + off))
        return list(out.values())

    def prefetch(self, speeds: Sequence[float]) -> None:
        """Trim at every new speed and linearize them in one batch (``linearize_batch``)."""
        wanted = {(self.spec.model, round(float(s), 12)) for s in speeds}
        wanted |= {(name, round(float(s) + off, 12)) for s in speeds
                   for name, off, _, _ in self._types}
        todo = sorted(wanted - set(self._lin))
        for name in sorted({k[0] for k in todo}):
            sp_ = [k[1] for k in todo if k[0] == name]
            nm = self.numeric_of(name)
            trims = [nm.trim(speed=v) for v in sp_]
            batch = nm.linearize_batch(trims)
            for k, v in enumerate(sp_):
                self._lin[(name, v)] = batch[k]

    def vehicle_at(self, speed: float, model: str | None = None):
        """The path-following linearization (Eq 20-24) at ``speed``: the numeric layer's
        ``LinearModel`` (``A``, ``B``, ``states``; cached)."""
        key = (model or self.spec.model, round(float(speed), 12))
        if key not in self._lin:
            nm = self.numeric_of(key[0])
            self._lin[key] = nm.linearize_batch([nm.trim(speed=key[1])])[0]
        return self._lin[key]

    def _follower(self, kind: int, speed: float, heading: float):
        """``(F, E0, Ef, states)`` of follower type ``kind`` at the leader's ``speed``."""
        name, off, _, _ = self._types[kind]
        veh = self.vehicle_at(speed + off, name)
        states = tuple(str(x) for x in veh.states)
        D, E = heading_coupling(states, speed + off, heading, self.lateral)
        return self._assemble_follower(kind, veh.A, veh.B, states, D, E)

    def _assemble_follower(self, kind: int, A: np.ndarray, B: np.ndarray,
                           states: tuple[str, ...], D: np.ndarray, E: np.ndarray,
                           absolute: bool = False):
        _, _, K, Cf = self._types[kind]
        n, m = B.shape
        A_aug = np.block([[A, np.zeros((n, 1))], [D, np.zeros((1, 1))]])
        B_aug = np.vstack([B, np.zeros((1, m))])
        # (B K) Cf, the order the design uses, so the blocks are bitwise the designed ones
        F = A_aug + (B_aug @ np.abs(K) @ np.abs(Cf) if absolute else B_aug @ K @ Cf)
        E0 = np.zeros((n + 1, n))
        E0[n, :] = E
        Ef = np.zeros((n + 1, n + 1))
        Ef[n, :n] = E
        if self.feedforward:
            # the designed law's source-speed feedforward (symform.fleet.lqr.design)
            u = states.index("u")
            ff = (B_aug @ np.abs(K) @ np.abs(Cf)[:, u] if absolute
                  else -B_aug @ (K @ Cf)[:, u])
            E0[:, u] += ff
            Ef[:, u] += ff
        return F, E0, Ef, states

    def blocks(self, speed: float, heading: float = 0.0, n: int | None = None) -> ClosedLoopFleet:
        """The closed-loop blocks at ``speed`` (m/s) and relative heading (rad).

        ``n`` overrides the number of followers (the envelope searches use a 3-follower
        template: for identical star/chain followers the common LMIs do not depend on n;
        ignored for a heterogeneous spec, whose followers are all built).
        """
        veh = self.vehicle_at(speed)
        L = veh.A + veh.B @ self.K0 @ self.C0
        states = tuple(str(x) for x in veh.states)
        built = [self._follower(k, speed, heading) for k in range(len(self._types))]
        return self._fleet(L, states, built, n)

    def assemble(self, vehicle, coupling, n: int | None = None, *,
                 absolute: bool = False) -> ClosedLoopFleet:
        """The closed-loop blocks from given ``A, B`` and Eq 10 rows ``D, E``.

        The blocks are linear in ``(A, B, D, E)`` with the fixed gains as coefficients;
        :meth:`blocks` is ``assemble`` of the numeric linearization.

        Parameters
        ----------
        vehicle : callable
            ``vehicle(model_name, speed_offset) -> (A, B, states)``.
        coupling : callable
            ``coupling(states, speed_offset) -> (D, E)`` (1 x len(states) rows).
        n : int, optional
            Number of followers (see :meth:`blocks`).
        absolute : bool
            Use ``|gain|`` coefficients: given entrywise radii of ``A, B, D, E`` the blocks
            are then entrywise radii of the closed loop (symform.certify.envelope_interval).
        """
        A, B, states = vehicle(self.spec.model, 0.0)
        L = A + (B @ np.abs(self.K0) @ np.abs(self.C0) if absolute else B @ self.K0 @ self.C0)
        built = []
        for k, (name, off, _, _) in enumerate(self._types):
            Af, Bf, fstates = vehicle(name, off)
            D, E = coupling(fstates, off)
            built.append(self._assemble_follower(k, Af, Bf, fstates, D, E, absolute))
        return self._fleet(L, states, built, n)

    def _fleet(self, L: np.ndarray, states: tuple[str, ...], built: list,
               n: int | None) -> ClosedLoopFleet:
        if not self.heterogeneous:
            n_f = self.n if n is None else int(n)
            F, E0, Ef, fstates = built[0]
            return ClosedLoopFleet.identical(L, F, E0, n_f, self.topology,
                                             Ef if self.topology == "chain" else None,
                                             states, fstates + ("e_x",))
        Fs = [built[k][0] for k in self._type_of]
        couplings = []
        for i, k in enumerate(self._type_of):
            if self.topology == "chain" and i > 0:
                couplings.append((i - 1, built[k][2]))
            else:
                couplings.append((-1, built[k][1]))
        return ClosedLoopFleet.from_blocks(L, Fs, couplings)

    def affine_in_speed(self, lo: float, hi: float) -> bool:
        """Whether the closed loop is affine in the speed on ``[lo, hi]`` (checked at 2 inner
        points), so that the end speeds are polytope vertices."""
        b_lo, b_hi = self.blocks(lo), self.blocks(hi)
        for t in (1 / 3, 2 / 3):
            b = self.blocks(lo + t * (hi - lo))
            for X, Y, Z in ((b.leader_block, b_lo.leader_block, b_hi.leader_block),
                            (b.follower_blocks[0], b_lo.follower_blocks[0],
                             b_hi.follower_blocks[0])):
                if not np.allclose(X, (1 - t) * Y + t * Z, rtol=1e-9, atol=1e-12):
                    return False
        return True


def _grid(lo: float, hi: float, points: int) -> list[float]:
    if points < 2 or hi <= lo:
        return [float(lo)]
    return [float(x) for x in np.linspace(lo, hi, points)]


#: followers in the template fleet of the envelope searches
TEMPLATE_FOLLOWERS = 3

#: Decay rate (1/s) the envelope searches certify: "exponentially stable" with a rate that
#: is positive (a certificate at alpha = 0 is refused) yet small enough not to shrink the
#: envelope.
SEARCH_ALPHA = 1e-6

#: How :func:`certify_spec_robust` proves the envelope on the continuum.
ENVELOPE_PROOFS = ("auto", "hull", "interval")


def _envelope_cert(builder: EnvelopeBuilder, speeds: Sequence[float],
                   headings: Sequence[float], n: int | None = None, **kw) -> Certificate:
    verts, labels = [], []
    try:
        builder.prefetch(speeds)
        for s in speeds:
            for h in headings:
                verts.append(builder.blocks(s, h, n))
                labels.append(f"(u = {s:.4g} m/s, dpsi = {math.degrees(h):.4g} deg)")
    except SymformError as exc:
        return Certificate.not_certified(
            "robust", f"cannot linearize the envelope: {' '.join(str(exc).split())}")
    return certify_robust(verts, labels=labels, **kw)


def _largest_certified(ok, upper: float, steps: int) -> float | None:
    """Largest ``x`` in ``[0, upper]`` with ``ok(x)``, by bisection (``ok`` monotone).

    ``upper`` itself when it passes, ``None`` when not even ``0`` does.
    """
    if ok(upper):
        return upper
    if not ok(0.0):
        return None
    a, b = 0.0, upper
    for _ in range(steps):
        mid = 0.5 * (a + b)
        if ok(mid):
            a = mid
        else:
            b = mid
    return a


def largest_speed_interval(builder: EnvelopeBuilder, lo: float, hi: float, *,
                           points: int = 6, steps: int = 6
                           ) -> tuple[tuple[float, float] | None, str]:
    """Largest certified ``[s0 - w, s0 + w]`` (clipped to ``[lo, hi]``) around the design
    speed ``s0``, by bisection on ``w`` (common Lyapunov function at
    ``alpha = SEARCH_ALPHA``, on a grid of ``points`` speeds). Speeds the vehicle cannot
    trim at count as not certified.

    Returns the interval (None if not even ``s0`` certifies) and why it stops there.
    """
    s0 = float(builder.spec.speed)
    wmax = max(s0 - lo, hi - s0)
    last = {"reason": "reached the search range"}

    def ok(w: float) -> bool:
        a, b = max(lo, s0 - w), min(hi, s0 + w)
        if b > a:
            # proved on the whole interval when the loop is polynomial in the speed
            got, info = prove_speed_envelope(builder, a, b, [0.0], n=TEMPLATE_FOLLOWERS,
                                             alpha=SEARCH_ALPHA)
            if got is not None:
                return True
            if "speed_dependence" in info and "polynomial" in info["speed_dependence"] \
                    and "cannot be linearized" in info.get("envelope_proof_reason", ""):
                last["reason"] = info["envelope_proof_reason"]
                return False
        cert = _envelope_cert(builder, _grid(a, b, points), [0.0], TEMPLATE_FOLLOWERS,
                              alpha=SEARCH_ALPHA)
        if not cert.certified:
            last["reason"] = f"[{a:.4g}, {b:.4g}] m/s: {cert.reason}"
        return cert.certified

    w = _largest_certified(ok, wmax, steps)
    sym = (f"symmetric about the design speed {s0:.4g} m/s (clipped to the search range "
           f"[{lo:.4g}, {hi:.4g}]), so the lower end is set by the upper one; the next wider "
           f"interval fails: ")
    if w is None:
        return None, sym + last["reason"]
    return (max(lo, s0 - w), min(hi, s0 + w)), sym + last["reason"]


def largest_heading(builder: EnvelopeBuilder, speeds: Sequence[float], *, points: int = 5,
                    hmax: float = math.pi / 2, steps: int = 7) -> tuple[float | None, str]:
    """Largest ``h <= hmax`` such that the relative headings ``[-h, h]`` (with ``speeds``) are
    certified with a common Lyapunov function (``alpha = SEARCH_ALPHA``): on the whole box
    ``[speeds[0], speeds[-1]] x [-h, h]`` by :func:`~symform.certify.envelope.prove_envelope`
    when the loop is polynomial in the speed and affine in (cos, sin) of the heading, else on
    a grid of ``points`` headings. The reason says which."""
    last = {"reason": "reached the search bound"}
    box = len(speeds) > 1 and float(speeds[0]) < float(speeds[-1])
    proven: set[float] = set()

    def ok(h: float) -> bool:
        if box and h > 0:
            got, _ = prove_envelope(builder, float(speeds[0]), float(speeds[-1]), -h, h,
                                    n=TEMPLATE_FOLLOWERS, alpha=SEARCH_ALPHA)
            if got is not None:
                proven.add(h)
                return True
        cert = _envelope_cert(builder, speeds, _grid(-h, h, points), TEMPLATE_FOLLOWERS,
                              alpha=SEARCH_ALPHA)
        if not cert.certified:
            last["reason"] = f"+-{math.degrees(h):.4g} deg: {cert.reason}"
        return cert.certified

    h = _largest_certified(ok, hmax, steps)
    how = (f"proven on the whole box [{speeds[0]:.4g}, {speeds[-1]:.4g}] m/s x "
           f"[-h, h]; " if h in proven else
           f"checked on {points} grid headings only; " if h is not None and h > 0 else "")
    return h, how + last["reason"]


#: refine the between-grid bound up to this many speeds per heading
BETWEEN_MAX_POINTS = 4001


def between_grid_bound(builder: EnvelopeBuilder, cert: Certificate, lo: float, hi: float,
                       headings: Sequence[float], *, start_points: int = 41,
                       max_points: int = BETWEEN_MAX_POINTS) -> dict[str, Any]:
    """Extend ``cert`` to every speed in ``[lo, hi]`` (see the module docstring).

    Returns extras: ``between_grid`` (``"bounded"``: the interpolation bound closes with the
    estimated curvature; ``"grid only"``; or ``"failed"``), ``between_grid_check`` (bool:
    every checked speed passed), ``between_grid_reason``, and the numbers of the bound
    (``between_grid_points``, ``curvature_bound``, ``interpolation_error_bound``,
    ``min_residual_eig``).
    """
    info = {k: v for k, v in cert.blocks.items() if k in ("a0", "ratio")}
    P0, Pf, alpha = cert.blocks["P0"], cert.blocks["P_followers"], float(cert.decay_rate)
    if builder.blocks(lo, headings[0]).n_states > DENSE_CHECK_MAX_STATES:
        return {"between_grid": "grid only", "between_grid_check": True,
                "between_grid_reason": "checked at the grid points only (fleet too large "
                                       "for the dense interpolation bound)"}
    m = max(3, int(start_points))
    out: dict[str, Any] = {}
    prev_kappa: float | None = None
    while True:
        grid = _grid(lo, hi, m)
        d = (hi - lo) / (m - 1)
        builder.prefetch(grid)
        mu, kappa, pnorm = np.inf, 0.0, 0.0
        for h in headings:
            prev: list[np.ndarray] = []
            for s in grid:
                Ft, Pt = scaled_dense(builder.blocks(s, h), P0, Pf, info)
                ver = check_dense(Ft, Pt, alpha)
                if not ver.ok:
                    return {"between_grid": "failed", "between_grid_check": False,
                            "between_grid_points": m,
                            "between_grid_reason": f"at u = {s:.6g} m/s, dpsi = "
                                                   f"{math.degrees(h):.4g} deg: {ver.reason}"}
                R = Ft.T @ Pt + Pt @ Ft + 2.0 * alpha * Pt
                mu = min(mu, float(np.linalg.eigvalsh(-0.5 * (R + R.T))[0]))
                pnorm = max(pnorm, float(np.linalg.norm(Pt, 2)))
                prev.append(Ft)
                if len(prev) == 3:
                    kappa = max(kappa, float(np.linalg.norm(prev[0] - 2 * prev[1] + prev[2], 2))
                                / d ** 2)
                    prev.pop(0)
        raw, kappa = kappa, 2.0 * kappa  # safety factor on the finite-difference estimate
        err = 2.0 * pnorm * kappa * d ** 2 / 8.0
        out = {"between_grid_points": m, "curvature_bound": kappa,
               "interpolation_error_bound": err, "min_residual_eig": mu,
               "between_grid_check": True}
        # Proven only on a refined grid whose curvature stays within the coarser level's
        # (inflated) estimate: a single grid can alias a bump between its points.
        consistent = prev_kappa is not None and raw <= prev_kappa
        if consistent and err <= 0.5 * mu:
            out["between_grid"] = "bounded"
            out["between_grid_reason"] = (
                f"every speed covered: on a {m}-point grid lambda_min(residual) >= {mu:.3g} > "
                f"2 ||P|| d^2/8 kappa = {err:.3g} (kappa = {kappa:.3g}: 2x the largest "
                f"finite-difference |F''|, an estimate)")
            return out
        need = (int(math.ceil((hi - lo) / math.sqrt(4.0 * mu / (2.0 * pnorm * kappa)))) + 1
                if kappa > 0 else 0)
        m_next = max(need, 2 * m - 1)
        if m_next > max_points:
            out["between_grid"] = "grid only"
            out["between_grid_reason"] = (
                f"checked at {m} grid speeds only: the interpolation bound would need "
                f"{m_next} > {max_points} points")
            return out
        prev_kappa, m = kappa, m_next


@captured_warnings
@small_blas
def certify_spec_robust(spec, *, speeds: tuple[float, float] = (1.0, 2.0),
                        speed_points: int = 11, headings_deg: Sequence[float] | None = None,
                        search: bool = True, search_speeds: tuple[float, float] = (0.5, 3.0),
                        search_steps: int = 6, lateral_separation: float = 0.0,
                        solver: str = "clarabel", progress: bool = False,
                        envelope_proof: str = "auto") -> Certificate:
    """Robust certificate of a spec's gains over speeds (and headings) + the largest
    certified speed interval and relative heading.

    The returned certificate is for the grid ``speeds`` x ``headings_deg`` (default: the
    speed grid at parallel headings); ``extras`` add ``largest_speed_interval`` (the largest
    interval around the design speed inside ``search_speeds``) and ``largest_heading_deg``
    (at the envelope's speeds), both searched with ``alpha = SEARCH_ALPHA`` when ``search`` by
    ``search_steps`` bisection steps.

    ``envelope_proof`` chooses how the envelope is proved on the continuum: ``"hull"``
    (the convex hull of ``(s, s^2)`` x arcs, :mod:`symform.certify.envelope`, when SymPy
    shows the loop polynomial in the speed), ``"interval"`` (interval arithmetic on the
    grid's ``P``, :mod:`symform.certify.envelope_interval`, any smooth model) or
    ``"auto"`` (the hull, else interval arithmetic).
    """
    envelope_proof = check_name(envelope_proof, "envelope_proof", ENVELOPE_PROOFS)
    lo, hi = float(speeds[0]), float(speeds[1])
    if not 0 < lo <= hi:
        raise CertifySpecError(f"speed envelope ({lo}, {hi}) must satisfy 0 < lo <= hi; "
                               "give speeds in m/s")
    builder = EnvelopeBuilder(spec, lateral_separation=lateral_separation)
    heading_values = [as_real(h, "headings_deg", lo=-180.0, hi=180.0,
                              error=CertifySpecError) for h in (headings_deg or [0.0])]
    headings = [math.radians(h) for h in heading_values]
    heading_list = tuple(float(h) for h in heading_values)
    grid = _grid(lo, hi, speed_points)
    with progress_bar(progress, total=3 if search else 1,
                      description="robust certificate") as bar:
        cert = _envelope_cert(builder, grid, headings, solver=solver)
        try:
            affine = builder.affine_in_speed(lo, hi)
        except SymformError:
            affine = False
        between: dict[str, Any] = {}
        proof: dict[str, Any] = {}
        proved = None
        h_lo, h_hi = min(headings), max(headings)
        box = h_hi > h_lo
        hull = envelope_proof != "interval"
        if hull and hi > lo and box:
            # The box proof: (s, s^2) hull x arc of (cos, sin) (symform.certify.envelope).
            # Tried even when the grid LMI failed: the grid lies in the box, and its 9-27
            # vertices are a smaller (better conditioned) problem than the grid's.
            proved, proof = prove_envelope(builder, lo, hi, h_lo, h_hi, solver=solver)
        elif hull and cert.certified and hi > lo:
            # The continuum proof (convex hull of (s, s^2), symform.certify.envelope).
            proved, proof = prove_speed_envelope(builder, lo, hi, headings, solver=solver)
        if (proved is None and envelope_proof != "hull" and cert.certified
                and (hi > lo or box)):
            # Interval arithmetic on the grid's P (symform.certify.envelope_interval): any
            # smooth model, also where the hull is not available or its LMI failed.
            hull_reason = proof.get("envelope_proof_reason")
            proved, proof = prove_interval_envelope(builder, lo, hi, h_lo, h_hi, cert)
            if proved is None and hull_reason:
                proof["envelope_proof_reason"] = (f"{hull_reason}; "
                                                  f"{proof['envelope_proof_reason']}")
        if proved is not None:
            grid_note = (cert.reason if cert.certified else
                         f"the grid LMI alone was not solved ({cert.reason}); the grid "
                         f"lies in the proved box")
            cert = proved.with_extras(
                **{**cert.extras, **{k: v for k, v in proved.extras.items()
                                     if k not in ("grid_points", "eigenvalue_unstable_points")}},
                grid_decay_rate=cert.decay_rate if cert.certified else None, **proof)
            cert = cert.replace(reason=f"{proof['envelope_proof_reason']}; {grid_note}")
            # between the grid speeds nothing is left to bound: the hull proof covers them
            between = {"between_grid": "proven", "between_grid_check": True,
                       "between_grid_points": int(proof.get("envelope_vertices", 0)),
                       "between_grid_reason": proof["envelope_proof_reason"]}
        elif cert.certified and hi > lo:
            cert = cert.with_extras(**proof)
            between = between_grid_bound(builder, cert, lo, hi, headings,
                                         start_points=4 * (speed_points - 1) + 1)
            if between["between_grid"] == "failed":
                cert = cert.revoked(f"certified at the {speed_points} grid speeds but not "
                                    f"between them: {between['between_grid_reason']}")
            else:
                cert = cert.replace(reason=f"{cert.reason}; between grid speeds: "
                                           f"{between['between_grid_reason']}")
        bar.advance()
        found: dict[str, Any] = {}
        if search:
            bar.update(description="robust: largest certified speed interval")
            interval, why = largest_speed_interval(builder, *search_speeds, steps=search_steps)
            found["speed_search_range"] = [float(x) for x in search_speeds]
            found["search_basis"] = ("speed interval: proved on the whole interval (convex "
                                     "hull of (s, s^2)) when the loop is polynomial in the "
                                     "speed, else 6 grid speeds; headings: proved on the "
                                     "box speeds x [-h, h] (hull x arc triangles) when "
                                     "the loop is affine in (cos, sin), else 5 grid "
                                     "headings per +-h; common V at alpha = 1e-6 1/s")
            found["largest_speed_interval"] = None if interval is None else list(interval)
            found["speed_interval_limit"] = why
            bar.advance()
            bar.update(description="robust: largest certified relative heading")
            at = grid if cert.certified else [float(spec.speed)]
            h, why = largest_heading(builder, at, hmax=math.pi,
                                     steps=search_steps)
            found["largest_heading_deg"] = None if h is None else float(math.degrees(h))
            found["heading_limit"] = why
            found["heading_search_speeds"] = [float(at[0]), float(at[-1])]
            bar.advance()
    # "proven" only where the LMIs imply every speed and heading of the range: at one
    # heading, one speed, a closed loop affine in the speed or the convex-hull proof of
    # symform.certify.envelope; a heading range only by the box proof (prove_envelope;
    # with one speed it stays checked at its grid headings). The interpolation bound rests
    # on an estimated curvature, so "bounded" stays "grid-only" (see between_grid).
    if not cert.certified:
        status = "not certified"
    elif proved is not None or (not box and (hi == lo or affine)):
        status = "proven"
    else:
        status = "grid-only"
    envelope = SpeedEnvelope(
        speed=(lo, hi), heading_deg=(min(heading_list), max(heading_list)), status=status,
        design_speed=float(spec.speed), headings=heading_list,
        lateral_separation=float(lateral_separation), affine_in_speed=bool(affine),
        between_grid=between, search=found)
    return cert.replace(envelope=envelope)
