r"""A certified region of attraction of one vehicle's nonlinear closed loop.

**What is certified.** For one vehicle of a 3DOF path-following spec (the leader's loop of
Eq 20-23, or a follower with its formation error ``e_x`` while its reference runs at trim)
under the simulation's guidance law (``mu = mu_trim + K zeta``, inputs
saturated at the model's bounds, ``d_perp`` clipped to ``+-cross_track_limit``, ``e_x`` to
``+-along_track_limit``, ``theta_p`` wrapped), an ellipsoid ``E = {z : z^T P z <= 1}`` in
the deviation coordinates ``z = x - x_trim`` such that every trajectory starting in ``E``
stays in ``E`` and converges to the trim exponentially (rate ``alpha``).

**Method.** (1) *The smooth vehicle dynamics* on a box ``B`` of states (and the whole input
range) are written by the mean-value theorem as ``f(x, mu) - f(x_trim, mu_trim) =
[A B](xi) (z, mu - mu_trim)`` with every entry of the Jacobian ``[A B](xi)`` enclosed in an
interval over ``B`` (mpmath interval arithmetic on the SymPy Jacobian, outward rounded):
a norm-bounded uncertainty ``[A B] = [A_c B_c] + sum_k r_k delta_k e_ik f_k^T``,
``|delta_k| <= 1``. This covers the kinematic ``sin``/``cos`` terms and the speed products
exactly on ``B`` (a sector bound valid inside the ellipsoid, since ``E`` is kept in ``B``).
(2) *Saturation* of the inputs about trim (``u_lim = min(upper - mu_trim, mu_trim - lower)``,
a symmetric bound inside the asymmetric one) with the generalized sector condition of
Tarbouriech et al. / Hu & Lin: the dead zone ``psi(Kz) = Kz - sat(Kz)`` satisfies
``psi^T W (psi - G z) <= 0`` wherever ``|(K - G)_i z| <= u_lim_i``. (3) The LMI in
``Q = P^-1``, ``Y = G Q``, ``S = W^-1`` and S-procedure multipliers ``Lambda``::

    [[He((A_c + B_c K) Q) + 2 alpha Q + H Lambda H^T,  -B_c S + Y^T,  Ex^T],
     [*,                                               -2 S,          Eu^T],
     [*,                                               *,          -Lambda]] < 0
    [[Q, (K_i Q - Y_i)^T], [*, u_lim_i^2]] >= 0,     Q_jj <= b_j^2  (E inside B)

with ``Ex = F_x [I; K] Q``, ``Eu = -F_u S`` (rows ``f_k^T``), and ``E`` inside the guidance
clipping limits (so the clipping is inactive on ``E``). The box ``B`` is scaled by
bisection (largest feasible), the ellipsoid maximises its extent in ``d_perp`` and
``theta_p``; the result is re-checked in numpy (eigenvalues of the LMI matrices with
margins). **Assumptions:** the reference (for a follower) is at trim; the saturation
bound is the symmetric part of the input range; the model is smooth on ``B``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from symform._checks import as_int
from symform.certify._args import CertifySpecError
from symform.certify.certificate import Certificate

__all__ = ["certify_region", "region_boundary", "RegionProblem"]

#: Decay rate (1/s) required inside the region.
REGION_ALPHA = 1e-3


class RegionProblem:
    """The data of one vehicle's region LMI (see the module docstring)."""

    def __init__(self, spec, vehicle: str = "leader", index: int = 0) -> None:
        from symform.fleet.vehicle import path_following_model

        if vehicle not in ("leader", "follower"):
            raise CertifySpecError(f"region vehicle must be 'leader' or 'follower', got "
                                   f"{vehicle!r}")
        if getattr(spec, "is_6dof", False):
            raise CertifySpecError("the certified region is built for 3DOF path-following "
                                   "specs (paper-remus-3dof, remus100-3dof)")
        self.vehicle = vehicle
        self.index = int(index)
        model, speed = spec.vehicle_model, float(spec.speed)
        entries = [{"model": spec.model, "speed": spec.speed, **e}
                   for e in (getattr(spec, "follower_specs", None) or ())
                   for _ in range(int(e.get("count", 1)))]
        if vehicle == "follower" and entries:
            if not 0 <= self.index < len(entries):
                raise CertifySpecError(f"follower index {self.index} is outside 0..."
                                       f"{len(entries) - 1}")
            entry = entries[self.index]
            speed = float(entry["speed"])
            if entry["model"] != spec.model:
                from symform.vehicles import load

                model = load(entry["model"])
        self.model = model
        self.nm = path_following_model(model)
        sm = self.nm.symbolic
        self.sm = sm
        names = [str(u) for u in sm.inputs]
        bounds = dict(sm.input_bounds or {})
        missing = [n for n in names if n not in bounds
                   or not all(math.isfinite(float(b)) for b in bounds[n])]
        if missing:
            raise CertifySpecError(
                f"a certified region needs input bounds: vehicle {spec.model!r} has none for "
                f"{', '.join(missing)}; add [inputs] bounds to the model (without them there "
                "is no saturation and the linear certificate applies)")
        self.speed = speed
        tr = self.nm.trim(speed=self.speed)
        self.x0 = np.asarray(tr.x, dtype=float)
        self.u0 = np.asarray(tr.u, dtype=float)
        lo = np.array([float(bounds[n][0]) for n in names])
        hi = np.array([float(bounds[n][1]) for n in names])
        self.u_lo, self.u_hi = lo, hi
        self.u_lim = np.minimum(hi - self.u0, self.u0 - lo)
        if not np.all(self.u_lim > 0):
            raise CertifySpecError("the trim input sits on an input bound; no region")
        self.states = [str(x) for x in sm.states]
        design = spec.design()
        if vehicle == "leader":
            K = np.asarray(design.leader_gain, float) @ np.asarray(design.fleet.leader.C, float)
            names_k = list(design.fleet.leader.states)
        else:
            if not 0 <= self.index < design.fleet.n_followers:
                raise CertifySpecError(f"the spec has no follower {self.index}")
            blk = design.fleet.followers[self.index]
            K = np.asarray(design.follower_gains[self.index], float) @ \
                np.asarray(blk.C, float)
            names_k = list(blk.states) + list(blk.error_names)
            self.states = self.states + ["e_x"]
        self.d_lim, self.e_lim = _guidance_limits(model, speed, K, names_k)
        if vehicle == "leader":
            self.e_lim = math.inf
        # round-off of the design (1e-18 cross terms) only hurts the solver
        K = np.where(np.abs(K) > 1e-12 * np.max(np.abs(K)), K, 0.0)
        self.K = K
        self.n = len(self.states)
        self.m = len(names)
        self.inputs = names

    # --------------------------------------------------------------- intervals
    def _jacobian_fun(self):
        import sympy as sp
        from mpmath import iv

        from symform.certify.interval import iv_abs, iv_sign

        if getattr(self, "_fun", None) is None:
            sm = self.sm
            J = sm.f.jacobian(sp.Matrix(list(sm.x))).row_join(
                sm.f.jacobian(sp.Matrix(list(sm.u))))
            # float coefficients of a model are exact binary rationals
            J = J.xreplace({c: sp.Rational(c) for c in J.atoms(sp.Float)})
            # numbers print as mpf(p)/mpf(q): mapped to intervals, so every constant and
            # operation is rounded outward
            self._fun = sp.lambdify(list(sm.x) + list(sm.u), list(J), modules=[
                {"mpf": iv.mpf, "sin": iv.sin, "cos": iv.cos, "Abs": iv_abs, "sign": iv_sign,
                 "sqrt": iv.sqrt, "exp": iv.exp, "pi": iv.pi}, "mpmath"])
            self._shape = J.shape
        return self._fun, self._shape

    def closed_loop_at_trim(self) -> np.ndarray:
        """The linearized closed loop ``A + B K`` at the trim (the design's, in ``z``)."""
        lo, hi = self.jacobian_intervals(np.zeros(len(self.sm.x)), inputs_at_trim=True)
        J = 0.5 * (lo + hi)
        return J[:, :self.n] + J[:, self.n:] @ self.K

    def jacobian_intervals(self, box: np.ndarray, inputs_at_trim: bool = False
                           ) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper enclosures of ``[A B]`` over states ``x_trim +- box`` and inputs
        within their bounds (mpmath interval arithmetic)."""
        from mpmath import iv

        fun, (rows, cols) = self._jacobian_fun()
        nx = len(self.sm.x)
        args = [iv.mpf([self.x0[j] - box[j], self.x0[j] + box[j]]) for j in range(nx)]
        # the saturated inputs range over the whole bounds (asymmetric about trim)
        if inputs_at_trim:
            args += [iv.mpf(self.u0[k]) for k in range(self.m)]
        else:
            args += [iv.mpf([self.u_lo[k], self.u_hi[k]]) for k in range(self.m)]
        M = fun(*args)
        lo = np.zeros((rows, cols))
        hi = np.zeros((rows, cols))
        for i in range(rows):
            for j in range(cols):
                v = iv.mpf(M[i * cols + j])
                lo[i, j] = float(v.a)
                hi[i, j] = float(v.b)
        # outward: one ulp-ish widening against the float conversion
        pad = 1e-12 * np.maximum(1.0, np.maximum(np.abs(lo), np.abs(hi)))
        lo, hi = lo - pad, hi + pad
        if self.vehicle == "follower":
            # e_x_dot = u_ref - u (reference at trim): one exact linear row, no uncertainty
            n0 = nx
            lo = np.insert(lo, n0, 0.0, axis=1)
            hi = np.insert(hi, n0, 0.0, axis=1)
            row = np.zeros((1, lo.shape[1]))
            row[0, self.states.index("u")] = -1.0
            lo = np.vstack([lo, row])
            hi = np.vstack([hi, row])
        return lo, hi


def _guidance_limits(model, speed: float, K: np.ndarray, states: list[str]
                     ) -> tuple[float, float]:
    """The guidance's clipping limits (``cross_track_limit``, ``along_track_limit``) of a
    vehicle with gain ``K``: :func:`symform.fleet.guidance_limits.planar_limits` at the
    vehicle's straight trim (approach angle 30 deg, speed margin 0.3 m/s), as the
    simulation's guidance computes them."""
    from symform.fleet.guidance_limits import gain_columns, planar_limits
    from symform.numeric import NumericModel

    numeric = model if isinstance(model, NumericModel) else NumericModel(model)
    lin = numeric.linearize(numeric.trim(speed=speed))
    idx = [lin.states.index(n) for n in ("u", "v", "r", "psi")]
    A, B = lin.A[np.ix_(idx, idx)], lin.B[idx, :]
    return planar_limits(A, B, gain_columns(K, states), math.radians(30.0), 0.3)


def _solve(prob: RegionProblem, box: np.ndarray, alpha: float, solver: str):
    """The region LMI for one box; returns ``(data, "ok")`` or ``(None, reason)``.

    Solved in coordinates scaled by the box (states) and the saturation bounds (inputs),
    so that every scaled bound is 1; ``data["Q"]`` is mapped back to ``z``.
    """
    import cvxpy as cp

    from symform.certify.lmi import solve_quietly

    n, m = prob.n, prob.m
    lo, hi = prob.jacobian_intervals(box[: len(prob.sm.x)])
    D = np.asarray(box, dtype=float)
    Us = np.asarray(prob.u_lim, dtype=float)
    col = np.concatenate([D, Us])
    C = 0.5 * (lo + hi) * col[None, :] / D[:, None]
    R = 0.5 * (hi - lo) * col[None, :] / D[:, None]
    Ac, Bc = C[:, :n], C[:, n:]
    K = prob.K * D[None, :] / Us[:, None]
    unc = [(i, j, R[i, j]) for i in range(n) for j in range(n + m) if R[i, j] > 0]
    Q = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((m, n))
    s = cp.Variable(m)
    S = cp.diag(s)
    kk = len(unc)
    lam = cp.Variable(kk) if kk else None
    Acl = Ac + Bc @ K
    top = Acl @ Q + Q @ Acl.T + 2 * alpha * Q
    H = np.zeros((n, kk))
    Fm = np.zeros((kk, n + m))
    for k, (i, j, r) in enumerate(unc):
        H[i, k] = r
        Fm[k, j] = 1.0
    off = -Bc @ S + Y.T
    if kk:
        top = top + H @ cp.diag(lam) @ H.T
        Ex = (Fm @ np.vstack([np.eye(n), K])) @ Q
        Eu = -(Fm @ np.vstack([np.zeros((n, m)), np.eye(m)])) @ S
        L = cp.bmat([[top, off, Ex.T], [off.T, -2 * S, Eu.T], [Ex, Eu, -cp.diag(lam)]])
    else:
        L = cp.bmat([[top, off], [off.T, -2 * S]])
    eps = 1e-5
    cons = [0.5 * (L + L.T) << -eps * np.eye(L.shape[0]), Q >> eps * np.eye(n), s >= eps]
    if kk:
        cons.append(lam >= eps)
    for i in range(m):
        row = K[i:i + 1, :] @ Q - Y[i:i + 1, :]
        M = cp.bmat([[Q, row.T], [row, np.ones((1, 1))]])
        cons.append(0.5 * (M + M.T) >> 0)
    cons += [Q[j, j] <= 1.0 for j in range(n)]
    d, th = prob.states.index("d_perp"), prob.states.index("theta_p")
    # largest sections along d_perp and theta_p: e^T Q^-1 e <= tau (Schur), minimise tau
    tau = cp.Variable(2)
    for k, j in enumerate((d, th)):
        e = np.zeros((n, 1))
        e[j] = 1.0
        cons.append(cp.bmat([[Q, e], [e.T, cp.reshape(tau[k], (1, 1), order="C")]]) >> 0)
    problem = cp.Problem(cp.Minimize(cp.sum(tau)), cons)
    status = solve_quietly(problem, solver)
    if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or Q.value is None:
        return None, f"region LMI status {status}"
    data = {"Q": np.asarray(Q.value), "Y": np.asarray(Y.value), "s": np.asarray(s.value),
            "lam": None if lam is None else np.asarray(lam.value), "H": H, "Fm": Fm,
            "Ac": Ac, "Bc": Bc, "K": K, "unc": unc}
    ok, why = _recheck(data, alpha)
    if not ok:
        return None, why
    data["Q_scaled"] = data["Q"]
    data["Q"] = D[:, None] * data["Q"] * D[None, :]
    return data, "ok"


def _recheck(data: dict, alpha: float) -> tuple[bool, str]:
    """numpy re-check (scaled coordinates, every bound 1) of the region LMI's solution:
    the solver's word is not taken, even for an ``optimal`` status."""
    Q, Y, s, lam = data["Q"], data["Y"], data["s"], data["lam"]
    Q = 0.5 * (Q + Q.T)
    n, m = Q.shape[0], Y.shape[0]
    if np.linalg.eigvalsh(Q)[0] <= 0 or np.any(s <= 0) or (lam is not None and
                                                              np.any(lam <= 0)):
        return False, "region LMI solution is not positive definite"
    K, Ac, Bc, H, Fm = data["K"], data["Ac"], data["Bc"], data["H"], data["Fm"]
    S = np.diag(s)
    Acl = Ac + Bc @ K
    top = Acl @ Q + Q @ Acl.T + 2 * alpha * Q
    off = -Bc @ S + Y.T
    if lam is not None:
        top = top + H @ np.diag(lam) @ H.T
        Ex = Fm @ np.vstack([np.eye(n), K]) @ Q
        Eu = -(Fm @ np.vstack([np.zeros((n, m)), np.eye(m)])) @ S
        L = np.block([[top, off, Ex.T], [off.T, -2 * S, Eu.T], [Ex, Eu, -np.diag(lam)]])
    else:
        L = np.block([[top, off], [off.T, -2 * S]])
    scale = max(1.0, float(np.max(np.abs(L))))
    if np.linalg.eigvalsh(0.5 * (L + L.T))[-1] > -1e-9 * scale:
        return False, "region LMI re-check: decay condition not negative definite in numpy"
    for i in range(m):
        row = K[i] @ Q - Y[i]
        # the ellipsoid lies in |(K - G)_i z| <= 1: row Q^-1 row^T <= 1
        if float(row @ np.linalg.solve(Q, row)) > 1.0 - 1e-9:
            return False, "region LMI re-check: saturation sector not valid on the ellipsoid"
    if np.any(np.diag(Q) > 1.0 - 1e-9):
        return False, "region LMI re-check: ellipsoid leaves the Jacobian box"
    return True, "ok"


def certify_region(spec, *, vehicle: str = "leader", index: int = 0,
                   alpha: float = REGION_ALPHA, solver: str = "clarabel",
                   steps: int = 8) -> Certificate:
    """Certified region of attraction (ellipsoid) of one vehicle (see the module doc).

    Parameters
    ----------
    spec : symform.fleet.spec.FleetSpec
        A 3DOF path-following spec with input bounds (``paper-remus-3dof``).
    vehicle : {"leader", "follower"}
        The leader's loop, or a follower with its formation error.
    index : int
        Which follower (0-based; a heterogeneous ``[[followers]]`` spec uses that entry's
        model, speed and gain).
    alpha : float
        Decay rate (1/s) required inside the region (``> 0``).
    steps : int
        Bisection steps on the size of the Jacobian box.

    Returns
    -------
    Certificate
        ``method="region"``; extras ``region`` (``states``, ``P``, ``level``),
        ``max_cross_track_offset`` (m, at zero heading error and trim otherwise) and
        ``max_heading_error_deg`` (at zero offset).
    """
    from symform.certify._args import check_alpha
    from symform.certify.lmi import solver_name

    alpha = check_alpha(alpha, "certify_region")
    if solver_name(solver) != "clarabel":
        raise CertifySpecError(
            "the region LMI needs the interior-point solver clarabel: SCS (first order) does "
            "not reach the accuracy its numpy re-check needs (every box fails it); drop "
            "--solver scs / use solver='clarabel'")
    index = as_int(index, "index", minimum=0, error=CertifySpecError)
    steps = as_int(steps, "steps", minimum=0, maximum=30, error=CertifySpecError)
    prob = RegionProblem(spec, vehicle, index)
    n = prob.n
    worst = float(np.max(np.linalg.eigvals(prob.closed_loop_at_trim()).real))
    if not worst < 0:
        return Certificate.not_certified(
            "region", f"no region of attraction: the {vehicle}'s loop linearized at the trim "
            f"has an eigenvalue with real part {worst:.6g} >= 0 (not exponentially stable)",
            extras={"vehicle": vehicle, "max_real_eigenvalue": worst})
    # box shape: generous per-state extents, scaled by rho (bisection)
    base = np.array([0.5, 0.5, 0.2, math.pi / 2, max(prob.d_lim, 1.0), 10.0][:n] +
                    ([] if n <= 6 else [10.0] * (n - 6)), dtype=float)
    names = prob.states
    base[names.index("d_perp")] = prob.d_lim if math.isfinite(prob.d_lim) else 20.0
    if "e_x" in names:
        base[names.index("e_x")] = prob.e_lim if math.isfinite(prob.e_lim) else 10.0
    best, best_rho, why = None, 0.0, "no feasible box"
    a, b = 0.0, 1.0
    got, why1 = _solve(prob, base, alpha, solver)
    if got is not None:
        best, best_rho = got, 1.0
    else:
        why = why1
        for _ in range(steps):
            mid = 0.5 * (a + b)
            got, w = _solve(prob, mid * base, alpha, solver)
            if got is None:
                b, why = mid, w
            else:
                a, best, best_rho = mid, got, mid
    extras: dict[str, Any] = {"vehicle": vehicle if vehicle == "leader" else
                              f"follower {index + 1}", "states": names, "speed": prob.speed,
                              "input_limits": dict(zip(prob.inputs, prob.u_lim.tolist())),
                              "cross_track_limit": prob.d_lim,
                              "region_method": "norm-bounded Jacobian enclosure (mpmath "
                              "intervals) + generalized sector condition for saturation"}
    if best is None:
        return Certificate.not_certified("region", f"no certified region: {why}",
                                         extras=extras)
    Q = 0.5 * (best["Q"] + best["Q"].T)
    P = np.linalg.inv(Q)
    P = 0.5 * (P + P.T)
    d, th = names.index("d_perp"), names.index("theta_p")
    extras.update(region={"states": names, "P": P, "level": 1.0},
                  max_cross_track_offset=float(1.0 / math.sqrt(P[d, d])),
                  max_heading_error_deg=float(math.degrees(1.0 / math.sqrt(P[th, th]))),
                  box_scale=best_rho, uncertain_entries=len(best["unc"]))
    reason = (f"certified: every start in {{z : z^T P z <= 1}} converges (decay rate "
              f"{alpha:g} 1/s) under input saturation, guidance clipping inactive on it; "
              f"cross-track offset up to {extras['max_cross_track_offset']:.3g} m at zero "
              f"heading error, heading error up to {extras['max_heading_error_deg']:.3g} deg")
    return Certificate.proven("region", float(alpha), reason, P=P, extras=extras)


def region_boundary(cert: Certificate, states: tuple[str, str] = ("d_perp", "theta_p"),
                    n: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """Boundary of the certified ellipsoid's section in two states (others at trim).

    Returns ``(x, y)`` arrays of ``n`` points (``theta_p`` in degrees).
    """
    reg = cert.extras.get("region") if cert.certified else None
    if not reg:
        raise CertifySpecError("the certificate has no certified region")
    names = list(reg["states"])
    try:
        i, j = names.index(states[0]), names.index(states[1])
    except ValueError:
        raise CertifySpecError(f"states {states} not in the region's {names}") from None
    P = np.asarray(reg["P"], dtype=float)
    Ps = P[np.ix_([i, j], [i, j])]
    t = np.linspace(0, 2 * np.pi, n)
    U = np.vstack([np.cos(t), np.sin(t)])
    L = np.linalg.cholesky(Ps / float(reg["level"]))
    Z = np.linalg.solve(L.T, U)
    x, y = Z[0], Z[1]
    if states[0] == "theta_p":
        x = np.degrees(x)
    if states[1] == "theta_p":
        y = np.degrees(y)
    return x, y
