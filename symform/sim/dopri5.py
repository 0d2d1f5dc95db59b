"""Adaptive Dormand-Prince 5(4) of the stacked fleet with its whole step compiled to C
(``dopri5``): solve_ivp's RK45 pair and step control."""

from __future__ import annotations

import math
from collections.abc import Callable

import casadi as ca
import numpy as np

from symform.sim.trajectory import OVERFLOW, Trajectory, comm_flag

__all__ = ["Dopri5Step", "integrate_dopri5"]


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
    options : dict, optional
        CasADi options of the per-vehicle step (default
        :func:`symform.numeric.compiled.jit_options`).
    """

    def __init__(self, law: ca.Function, parameters: np.ndarray, reference: np.ndarray,
                 derivative: Callable[[np.ndarray, float], np.ndarray],
                 options: dict | None = None) -> None:
        from symform.numeric.compiled import jit_options

        nx = law.size1_in(0)
        npar, n = parameters.shape
        reference = [int(r) for r in reference]
        vehicle = _vehicle_dopri5(law, nx, npar, jit_options() if options is None else options)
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
    comm = comm_flag(t, comm_loss_at)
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
        new_comm = comm_flag(t, comm_loss_at)
        if new_comm != comm:
            comm = new_comm
            k1 = step.derivative(x, comm)
    return Trajectory(np.asarray(t_out, dtype=float), out, diverged_at, "dopri5")
