"""Benchmark: 1,000 6DOF REMUS 100 vehicles (12,000 states) for 600 s (issue 12).

Run: ``python benchmarks/bench_sim_6dof.py [--followers 999] [--subset 10]``

Measured in one run, on the same fleet (``examples/remus100-fleet.toml`` with 999
followers, all paths at 10 m depth) and initial condition (seed 0), adaptive methods at
rtol = atol = 1e-6:

1. symform ``simulate`` with ``method="auto"`` (for a 6DOF fleet of >= 10 vehicles the
   compiled Dormand-Prince step, ``dopri5``), wall time including its compile.
2. Baseline B: ``solve_ivp`` RK45 on symform's stacked right-hand side, run for real;
   its ``nfev`` is the number of evaluations baseline A needs (same integrator, the
   right-hand sides agree to rounding).
3. Baseline A (the planar benchmark's): ``solve_ivp`` RK45 with a per-vehicle Python
   right-hand side (a loop over vehicles calling the lambdified scalar 6DOF ``f`` and
   the guidance law). Its 600 s cost on the full fleet is *estimated* as ``nfev x
   (time per evaluation)``, the evaluation timed on the full fleet; it is also
   integrated for real on a subset (leader + ``--subset - 1`` followers: in the star
   topology those vehicles' trajectories do not depend on the others).
4. Accuracy: the regulated errors (cross-track, depth, formation) of the subset's
   vehicles in each run against a reference (``dopri5`` at rtol = atol = 1e-10 on the
   subset), max deviation over the run.
5. Per-vehicle cost of the compiled stacked right-hand side, 6DOF against planar
   (``paper-remus-3dof``), and of the per-vehicle Python one.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from symform.fleet.spec import FleetSpec
from symform.sim import InitialEnvelope, guidance_for_spec, sample_initial_state, simulate
from symform.sim.integrate import output_grid

RTOL = ATOL = 1e-6
SPEC = Path(__file__).resolve().parents[1] / "examples" / "remus100-fleet.toml"
BODY = ("u", "v", "w", "p", "q", "r", "phi", "theta")


def naive_rhs_factory(g):
    """A per-vehicle Python RHS of the 6DOF fleet, as a user would write it."""
    model = g.plant.model.symbolic.substituted()
    f = sp.lambdify(list(model.x) + list(model.u), list(model.f), "math")
    p = g.plant
    idx = {n: p.index(n) for n in p.states}
    nx, n = p.nx, g.n_vehicles
    lo, hi = p.lower, p.upper

    def clip(value, limit):
        return min(max(value, -limit), limit)

    def rhs(t, y, comm=1.0):
        X = y.reshape(nx, n)
        out = np.empty((nx, n))
        for i in range(n):
            xi = X[:, i]
            ref = X[:, g.reference[i]]
            trim = g.path_trim[i]
            follower = g.reference[i] != i
            dev = [xi[idx[s]] - trim[j] for j, s in enumerate(BODY)]
            theta = xi[idx["psi"]] - trim[8]
            theta = math.atan2(math.sin(theta), math.cos(theta))
            e = (ref[idx["x"]] - g.desired_distance - xi[idx["x"]]) if follower else 0.0
            dev += [theta, clip(xi[idx["y"]] - g.path_offset[i], g.cross_track_limit[i]),
                    clip(xi[idx["z"]] - g.path_depth[i], g.depth_limit[i]),
                    comm * clip(e, g.along_track_limit[i]) if follower else 0.0]
            u = np.clip(g.input_trim[i] + g.gains[i] @ np.array(dev), lo, hi)
            out[:, i] = f(*xi, *u)
        return out.ravel()

    return rhs


def regulated(g, X):
    """``(T, 3N - 1)`` cross-track, depth and formation errors of ``X`` (T, nx, N)."""
    along, cross, _, depth = g.path_errors_3d(np.transpose(X, (1, 0, 2)))
    return np.concatenate([cross, depth, g.formation_error(along)[:, 1:]], axis=1)


def timed(fn, *args, **kw):
    t = time.perf_counter()
    out = fn(*args, **kw)
    return out, time.perf_counter() - t


def per_eval(rhs, y, repeats):
    rhs(0.0, y)
    t = time.perf_counter()
    for _ in range(repeats):
        rhs(0.0, y)
    return (time.perf_counter() - t) / repeats


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--followers", type=int, default=999)
    ap.add_argument("--subset", type=int, default=10)
    ap.add_argument("--duration", type=float, default=600.0)
    args = ap.parse_args()
    print(f"load average before: {os.getloadavg()}")
    spec = FleetSpec.from_toml(SPEC).with_overrides(followers=args.followers, depth_spacing=0.0)
    (g, _), t_build = timed(guidance_for_spec, spec)
    n = g.n_vehicles
    X0 = sample_initial_state(g, InitialEnvelope(), 0)
    grid = output_grid(args.duration, 0.5)
    print(f"{n} vehicles x {g.plant.nx} states = {n * g.plant.nx} states, "
          f"{args.duration:g} s; guidance built in {t_build:.2f} s")

    # 1. symform, default method (auto -> dopri5 for a 6DOF fleet)
    r_auto, t_auto = timed(simulate, g, X0, duration=args.duration, rtol=RTOL, atol=ATOL)
    print(f"symform simulate (auto = {r_auto.method}): {t_auto:8.2f} s wall incl. compile, "
          f"converged={r_auto.converged}")
    r_auto2, t_auto2 = timed(simulate, g, X0, duration=args.duration, rtol=RTOL, atol=ATOL)
    print(f"symform simulate again (compiled):          {t_auto2:8.2f} s wall")

    # 2. baseline B: solve_ivp RK45 on symform's stacked RHS
    loop = g.numpy_closed_loop
    sol_b, t_b = timed(solve_ivp, lambda t, y: loop.flat(y, 1.0), (0.0, args.duration),
                       X0.ravel(), t_eval=grid, rtol=RTOL, atol=ATOL, method="RK45")
    print(f"baseline B (solve_ivp RK45, stacked RHS):   {t_b:8.2f} s wall, {sol_b.nfev} RHS "
          "evaluations")

    # 3. baseline A: per-vehicle Python RHS, estimated on the full fleet
    naive = naive_rhs_factory(g)
    y0 = X0.ravel()
    np.testing.assert_allclose(naive(0.0, y0), loop.flat(y0, 1.0), rtol=1e-9, atol=1e-9)
    t_eval = per_eval(naive, y0, 3)
    t_a = sol_b.nfev * t_eval
    print(f"baseline A (solve_ivp RK45, per-vehicle Python RHS): {t_eval * 1e3:.1f} ms per "
          f"evaluation x {sol_b.nfev} = {t_a:8.1f} s (estimated)")
    print(f"speed-up vs A: {t_a / t_auto:6.1f}x (incl. compile), {t_a / t_auto2:6.1f}x "
          f"(compiled); vs B: {t_b / t_auto:5.2f}x")

    # 4. accuracy on the subset (star topology: its vehicles do not depend on the others)
    m = min(args.subset, n)
    sub_spec = spec.with_overrides(followers=m - 1)
    gs, _ = guidance_for_spec(sub_spec)
    Xs = X0[:, :m].copy()
    ref = simulate(gs, Xs, duration=args.duration, method="dopri5", rtol=1e-10, atol=1e-10)
    e_ref = regulated(gs, ref.X)
    naive_s = naive_rhs_factory(gs)
    sol_a, t_a_sub = timed(solve_ivp, naive_s, (0.0, args.duration), Xs.ravel(), t_eval=grid,
                           rtol=RTOL, atol=ATOL, method="RK45")
    X_a = np.transpose(sol_a.y.reshape(gs.plant.nx, m, -1), (2, 0, 1))
    X_b = np.transpose(sol_b.y.reshape(g.plant.nx, n, -1), (2, 0, 1))[:, :, :m]
    for name, X in (("symform auto", r_auto.X[:, :, :m]), ("baseline B", X_b),
                    ("baseline A (subset run)", X_a)):
        print(f"accuracy {name:<24}: max |error - reference| = "
              f"{np.abs(regulated(gs, X) - e_ref).max():.2e} m")
    print(f"baseline A run for real on {m} vehicles: {t_a_sub:.2f} s, {sol_a.nfev} RHS "
          f"evaluations ({t_a_sub / m * n:.1f} s scaled to {n} vehicles)")

    # 5. per-vehicle RHS cost, 6DOF vs planar
    planar, _ = guidance_for_spec(FleetSpec().with_overrides(followers=args.followers))
    Xp = sample_initial_state(planar, InitialEnvelope(), 0)
    t6 = per_eval(lambda t, y: loop.flat(y, 1.0), y0, 200) / n
    t3 = per_eval(lambda t, y: planar.numpy_closed_loop.flat(y, 1.0), Xp.ravel(), 200) / n
    print(f"compiled stacked RHS per vehicle: 6DOF {t6 * 1e9:.0f} ns, planar {t3 * 1e9:.0f} ns "
          f"({t6 / t3:.1f}x); per-vehicle Python RHS: 6DOF {t_eval / n * 1e6:.1f} us")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
