"""Fixed-step classical RK4 of the stacked fleet: over NumPy arrays (``rk4-numpy``) and
as one CasADi function advancing many steps per call (``rk4``)."""

from __future__ import annotations

import math
from collections.abc import Callable

import casadi as ca
import numpy as np

from symform.sim.trajectory import MAX_CHUNK, Trajectory, comm_flag, diverged

__all__ = ["integrate_rk4", "integrate_rk4_casadi"]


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
    The communication flag is taken at the start of each step, as in
    :func:`integrate_rk4_casadi` (a step ending on ``comm_loss_at`` still has the
    broadcast, like the adaptive methods' segment before the loss), so both RK4 back
    ends take the same steps.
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
            c = comm_flag(t, comm_loss_at)  # at the step's start, as integrate_rk4_casadi
            k1 = rhs(X, c)
            k2 = rhs(X + half * k1, c)
            acc = k1 + 2.0 * k2
            k3 = rhs(X + half * k2, c)
            acc += 2.0 * k3
            acc += rhs(X + h * k3, c)
            acc *= h / 6.0
            X = X + acc
            at_output = j < T and k + 1 == idx_out[j]
            if (at_output or (k + 1) % 16 == 0) and diverged(X):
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
            flags = ca.DM([[comm_flag((k + i) * h, comm_loss_at) for i in range(size)]])
            traj = np.array(chunk(state, flags))
            traj = traj.reshape(nx, n, size, order="F")  # states after each step of the call
            Xc = traj[:, :, c - 1]
            if diverged(Xc):
                bad = next(i for i in range(c) if diverged(traj[:, :, i]))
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


