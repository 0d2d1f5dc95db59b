"""The result of one fleet simulation: arrays, a tidy table, the contract JSON, figures."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["SimulationResult", "rounded"]


def rounded(value: float | None, digits: int = 10) -> float | None:
    """Fixed float formatting for deterministic JSON (``None`` for non-finite)."""
    if value is None:
        return None
    value = float(value)
    if not np.isfinite(value):
        return None
    out = float(f"{value:.{digits}g}")
    return 0.0 if out == 0.0 else out


def _list(values) -> list[float | None]:
    return [rounded(v) for v in np.asarray(values, dtype=float).ravel()]


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """A simulated fleet (vehicle 0 is the leader).

    Attributes
    ----------
    t : numpy.ndarray
        ``(T,)`` output times (s).
    X, U : numpy.ndarray
        ``(T, nx, N)`` states and ``(T, nu, N)`` saturated inputs.
    cross_track_error, heading_error : numpy.ndarray
        ``(T, N)`` ``d_perp`` (m) and ``theta_p`` (rad) of each vehicle (Eq 20, 22).
    formation_error : numpy.ndarray
        ``(T, N - 1)`` along-track formation error of each follower (m, positive =
        behind the desired position).
    converged : bool
        Every ``|formation error|`` and ``|cross-track error|`` below ``tolerance``
        at the final time.
    diverged : bool
        A state overflowed (``diverged_at``) or the errors grew: the peak error in
        the last 60 s exceeds twice the largest initial error plus 10 m.
    settling_time : float or None
        Earliest output time after which all those errors stay below ``tolerance``.
    depth_error : numpy.ndarray or None
        ``(T, N)`` depth error ``d_z = z - z_path`` (m, z down) of a 6DOF fleet; it is
        then a regulated error too (``converged``, ``final_depth_error``).
    """

    t: np.ndarray
    X: np.ndarray
    U: np.ndarray
    state_names: list[str]
    input_names: list[str]
    cross_track_error: np.ndarray
    heading_error: np.ndarray
    formation_error: np.ndarray
    path_offset: np.ndarray
    path_heading: float
    tolerance: float
    duration: float
    dt: float
    method: str
    seed: int | None
    comm_loss_at: float | None
    diverged_at: float | None
    guidance: dict[str, Any] = field(default_factory=dict)
    design: dict[str, Any] = field(default_factory=dict)
    depth_error: np.ndarray | None = None

    # ------------------------------------------------------------- derived
    @property
    def n_vehicles(self) -> int:
        return int(self.X.shape[2])

    @property
    def vehicle_names(self) -> list[str]:
        return ["leader"] + [f"follower {i}" for i in range(1, self.n_vehicles)]

    def _errors(self) -> np.ndarray:
        """``(T, 2N - 1)`` all regulated errors: cross-track of all, formation of followers
        (and the depth errors of all, ``(T, 3N - 1)``, for a 6DOF fleet)."""
        parts = [self.cross_track_error, self.formation_error]
        if self.depth_error is not None:
            parts.append(self.depth_error)
        return np.concatenate(parts, axis=1)

    def _final_index(self) -> int:
        finite = np.isfinite(self._errors()).all(axis=1)
        return int(np.flatnonzero(finite)[-1]) if finite.any() else 0

    @property
    def final_formation_error(self) -> np.ndarray:
        return self.formation_error[self._final_index()]

    @property
    def final_cross_track_error(self) -> np.ndarray:
        return self.cross_track_error[self._final_index()]

    @property
    def final_depth_error(self) -> np.ndarray | None:
        """Final ``d_z`` of every vehicle (m), ``None`` for a planar fleet."""
        return None if self.depth_error is None else self.depth_error[self._final_index()]

    def _window(self, seconds: float = 60.0) -> np.ndarray:
        return self.t >= self.t[-1] - seconds - 1e-9

    @property
    def max_abs_formation_error_last_60s(self) -> float:
        window = self.formation_error[self._window()]
        return float(np.max(np.abs(window))) if window.size else 0.0

    @property
    def converged(self) -> bool:
        if self.diverged_at is not None:
            return False
        return bool(np.all(np.abs(self._errors()[-1]) < self.tolerance))

    @property
    def diverged(self) -> bool:
        if self.diverged_at is not None:
            return True
        err = np.abs(self._errors())
        start = float(np.max(err[0])) if err.size else 0.0
        return bool(np.max(err[self._window()]) > 2.0 * start + 10.0)

    @property
    def settling_time(self) -> float | None:
        if not self.converged:
            return None
        outside = np.flatnonzero(np.any(np.abs(self._errors()) >= self.tolerance, axis=1))
        if outside.size == 0:
            return 0.0
        return float(self.t[min(outside[-1] + 1, len(self.t) - 1)])

    @property
    def peak_formation_error(self) -> float:
        return float(np.nanmax(np.abs(self.formation_error))) if self.formation_error.size else 0.0

    @property
    def status(self) -> str:
        if self.converged:
            return "converged"
        return "diverged" if self.diverged else "not converged"

    @property
    def message(self) -> str:
        if self.diverged_at is not None:
            return (f"the fleet diverged at t = {self.diverged_at:g} s (a state overflowed); "
                    "the closed loop is unstable: check the gains or the spec")
        if self.converged:
            return (f"every error below {self.tolerance:g} m by t = {self.duration:g} s "
                    f"(settled at {self.settling_time:g} s)")
        worst = float(np.nanmax(np.abs(self._errors()[-1])))
        if self.diverged:
            return (f"the errors grew (largest final error {worst:.3g} m): the closed loop is "
                    "unstable or its inputs saturate; check the gains or the spec")
        return (f"not converged: largest final error {worst:.3g} m >= {self.tolerance:g} m; "
                "simulate longer or start inside the guidance envelope")

    # ------------------------------------------------------------ outputs
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready contract keys plus diagnostics (deterministic)."""
        i0 = 0
        return {
            "final_formation_error": _list(self.final_formation_error),
            "final_cross_track_error": _list(self.final_cross_track_error),
            "max_abs_formation_error_last_60s": rounded(self.max_abs_formation_error_last_60s),
            "max_abs_cross_track_error_last_60s": rounded(
                float(np.max(np.abs(self.cross_track_error[self._window()])))
            ),
            "final_heading_error_deg": _list(np.degrees(self.heading_error[self._final_index()])),
            "peak_formation_error": rounded(self.peak_formation_error),
            "converged": self.converged,
            "diverged": self.diverged,
            "diverged_at": rounded(self.diverged_at),
            "status": self.status,
            "message": self.message,
            "settling_time": rounded(self.settling_time),
            "tolerance": rounded(self.tolerance),
            "followers": self.n_vehicles - 1,
            "seed": self.seed,
            "duration": rounded(self.duration),
            "dt": rounded(self.dt),
            "method": self.method,
            "comm_loss_at": rounded(self.comm_loss_at),
            "initial_cross_track_error": _list(self.cross_track_error[i0]),
            "initial_formation_error": _list(self.formation_error[i0]),
            "initial_heading_error_deg": _list(np.degrees(self.heading_error[i0])),
            "guidance": self.guidance,
            "design": self.design,
            **({} if self.depth_error is None else {
                "final_depth_error": _list(self.final_depth_error),
                "max_abs_depth_error_last_60s": rounded(
                    float(np.max(np.abs(self.depth_error[self._window()])))),
                "initial_depth_error": _list(self.depth_error[i0]),
            }),
        }

    def format_table(self) -> str:
        """Readable summary: status and the final errors of every vehicle."""
        fe = self.final_formation_error
        ct = self.final_cross_track_error
        lines = [
            f"fleet simulation: {self.n_vehicles - 1} followers, {self.duration:g} s, "
            f"dt {self.dt:g} s ({self.method}), seed {self.seed}"
            + (f", communication lost at {self.comm_loss_at:g} s"
               if self.comm_loss_at is not None else ""),
            f"status: {self.status} - {self.message}",
            "",
            f"{'vehicle':<14}{'cross-track (m)':>18}{'formation (m)':>16}"
            + (f"{'depth (m)':>12}" if self.depth_error is not None else ""),
        ]
        dz = self.final_depth_error
        for i, name in enumerate(self.vehicle_names[:50]):
            f = "-" if i == 0 else f"{fe[i - 1]:+.4f}"
            lines.append(f"{name:<14}{ct[i]:>+18.4f}{f:>16}"
                         + (f"{dz[i]:>+12.4f}" if dz is not None else ""))
        if self.n_vehicles > 50:
            lines.append(f"... ({self.n_vehicles - 50} more vehicles)")
        lines.append(f"max |formation error| in the last 60 s: "
                     f"{self.max_abs_formation_error_last_60s:.4f} m")
        return "\n".join(lines)

    def table(self) -> list[dict[str, Any]]:
        """Tidy rows: one per (time, vehicle) with states, inputs and errors."""
        rows = []
        idx = {n: self.state_names.index(n) for n in ("x", "y", "psi", "u", "v", "r")}
        for k, t in enumerate(self.t):
            for i, name in enumerate(self.vehicle_names):
                row = {"time": float(t), "vehicle": name}
                for n, j in idx.items():
                    row[n] = float(self.X[k, j, i])
                for m, n in enumerate(self.input_names):
                    row[n] = float(self.U[k, m, i])
                row["cross_track_error"] = float(self.cross_track_error[k, i])
                row["heading_error"] = float(self.heading_error[k, i])
                row["formation_error"] = (None if i == 0 else
                                          float(self.formation_error[k, i - 1]))
                rows.append(row)
        return rows

    def plot(self, stem: str | Path) -> list[Path]:
        """Write Fig 2 (``<stem>-trajectories``) and Fig 3 (``<stem>-formation-errors``).

        A 6DOF run writes ``<stem>-trajectories`` (plan view and depth view) and
        ``<stem>-errors`` (formation, cross-track and depth errors over time).

        Returns the four files written (PNG and SVG of each).
        """
        from symform.sim.plotting import (
            check_plot_stem,
            formation_error_figure,
            save,
            trajectories_figure,
        )

        if self.depth_error is not None:  # a 6DOF run: plan and depth views, three errors
            from symform.sim.plotting3d import errors_figure_3d, trajectories_figure_3d

            stem = check_plot_stem(stem, "simulation-6dof")
            files = save(trajectories_figure_3d(self), stem.with_name(stem.name + "-trajectories"))
            return files + save(errors_figure_3d(self), stem.with_name(stem.name + "-errors"))
        stem = check_plot_stem(stem, "simulation")
        files = save(trajectories_figure(self), stem.with_name(stem.name + "-trajectories"))
        files += save(formation_error_figure(self),
                      stem.with_name(stem.name + "-formation-errors"))
        return files
