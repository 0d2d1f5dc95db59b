"""What every integrator back end shares: the trajectory type, the output grid, the
communication switch and the divergence test."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from symform.errors import SimulationError

__all__ = ["Trajectory", "OVERFLOW", "MAX_CHUNK", "output_grid", "comm_flag", "diverged",
           "segments", "run_segments"]

#: States beyond this magnitude count as diverged (long before float overflow).
OVERFLOW = 1e9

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


def comm_flag(t: float, comm_loss_at: float | None) -> float:
    """1 while the broadcast is received at time ``t``, 0 from ``comm_loss_at`` on."""
    return 1.0 if comm_loss_at is None or t < comm_loss_at else 0.0


def diverged(X: np.ndarray) -> bool:
    """True if ``X`` has a non-finite entry or one beyond :data:`OVERFLOW`."""
    return not (np.isfinite(X).all() and np.abs(X).max() < OVERFLOW)


def output_grid(duration: float, record_dt: float) -> np.ndarray:
    """Output times ``0, record_dt, ..., duration`` (evenly spaced, ending on ``duration``)."""
    n = max(1, int(round(duration / record_dt)))
    return np.linspace(0.0, duration, n + 1)


def segments(t_out: np.ndarray, comm_loss_at: float | None):
    """Split the output grid at the loss time: [(t0, t1, comm, grid), ...]."""
    end = float(t_out[-1])
    if comm_loss_at is None or comm_loss_at >= end:
        return [(0.0, end, 1.0)]
    if comm_loss_at <= 0.0:
        return [(0.0, end, 0.0)]
    return [(0.0, float(comm_loss_at), 1.0), (float(comm_loss_at), end, 0.0)]


def run_segments(step, X0, t_out, comm_loss_at, method):
    """Run ``step(X, t0, grid, comm)`` on each communication segment of ``t_out``."""
    out = np.full((len(t_out),) + X0.shape, np.nan)
    out[0] = X0
    X = np.array(X0, dtype=float)
    for t0, t1, comm in segments(t_out, comm_loss_at):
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
        if diverged(X):
            return out, t1
    return out, None


