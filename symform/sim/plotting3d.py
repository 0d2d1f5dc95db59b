"""Figures of a 6DOF fleet run: plan and depth views, and the three regulated errors."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from symform.sim.plotting import _triangle, style

__all__ = ["trajectories_figure_3d", "errors_figure_3d"]


def _shown(result, until: float) -> int:
    ix = result.state_names.index("x")
    finite = np.isfinite(result.X[:, ix, :]).all(axis=1) & (result.t <= until + 1e-9)
    return int(np.flatnonzero(finite)[-1]) if finite.any() else 0


def trajectories_figure_3d(result, until: float = 200.0, marker_every: float = 20.0):
    """Plan view (x-y, triangles along the heading) over depth view (x-z, z down) of the
    first ``until`` seconds; each vehicle's path dashed in both."""
    last = _shown(result, until)
    ix, iy, iz, ip, ith = (result.state_names.index(n) for n in ("x", "y", "z", "psi", "theta"))
    X = result.X[: last + 1]
    depth = result.guidance.get("path_depth_all")
    with style():
        fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 7.2), sharex=True,
                                          gridspec_kw={"height_ratios": [1.3, 1.0]})
        xs = X[:, ix, :]
        span = max(float(np.nanmax(xs) - np.nanmin(xs)), 1.0)
        size = span / 80.0
        lo, hi = np.nanmin(xs) - 5 * size, np.nanmax(xs) + 5 * size
        colors = plt.get_cmap("tab10")
        step = max(1, int(round(marker_every / max(result.t[1] - result.t[0], 1e-9))))
        for i, name in enumerate(result.vehicle_names):
            color = colors(i % 10)
            top.plot([lo, hi], [result.path_offset[i]] * 2, "--", color="0.5", linewidth=0.8)
            top.plot(xs[:, i], X[:, iy, i], color=color, linewidth=1.0, label=name)
            for k in range(0, last + 1, step):
                _triangle(top, xs[k, i], X[k, iy, i], X[k, ip, i], size, color)
            z_path = depth[i] if depth else float(X[-1, iz, i] - result.depth_error[last, i])
            bottom.plot([lo, hi], [z_path] * 2, "--", color="0.5", linewidth=0.8)
            bottom.plot(xs[:, i], X[:, iz, i], color=color, linewidth=1.0)
            for k in range(0, last + 1, step):
                bottom.plot(xs[k, i], X[k, iz, i], marker=(3, 0, -90 + np.degrees(
                    -X[k, ith, i])), color=color, markersize=5, linestyle="none")
        top.set_ylabel("y (m)")
        top.set_title(f"Plan view: trajectories (triangles every {marker_every:g} s, first "
                      f"{result.t[last]:g} s) and paths (dashed)", fontsize=10)
        bottom.set_xlabel("x (m)")
        bottom.set_ylabel("depth z (m, down)")
        bottom.invert_yaxis()
        bottom.set_title("Depth view: depth along track and path depths (dashed)", fontsize=10)
        if len(result.vehicle_names) <= 10:
            top.legend(loc="best", fontsize=8)
    return fig


def errors_figure_3d(result):
    """Formation (followers), cross-track and depth errors (all vehicles) over time."""
    panels = (("formation error e_x (m)", result.formation_error, 1),
              ("cross-track error d_perp (m)", result.cross_track_error, 0),
              ("depth error d_z (m)", result.depth_error, 0))
    n = result.n_vehicles
    with style():
        fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
        colors = plt.get_cmap("tab10")
        for ax, (label, E, first) in zip(axes, panels):
            for j in range(E.shape[1]):
                ax.plot(result.t, E[:, j], color=colors((j + first) % 10), linewidth=1.0,
                        label=result.vehicle_names[j + first] if n <= 10 else None)
            if result.comm_loss_at is not None:
                ax.axvline(result.comm_loss_at, color="k", linestyle=":", linewidth=1.0,
                           label="communication lost" if first else None)
            ax.axhline(0.0, color="0.6", linewidth=0.6)
            ax.set_ylabel(label)
        axes[0].set_title("Formation, cross-track and depth errors of the 6DOF fleet")
        axes[-1].set_xlabel("time (s)")
        if n <= 10:
            axes[0].legend(loc="best", fontsize=8)
            axes[1].legend(loc="best", fontsize=8)
    return fig
