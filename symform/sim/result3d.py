"""The :class:`~symform.sim.result.SimulationResult` of a 6DOF fleet run (3D guidance)."""

from __future__ import annotations

from typing import Any

import numpy as np

from symform.errors import SimulationError
from symform.sim.result import SimulationResult
from symform.sim.trajectory import Trajectory

__all__ = ["result_3d"]


def result_3d(guidance, traj: Trajectory, duration: float, dt: float,
              comm_loss_at: float | None, tolerance: float, seed: int | None,
              design_info: dict[str, Any] | None) -> SimulationResult:
    """Path, depth and formation errors and the saturated inputs of a 3D run."""
    p = guidance.plant
    XT = np.transpose(traj.X, (1, 0, 2))  # (nx, T, N)
    comm = 1.0 if comm_loss_at is None else (traj.t < comm_loss_at).astype(float)[:, None]
    with np.errstate(all="ignore"):
        along, cross, theta, depth = guidance.path_errors_3d(XT)
        form = guidance.formation_error(along)
        U = np.transpose(guidance.saturate(np.asarray(guidance.control(XT, comm))), (1, 0, 2))
    cross, theta, form, depth = (np.array(a, dtype=float) for a in (cross, theta, form, depth))
    if not (np.isfinite(cross[0]).all() and np.isfinite(form[0]).all()
            and np.isfinite(depth[0]).all()):
        raise SimulationError("the initial path, depth or formation errors are not finite "
                              "numbers; use a smaller desired_distance, path_spacing or offset")
    info = guidance.info()
    return SimulationResult(
        t=traj.t, X=traj.X, U=U, state_names=list(p.states), input_names=list(p.inputs),
        cross_track_error=cross, heading_error=theta, formation_error=form[:, 1:],
        path_offset=guidance.path_offset, path_heading=guidance.path_heading,
        tolerance=float(tolerance), duration=float(duration), dt=float(dt),
        method=traj.method, seed=seed, comm_loss_at=comm_loss_at,
        diverged_at=traj.diverged_at, guidance=info, design=design_info or {},
        depth_error=depth,
    )
