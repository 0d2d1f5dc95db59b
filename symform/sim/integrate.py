"""Integrators for the stacked fleet: fixed-step RK4, compiled Dormand-Prince, CVODES, SciPy.

The whole fleet is one system ``X_dot = F(X)``, ``X`` of shape ``(nx, N)``. Five
integrators share it:

* ``rk4``: classical fixed-step RK4 as one CasADi function (the fleet's closed loop as
  a single SX expression, ``mapaccum`` over the steps between two outputs);
* ``rk4-numpy``: the same RK4 over stacked NumPy arrays;
* ``dopri5``: adaptive Dormand-Prince 5(4) (solve_ivp's RK45 pair and step control)
  whose whole step is fused per vehicle and compiled to C (:class:`Dopri5Step`);
* ``cvodes``: CasADi's CVODES (Adams, functional iteration) on the closed loop;
* ``scipy``: ``scipy.integrate.solve_ivp`` (RK45) on the stacked NumPy RHS.

Measured by ``benchmarks/bench_sim_fleet.py`` (``benchmarks/results/sim.md``): for
1,000 vehicles the adaptive methods need ~7x fewer right-hand-side evaluations than
RK4 at dt = 0.05 s for the same accuracy (the saturations' kinks cost RK4 its order,
and after the transient the steps grow). Between the adaptive ones the difference is
small: the compiled ``dopri5`` step is ~1.4x faster per step than solve_ivp on the
stacked NumPy RHS (NumPy's SIMD sin/cos over 1,000 vehicles is nearly as fast as the
scalar C law), which its ~0.2-0.3 s compile eats for 1,000 vehicles over 600 s. For
the paper's 3 vehicles CasADi RK4 runs 600 s in ~0.1 s. Hence ``method="auto"``
(:func:`symform.sim.simulate`): ``rk4`` for small fleets (``--dt`` is the step, runs
repeat step for step), ``scipy`` for large ones.

Every integrator switches the communication flag at ``comm_loss_at`` (landing a
step or a segment on it where the method is adaptive) and stops at the first
non-finite or overflowing state, reporting the time of divergence instead of
raising a floating-point error.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from symform.errors import SimulationError

__all__ = ["Trajectory", "integrate_rk4", "integrate_casadi", "integrate_scipy",
           "integrate_dopri5", "Dopri5Step", "METHODS", "MAX_CHUNK",
           "OVERFLOW"]

#: States beyond this magnitude count as diverged (long before float overflow).
OVERFLOW = 1e9

METHODS = ("rk4", "rk4-numpy", "dopri5", "cvodes", "scipy")

#: Most RK4 steps one CasADi call advances (its output holds every step's state).
MAX_CHUNK = 2048


@dataclass(frozen=True)
class Trajectory:
    """Integrated states on the output grid.

    Attributes
    ----------
    t : numpy.ndarray
        ``(T,)`` output times.
    X : numpy.ndarray
        ``(T, nx, N)`` states (``nan`` after divergence).
    diverged_at : float or None
        First time at which a state became non-finite or exceeded :data:`OVERFLOW`.
    method : str
    """

    t: np.ndarray
    X: np.ndarray
    diverged_at: float | None
    method: str


def _comm(t: float, comm_loss_at: float | None) -> float:
    return 1.0 if comm_loss_at is None or t < comm_loss_at else 0.0


def _bad(X: np.ndarray) -> bool:
    return not (np.isfinite(X).all() and np.abs(X).max() < OVERFLOW)


def output_grid(duration: float, record_dt: float) -> np.ndarray:
    n = max(1, int(round(duration / record_dt)))
    return np.linspace(0.0, duration, n + 1)


def integrate_rk4(
    rhs: Callable[[np.ndarray, float], np.ndarray],
    X0: np.ndarray,
    duration: float,
    dt: float,
    record_dt: float,
    comm_loss_at: float | None = None,
    progress: Callable[[float], None] | None = None,
) -> Trajectory:
    """Classical RK4 with a fixed step over stacked arrays.

    The step is ``duration / ceil(duration / dt)`` (at most ``dt``, landing exactly
    on ``duration``); states are recorded every ``record_dt`` (rounded to whole steps).
    """
    n_steps = max(1, math.ceil(duration / dt - 1e-9))
    h = duration / n_steps
    every = max(1, int(round(record_dt / h)))
    idx_out = list(range(0, n_steps + 1, every))
    if idx_out[-1] != n_steps:
        idx_out.append(n_steps)
    T = len(idx_out)
    out = np.full((T,) + X0.shape, np.nan)
    X = np.array(X0, dtype=float)
    out[0] = X
    j = 1
    diverged_at = None
    half = 0.5 * h
    with np.errstate(all="ignore"):
        for k in range(n_steps):
            t = k * h
            c0, c1, c2 = (_comm(t, comm_loss_at), _comm(t + half, comm_loss_at),
                          _comm(t + h, comm_loss_at))
            k1 = rhs(X, c0)
            k2 = rhs(X + half * k1, c1)
            acc = k1 + 2.0 * k2
            k3 = rhs(X + half * k2, c1)
            acc += 2.0 * k3
            acc += rhs(X + h * k3, c2)
            acc *= h / 6.0
            X = X + acc
            at_output = j < T and k + 1 == idx_out[j]
            if (at_output or (k + 1) % 16 == 0) and _bad(X):
                diverged_at = (k + 1) * h
                break
            if at_output:
                out[j] = X
                j += 1
                if progress is not None:
                    progress((k + 1) * h)
    return Trajectory(np.array([i * h for i in idx_out]), out, diverged_at, "rk4-numpy")


def integrate_rk4_casadi(
    closed_loop: ca.Function,
    X0: np.ndarray,
    duration: float,
    dt: float,
    record_dt: float,
    comm_loss_at: float | None = None,
    progress: Callable[[float], None] | None = None,
    cache: dict | None = None,
) -> Trajectory:
    """The same fixed-step RK4, as one CasADi function advancing many steps per call.

    ``cache`` (a dict owned by the caller, e.g. per guidance) keeps the built chunk
    function per ``(h, every)``, so repeated runs of one fleet (a sweep's worker)
    skip building it.

    The RK4 step of the whole fleet's closed loop (an SX expression) is repeated with
    ``Function.mapaccum`` over the steps between two outputs, so Python is entered
    once per output sample instead of four times per step. The communication flag is
    taken at the start of each step.
    """
    n_steps = max(1, math.ceil(duration / dt - 1e-9))
    h = duration / n_steps
    every = max(1, min(int(round(record_dt / h)), n_steps))  # steps between two outputs
    size = min(every, MAX_CHUNK)  # steps per CasADi call: bounds its work array
    nx, n = X0.shape
    chunk = None if cache is None else cache.get((h, size))
    if chunk is None:
        sym = ca.SX if closed_loop.is_a("SXFunction") else ca.MX
        X = sym.sym("X", nx, n)
        comm = sym.sym("comm")
        k1 = closed_loop(X, comm)
        k2 = closed_loop(X + 0.5 * h * k1, comm)
        k3 = closed_loop(X + 0.5 * h * k2, comm)
        k4 = closed_loop(X + h * k3, comm)
        step = ca.Function("rk4_step", [X, comm],
                           [X + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)])
        chunk = step.mapaccum("rk4_chunk", size)
        if cache is not None:
            cache[(h, size)] = chunk
    starts = range(0, n_steps, every)
    T = len(starts) + 1
    out = np.full((T,) + X0.shape, np.nan)
    out[0] = X0
    t_out = np.empty(T)
    t_out[0] = 0.0
    state = ca.DM(X0)
    diverged_at = None
    for j, k0 in enumerate(starts, start=1):
        m = min(every, n_steps - k0)
        t_out[j] = (k0 + m) * h
        done = 0
        while done < m:
            c = min(size, m - done)
            k = k0 + done
            flags = ca.DM([[_comm((k + i) * h, comm_loss_at) for i in range(size)]])
            traj = np.array(chunk(state, flags))
            traj = traj.reshape(nx, n, size, order="F")  # states after each step of the call
            Xc = traj[:, :, c - 1]
            if _bad(Xc):
                bad = next(i for i in range(c) if _bad(traj[:, :, i]))
                diverged_at = (k + bad + 1) * h
                break
            state = ca.DM(Xc)
            done += c
            if progress is not None and done < m:
                progress((k0 + done) * h)
        if diverged_at is not None:
            t_out[j:] = [min((k0 + every * (i + 1)), n_steps) * h for i in range(T - j)]
            break
        out[j] = Xc
        if progress is not None:
            progress(t_out[j])
    return Trajectory(t_out, out, diverged_at, "rk4")


def _segments(t_out: np.ndarray, comm_loss_at: float | None):
    """Split the output grid at the loss time: [(t0, t1, comm, grid), ...]."""
    end = float(t_out[-1])
    if comm_loss_at is None or comm_loss_at >= end:
        return [(0.0, end, 1.0)]
    if comm_loss_at <= 0.0:
        return [(0.0, end, 0.0)]
    return [(0.0, float(comm_loss_at), 1.0), (float(comm_loss_at), end, 0.0)]


def _run_segments(step, X0, t_out, comm_loss_at, method):
    out = np.full((len(t_out),) + X0.shape, np.nan)
    out[0] = X0
    X = np.array(X0, dtype=float)
    for t0, t1, comm in _segments(t_out, comm_loss_at):
        mask = (t_out > t0 + 1e-12) & (t_out <= t1 + 1e-12)
        grid = t_out[mask]
        if grid.size == 0 or grid[-1] < t1 - 1e-12:
            grid = np.append(grid, t1)
            keep = mask.sum()
        else:
            keep = grid.size
        try:
            with np.errstate(all="ignore"):
                states, failed_at = step(X, t0, grid, comm)
        except RuntimeError as exc:  # CasADi raises RuntimeError when CVODES gives up
            raise SimulationError(
                f"the {method} integrator failed ({' '.join(str(exc).split())[:160]}); "
                "use method='rk4' or loosen rtol/atol"
            ) from None
        out[np.flatnonzero(mask)[: min(keep, len(states))]] = states[:keep]
        if failed_at is not None:
            return out, failed_at
        X = states[-1]
        if _bad(X):
            return out, t1
    return out, None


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

    out, failed = _run_segments(step, X0, t_out, comm_loss_at, "cvodes")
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

    out, failed = _run_segments(step, X0, t_out, comm_loss_at, "scipy")
    return Trajectory(t_out, out, failed, "scipy")


# Dormand-Prince 5(4) tableau (the pair of solve_ivp's RK45), FSAL.
_DP_C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0)
_DP_A = (
    (),
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
)
_DP_B = (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)
#: Fifth- minus fourth-order weights (the error estimate), stages 1-7.
_DP_E = (71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40)


class Dopri5Step:
    """One adaptive Dormand-Prince 5(4) step of the whole fleet, compiled to C.

    ``(x, k1, h, comm, rtol, atol) -> (x_new, k7, error_norm)`` on flat
    vehicle-major states (``x = X.T.ravel()``, CasADi's column-major ``(nx, N)``):
    the fifth-order solution, its derivative (the
    first stage of the next step, FSAL) and the RMS of the embedded error scaled by
    ``atol + rtol * max(|x|, |x_new|)`` -- the pair, norm and step control of
    ``solve_ivp(method="RK45")``.

    The step is fused per vehicle: one SX function does all seven stages of one
    vehicle, given its reference vehicle's stage states (a follower's law reads the
    leader's state at each stage). Vehicles are processed by depth in the topology
    (leader; then the vehicles referring to it; ...), each depth one
    ``Function.map``, so the generated C keeps every intermediate of a vehicle in
    registers instead of writing ~20 full-length vectors per step.

    Parameters
    ----------
    law : casadi.Function
        ``(x, x_ref, par, comm) -> x_dot`` of one vehicle (SX).
    parameters : numpy.ndarray
        ``(n_par, N)`` per-vehicle constants of ``law``.
    reference : numpy.ndarray
        ``(N,)`` index of each vehicle's reference (itself for the leader, whose law
        must not depend on ``x_ref``).
    derivative : callable
        ``(x, comm) -> x_dot`` of the fleet on flat vehicle-major states (for the
        first stage at the start and after the communication switch).
    """

    def __init__(self, law: ca.Function, parameters: np.ndarray, reference: np.ndarray,
                 derivative: Callable[[np.ndarray, float], np.ndarray]) -> None:
        from symform.sim.guidance import jit_options

        nx = law.size1_in(0)
        npar, n = parameters.shape
        reference = [int(r) for r in reference]
        vehicle = _vehicle_dopri5(law, nx, npar, jit_options())
        x, k1 = ca.MX.sym("x", nx * n), ca.MX.sym("k1", nx * n)
        h, comm, rtol, atol = (ca.MX.sym(s) for s in ("h", "comm", "rtol", "atol"))
        X, K1 = ca.reshape(x, nx, n), ca.reshape(k1, nx, n)  # vehicle-major: no copy
        # Each depth is one map; a vehicle's reference always sits one depth up, so its
        # stage states are one column selection from the previous depth's output, or,
        # when the whole depth follows one vehicle (the star), that vehicle's block
        # passed once and broadcast by the map: a few MX nodes per depth, not per
        # vehicle, and no per-vehicle copies.
        prev_stages, prev_pos = None, {}
        x_parts, k_parts, order, errsq = [], [], [], []
        for level in _levels(reference):
            m = len(level)
            refs = sorted({reference[i] for i in level})
            if prev_stages is None:  # the leader(s): reference unused
                R = ca.MX.zeros(nx, 6)
            elif len(refs) == 1:
                c = prev_pos[refs[0]]
                R = prev_stages[:, 6 * c: 6 * c + 6]
            else:
                R = prev_stages[:, [6 * prev_pos[reference[i]] + s for i in level
                                    for s in range(6)]]
            cols = _columns(level)
            out = vehicle.map(m, "serial")(X[:, cols], K1[:, cols], R, ca.DM(parameters[:, level]),
                                           h, comm, rtol, atol)
            x_parts.append(out[0])
            k_parts.append(out[1])
            errsq.append(ca.sum2(out[3]))
            prev_stages, prev_pos = out[2], {i: c for c, i in enumerate(level)}
            order += level
        x_new, k7 = ca.horzcat(*x_parts), ca.horzcat(*k_parts)
        if order != list(range(n)):
            back = np.argsort(order).tolist()  # columns back to vehicle order
            x_new, k7 = x_new[:, back], k7[:, back]
        norm = ca.sqrt(sum(errsq) / (nx * n))
        flat = [ca.vec(v) for v in (x_new, k7)]
        # Only the per-vehicle function is compiled (its C does not grow with N); the
        # fleet-level MX graph has a handful of nodes per depth and runs in the VM.
        self.function = ca.Function("fleet_dopri5_step", [x, k1, h, comm, rtol, atol],
                                    [flat[0], flat[1], norm])
        self.derivative = derivative
        self._buf, self._eval = self.function.buffer()
        self._scalars = np.zeros(4)  # h, comm, rtol, atol
        for i in range(4):
            self._buf.set_arg(2 + i, memoryview(self._scalars[i:i + 1]))
        self._norm = np.zeros(1)
        self._buf.set_res(2, memoryview(self._norm))

    def __call__(self, x, k1, h, comm, rtol, atol):
        x_new, k7 = np.empty_like(x), np.empty_like(x)
        self._scalars[:] = (h, comm, rtol, atol)
        for i, a in enumerate((x, k1)):
            self._buf.set_arg(i, memoryview(a))
        self._buf.set_res(0, memoryview(x_new))
        self._buf.set_res(1, memoryview(k7))
        self._eval()
        return x_new, k7, float(self._norm[0])


def _columns(level: list[int]):
    """``level`` as a slice when it is a contiguous run (a cheap MX slice)."""
    if level == list(range(level[0], level[-1] + 1)):
        return slice(level[0], level[-1] + 1)
    return level


def _levels(reference: list[int]) -> list[list[int]]:
    """Vehicles grouped by depth in the reference tree (roots first)."""
    depth: dict[int, int] = {}

    def d(i: int) -> int:
        if i not in depth:
            depth[i] = 0 if reference[i] == i else d(reference[i]) + 1
        return depth[i]

    by: dict[int, list[int]] = {}
    for i in range(len(reference)):
        by.setdefault(d(i), []).append(i)
    return [by[k] for k in sorted(by)]


def _vehicle_dopri5(law: ca.Function, nx: int, npar: int, options: dict) -> ca.Function:
    """All seven stages of one vehicle, given its reference's stage states."""
    x, k1 = ca.SX.sym("x", nx), ca.SX.sym("k1", nx)
    R = ca.SX.sym("ref_stages", nx, 6)
    par = ca.SX.sym("par", npar)
    h, comm, rtol, atol = (ca.SX.sym(s) for s in ("h", "comm", "rtol", "atol"))
    k, Y = [k1], []
    for s, a in enumerate(_DP_A[1:]):
        Y.append(x + h * sum(c * kj for c, kj in zip(a, k) if c != 0.0))
        k.append(law(Y[-1], R[:, s], par, comm))
    x_new = x + h * sum(b * kj for b, kj in zip(_DP_B, k) if b != 0.0)
    k7 = law(x_new, R[:, 5], par, comm)
    err = h * sum(e * kj for e, kj in zip(_DP_E, k + [k7]) if e != 0.0)
    scale = atol + rtol * ca.fmax(ca.fabs(x), ca.fabs(x_new))
    return ca.Function("vehicle_dopri5", [x, k1, R, par, h, comm, rtol, atol],
                       [x_new, k7, ca.horzcat(*Y, x_new), ca.sumsqr(err / scale)], options)


def integrate_dopri5(
    step: Dopri5Step,
    X0: np.ndarray,
    t_out: np.ndarray,
    comm_loss_at: float | None = None,
    rtol: float = 1e-6,
    atol: float = 1e-8,
    progress: Callable[[float], None] | None = None,
    max_steps: int = 50_000,
) -> Trajectory:
    """Adaptive Dormand-Prince 5(4) with the compiled fleet step (:class:`Dopri5Step`).

    Step-size control as in ``solve_ivp``'s RK45 (safety 0.9, factor in [0.2, 10],
    no growth right after a rejection). Steps are shortened to land on every output
    time and on ``comm_loss_at`` (no step straddles the switch), so outputs are
    solution points, not interpolants. Stops at the first non-finite or overflowing
    state, when the step collapses below ``1e-10 * max(1, t)`` s, or after
    ``max_steps`` steps (a blow-up that adaptive steps would otherwise chase with ever
    smaller steps; the paper's 600 s take ~1,000-3,000).
    """
    shape = X0.shape
    out = np.full((len(t_out),) + shape, np.nan)
    out[0] = X0
    x = np.ascontiguousarray(np.asarray(X0, dtype=float).T).ravel()  # vehicle-major
    t, end = float(t_out[0]), float(t_out[-1])
    loss = None if comm_loss_at is None or comm_loss_at >= end else float(comm_loss_at)
    comm = _comm(t, comm_loss_at)
    k1 = step.derivative(x, comm)
    scale = atol + rtol * np.abs(x)
    d0, d1 = (float(np.sqrt(np.mean((v / scale) ** 2))) for v in (x, k1))
    h = 0.01 * d0 / d1 if d0 > 1e-5 and d1 > 1e-5 else 1e-6  # solve_ivp's first guess
    h = min(max(h, 1e-6), 1.0, end - t)
    j = 1
    diverged_at = None
    rejected = False
    steps = 0
    while j < len(t_out):
        steps += 1
        if steps > max_steps:
            diverged_at = t
            break
        target = float(t_out[j])
        if loss is not None and t < loss < target:
            target = loss
        h_try = min(h, target - t)
        if h_try < 1e-10 * max(1.0, abs(t)):  # the step collapsed: a finite-time blow-up
            diverged_at = t
            break
        landing = h_try >= target - t - 1e-12
        with np.errstate(all="ignore"):
            x_new, k7, norm = step(x, k1, h_try, comm, rtol, atol)
        if not math.isfinite(norm) or norm > 1.0:
            h = h_try * (0.2 if not math.isfinite(norm) else max(0.2, 0.9 * norm ** -0.2))
            rejected = True
            continue
        factor = 10.0 if norm == 0.0 else min(10.0, max(0.2, 0.9 * norm ** -0.2))
        if rejected:
            factor, rejected = min(1.0, factor), False
        if not landing or h_try >= h:
            h = h_try * factor  # a step shortened to land keeps the controller's proposal
        t = target if landing else t + h_try
        x, k1 = x_new, k7
        if np.abs(x).max() >= OVERFLOW:
            diverged_at = t
            break
        if landing and t == float(t_out[j]):
            out[j] = x.reshape(shape[::-1]).T
            j += 1
            if progress is not None:
                progress(t)
        new_comm = _comm(t, comm_loss_at)
        if new_comm != comm:
            comm = new_comm
            k1 = step.derivative(x, comm)
    return Trajectory(np.asarray(t_out, dtype=float), out, diverged_at, "dopri5")
