"""Adaptive library integrators of the stacked fleet: SciPy's ``solve_ivp`` (``scipy``)
and CasADi's CVODES (``cvodes``)."""

from __future__ import annotations

import time
from collections.abc import Callable

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from symform.sim.trajectory import Trajectory, run_segments

__all__ = ["integrate_scipy", "integrate_casadi"]


def integrate_casadi(closed_loop: ca.Function, X0: np.ndarray, t_out: np.ndarray,
                     comm_loss_at: float | None = None, rtol: float = 1e-6,
                     atol: float = 1e-8) -> Trajectory:
    """CasADi CVODES (Adams, functional iteration: non-stiff, Jacobian-free) on the fleet."""
    shape = X0.shape
    x = ca.SX.sym("x", int(np.prod(shape)))
    comm = ca.SX.sym("comm")
    xdot = ca.vec(closed_loop(ca.reshape(x, shape[0], shape[1]), comm))
    dae = {"x": x, "p": comm, "ode": xdot}
    opts = {"reltol": rtol, "abstol": atol, "linear_multistep_method": "adams",
            "nonlinear_solver_iteration": "functional", "max_num_steps": 10**7}
    cache: dict[tuple, ca.Function] = {}

    def step(X, t0, grid, c):
        key = (t0, tuple(grid))
        if key not in cache:
            cache[key] = ca.integrator("fleet", "cvodes", dae, t0, list(grid), opts)
        res = cache[key](x0=ca.vec(ca.DM(X)), p=c)
        xf = np.array(res["xf"])  # (n, len(grid))
        states = np.stack([s.reshape(shape, order="F") for s in xf.T])
        return states, None

    out, failed = run_segments(step, X0, t_out, comm_loss_at, "cvodes")
    return Trajectory(t_out, out, failed, "cvodes")


def integrate_scipy(rhs: Callable[[np.ndarray, float], np.ndarray], X0: np.ndarray,
                    t_out: np.ndarray, comm_loss_at: float | None = None, rtol: float = 1e-6,
                    atol: float = 1e-8, method: str = "RK45",
                    progress: Callable[[float], None] | None = None) -> Trajectory:
    """``scipy.integrate.solve_ivp`` on the flattened fleet.

    ``rhs`` is ``(X, comm) -> X_dot`` on stacked arrays; when it also has a
    ``flat(y, comm)`` method (:class:`symform.sim.guidance.CompiledClosedLoop`), that
    is called on solve_ivp's flat state directly. ``progress(t)`` is called at most
    every 0.1 s of wall time with the integrator's current time.
    """
    shape = X0.shape
    flat = getattr(rhs, "flat", None)
    last = [time.monotonic()]

    def step(X, t0, grid, c):
        def fun(_t, y):
            if progress is not None and time.monotonic() - last[0] > 0.1:
                last[0] = time.monotonic()
                progress(_t)
            if flat is not None:
                return flat(y, c)
            return rhs(y.reshape(shape), c).ravel()

        sol = solve_ivp(fun, (t0, float(grid[-1])), X.ravel(), method=method, t_eval=grid,
                        rtol=rtol, atol=atol)
        states = sol.y.T.reshape((-1,) + shape)
        return states, (None if sol.success else float(sol.t[-1]))

    out, failed = run_segments(step, X0, t_out, comm_loss_at, "scipy")
    return Trajectory(t_out, out, failed, "scipy")


