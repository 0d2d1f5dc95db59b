"""Benchmark: 1,000 vehicles (1 leader, 999 followers) for 600 s, and the integrator choice.

Run: ``python benchmarks/bench_sim_fleet.py [--followers 999] [--quick]``

Measured in one run, on the same fleet and initial condition (seed 0), all adaptive
methods at rtol = atol = 1e-6:

1. symform ``simulate`` with the default ``method="auto"`` (for >= 10 vehicles
   ``solve_ivp`` RK45 on symform's stacked NumPy RHS) and with ``method="dopri5"``
   (the Dormand-Prince step compiled to C), wall time including its compile.
2. Baseline A, what a user writes today: ``scipy.integrate.solve_ivp`` (RK45) with a
   per-vehicle Python right-hand side (a loop over vehicles calling the model's
   lambdified scalar ``f`` and the guidance law). Its 600 s cost is *estimated* as
   ``nfev x (time per evaluation)``: ``nfev`` from baseline B (the two RHS agree to
   rounding, so RK45 takes the same steps), the per-evaluation time measured over
   repeated calls; ``--run-baseline`` integrates it for real (about 100 s).
3. Baseline B: solve_ivp (RK45) on symform's *stacked* NumPy RHS, run for real: the
   same integrator as A, so A/B is what the stacked evaluation buys. It is also what
   symform's default does for large fleets (B/default ~1). symform's stacked RHS is
   the guidance's one per-vehicle CasADi law mapped over the fleet, compiled to C when
   a compiler is available.
4. Fixed-step RK4 over stacked NumPy arrays at dt = 0.05 s (the previous default).
5. Accuracy of each against a reference (RK4, dt = 0.0125 s): max deviation of the
   regulated errors (cross-track and formation) over the run, so "same tolerances"
   means comparable accuracy, not just equal numbers.
6. Integrator variants on a 60 s horizon and the ``method="auto"`` crossover.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import sympy as sp

from symform.fleet.spec import FleetSpec
from symform.sim import InitialEnvelope, guidance_for_spec, sample_initial_state, simulate
from symform.sim.integrate import (
    integrate_casadi,
    integrate_dopri5,
    integrate_rk4,
    integrate_rk4_casadi,
    integrate_scipy,
    output_grid,
)

RTOL = ATOL = 1e-6


def naive_rhs_factory(g):
    """A per-vehicle Python RHS, as a user would write it around solve_ivp."""
    model = g.plant.model.symbolic.substituted()
    f = sp.lambdify(list(model.x) + list(model.u), list(model.f), "math")
    p = g.plant
    iu, iv, ir, ipsi, ix, iy = (p.index(n) for n in ("u", "v", "r", "psi", "x", "y"))
    nx, n = p.nx, g.n_vehicles
    lo, hi = p.lower, p.upper
    dlim = g.cross_track_limit
    elim = np.where(np.isfinite(g.along_track_limit), g.along_track_limit, 1e300)

    def rhs(t, y, comm=1.0):
        X = y.reshape(nx, n)
        out = np.empty((nx, n))
        for i in range(n):
            xi = X[:, i]
            ref = X[:, g.reference[i]]
            follower = g.reference[i] != i
            cross = xi[iy] - g.path_offset[i]
            theta = math.atan2(math.sin(xi[ipsi]), math.cos(xi[ipsi]))
            e = (ref[ix] - g.desired_distance - xi[ix]) if follower else 0.0
            ff = follower and comm and g.leader_speed_feedforward
            u_ref = ref[iu] if ff else g.speed
            dev = np.array([xi[iu] - u_ref, xi[iv], xi[ir], theta,
                            min(max(cross, -dlim[i]), dlim[i]),
                            comm * min(max(e, -elim[i]), elim[i])])
            u = np.clip(g.trim_input + g.gains[i] @ dev, lo, hi)
            out[:, i] = f(*xi, *u)
        return out.ravel()

    return rhs


def regulated_errors(g, X):
    out = []
    for k in range(X.shape[0]):
        along, cross, _ = g.path_errors(X[k])
        out.append(np.concatenate([cross, g.formation_error(along)]))
    return np.array(out)


def timed(fn, *args, **kw):
    t = time.perf_counter()
    out = fn(*args, **kw)
    return out, time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--followers", type=int, default=999)
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--quick", action="store_true", help="skip the reference and variants")
    ap.add_argument("--run-baseline", action="store_true",
                    help="also integrate baseline A for real (minutes) instead of estimating")
    args = ap.parse_args()
    n_f, T = args.followers, args.duration
    spec = FleetSpec().with_overrides(followers=n_f)
    g, _ = guidance_for_spec(spec)
    X0 = sample_initial_state(g, InitialEnvelope(), 0)
    print(f"fleet: 1 leader + {n_f} followers ({6 * (n_f + 1)} states), {T:g} s simulated, "
          f"rtol = atol = {RTOL:g}")

    res, t_sym = timed(simulate, g, X0, duration=T, rtol=RTOL, atol=ATOL, record_dt=1.0)
    print(f"symform simulate (method auto -> {res.method}): {t_sym:8.2f} s wall "
          f"(converged: {res.converged})")
    g2, _ = guidance_for_spec(spec)  # a fresh guidance: its compile is timed too
    res_dp, t_dp = timed(simulate, g2, X0, duration=T, method="dopri5", rtol=RTOL, atol=ATOL,
                         record_dt=1.0)
    g3, _ = guidance_for_spec(spec)
    _, t_compile = timed(getattr, g3, "compiled_dopri5")
    print(f"symform simulate method dopri5 (compiled step): {t_dp:8.2f} s wall incl. "
          f"{t_compile:.2f} s compile (converged: {res_dp.converged})")

    shape = X0.shape
    sol_vec, t_vec = timed(integrate_scipy, g.closed_loop, X0, output_grid(T, 1.0), None,
                           RTOL, ATOL)
    from scipy.integrate import solve_ivp

    counted = solve_ivp(lambda t, y: g.closed_loop(y.reshape(shape), 1.0).ravel(), (0.0, T),
                        X0.ravel(), method="RK45", rtol=RTOL, atol=ATOL)
    nfev = counted.nfev
    print(f"baseline B: solve_ivp RK45 on the stacked NumPy RHS: {t_vec:8.2f} s wall, "
          f"{nfev} RHS evaluations")

    naive = naive_rhs_factory(g)
    y0 = X0.ravel()
    diff = np.abs(naive(0.0, y0) - g.closed_loop(X0, 1.0).ravel()).max()
    reps = 5 if n_f >= 500 else 50
    _, t_rep = timed(lambda: [naive(0.0, y0 + 1e-3 * k) for k in range(reps)])
    per_eval = t_rep / reps
    t_naive = nfev * per_eval
    print(f"baseline A: solve_ivp RK45 with a per-vehicle Python RHS: {per_eval * 1e3:.2f} ms "
          f"per evaluation x {nfev} evaluations = {t_naive:8.1f} s (estimated; RHS agrees "
          f"with symform's to {diff:.1e})")
    if args.run_baseline:
        sol_a, t_naive = timed(solve_ivp, naive, (0.0, T), y0, method="RK45", rtol=RTOL,
                               atol=ATOL)
        print(f"baseline A run for real: {t_naive:8.1f} s wall, {sol_a.nfev} RHS evaluations, "
              f"final state differs from baseline B by "
              f"{np.abs(sol_a.y[:, -1] - counted.y[:, -1]).max():.1e}")
    res4, t_rk4 = timed(simulate, g, X0, duration=T, dt=0.05, method="rk4-numpy",
                        record_dt=1.0)
    print(f"rk4-numpy dt 0.05 (previous default): {t_rk4:8.2f} s wall")
    print(f"ratio baseline A / symform default: {t_naive / t_sym:7.1f}x")
    print(f"ratio baseline B / symform default: {t_vec / t_sym:7.2f}x (the same solve_ivp "
          "call; symform adds the recorded errors and inputs)")
    print(f"ratio baseline B / symform dopri5: {t_vec / t_dp:7.2f}x (excluding its compile: "
          f"{t_vec / max(t_dp - t_compile, 1e-9):.2f}x)")
    print(f"ratio rk4-numpy dt 0.05 / symform default: {t_rk4 / t_sym:7.2f}x")

    if args.quick:
        return
    ref = integrate_rk4(g.compiled_closed_loop or g.closed_loop, X0, T, 0.0125, 1.0)
    R = regulated_errors(g, ref.X)
    for name, X in ((f"symform {res.method}", res.X), ("symform dopri5", res_dp.X),
                    ("baseline B RK45", sol_vec.X),
                    ("rk4-numpy dt 0.05", res4.X)):
        err = np.abs(regulated_errors(g, X) - R).max()
        print(f"accuracy vs RK4 dt 0.0125 reference, {name}: max |error deviation| "
              f"{err:.2e} m")

    print("integrator variants (60 s horizon, wall s; dopri5 excluding its compile):")
    for label, nf in (("3 vehicles", 2), (f"{n_f + 1} vehicles", n_f)):
        gg, _ = guidance_for_spec(FleetSpec().with_overrides(followers=nf))
        X = sample_initial_state(gg, InitialEnvelope(), 0)
        grid = output_grid(60.0, 1.0)
        rows = {}
        _, rows["rk4 casadi SX"] = timed(integrate_rk4_casadi, gg.casadi_closed_loop(), X, 60.0,
                                         0.05, 1.0)
        _, rows["rk4 numpy"] = timed(integrate_rk4, gg.closed_loop, X, 60.0, 0.05, 1.0)
        _, rows["rk4 compiled rhs"] = timed(integrate_rk4, gg.compiled_closed_loop, X, 60.0,
                                            0.05, 1.0)
        step, rows["dopri5 compile"] = timed(getattr, gg, "compiled_dopri5")
        _, rows["dopri5"] = timed(integrate_dopri5, step, X, grid, None, RTOL, ATOL)
        _, rows["cvodes"] = timed(integrate_casadi, gg.casadi_closed_loop(), X, grid, None,
                                  RTOL, ATOL)
        _, rows["solve_ivp"] = timed(integrate_scipy, gg.closed_loop, X, grid, None, RTOL, ATOL)
        print(f"  {label}: " + ", ".join(f"{k} {v:.3f}" for k, v in rows.items()))
    print("crossover of method='auto' (600 s, wall s: CasADi RK4 dt 0.05, solve_ivp RK45 on "
          "the stacked RHS, dopri5 incl. compile):")
    for nf in (9, 39, 99, 199):
        gg, _ = guidance_for_spec(FleetSpec().with_overrides(followers=nf))
        X = sample_initial_state(gg, InitialEnvelope(), 0)
        _, a = timed(simulate, gg, X, method="rk4", record_dt=1.0)
        _, c = timed(simulate, gg, X, method="scipy", rtol=RTOL, atol=ATOL, record_dt=1.0)
        _, b = timed(simulate, gg, X, method="dopri5", rtol=RTOL, atol=ATOL, record_dt=1.0)
        print(f"  {nf + 1:4d} vehicles: rk4 casadi {a:.3f}, scipy {c:.3f}, dopri5 {b:.3f}")


if __name__ == "__main__":
    main()
