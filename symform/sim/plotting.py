"""Deterministic figures of the sim layer (paper Figs 2 and 3, ROA map, sweep histograms).

Figures are written as PNG (200 dpi) and SVG with fixed metadata (no date, no
software string) and a fixed SVG hash salt, so the same data give byte-identical
files; the style is :mod:`symform._style`, shared with the report's figures.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["save", "style", "trajectories_figure", "formation_error_figure"]

from symform._style import finish, style  # noqa: E402  (one style for every figure)


def save(fig, stem: str | Path, formats: Iterable[str] = ("png", "svg")) -> list[Path]:
    """Write ``fig`` as ``<stem>.png`` and ``<stem>.svg`` with fixed metadata; close it."""
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    written = []
    with style():
        finish(fig)
        for fmt in formats:
            path = stem.with_name(stem.name + f".{fmt}")
            metadata = {"Software": None} if fmt == "png" else {"Date": None, "Creator": None}
            fig.savefig(path, format=fmt, metadata=metadata)
            written.append(path)
    plt.close(fig)
    return written


def _triangle(ax, x, y, psi, size, color):
    """A triangle pointing along heading ``psi`` (the paper's vehicle symbol)."""
    c, s = np.cos(psi), np.sin(psi)
    pts = np.array([[1.0, 0.0], [-0.6, 0.5], [-0.6, -0.5]]) * size
    rot = pts @ np.array([[c, s], [-s, c]])
    ax.fill(x + rot[:, 0], y + rot[:, 1], color=color, zorder=3, linewidth=0)


def trajectories_figure(result, until: float = 200.0, marker_every: float = 20.0):
    """Fig 2: vehicle trajectories (triangles) and search paths (dashed).

    Shows the first ``until`` seconds (the approach; afterwards the vehicles just run
    along their paths), a triangle every ``marker_every`` seconds.
    """
    with style():
        fig, ax = plt.subplots(figsize=(9, 3.6))
        X = result.X
        ix, iy, ip = (result.state_names.index(n) for n in ("x", "y", "psi"))
        finite = np.isfinite(X[:, ix, :]).all(axis=1) & (result.t <= until + 1e-9)
        last = int(np.flatnonzero(finite)[-1]) if finite.any() else 0
        xs = X[: last + 1, ix, :]
        ys = X[: last + 1, iy, :]
        span = np.nanmax(xs) - np.nanmin(xs)
        size = max(span, 1.0) / 80.0
        b = result.path_heading
        lo, hi = np.nanmin(xs) - 5 * size, np.nanmax(xs) + 5 * size
        colors = plt.get_cmap("tab10")
        step = max(1, int(round(marker_every / max(result.t[1] - result.t[0], 1e-9))))
        for i, name in enumerate(result.vehicle_names):
            color = colors(i % 10)
            off = result.path_offset[i]
            ax.plot([lo * np.cos(b) - off * np.sin(b), hi * np.cos(b) - off * np.sin(b)],
                    [lo * np.sin(b) + off * np.cos(b), hi * np.sin(b) + off * np.cos(b)],
                    "--", color="0.5", linewidth=0.8)
            ax.plot(xs[:, i], ys[:, i], color=color, linewidth=1.0, label=name)
            for k in range(0, last + 1, step):
                _triangle(ax, xs[k, i], ys[k, i], X[k, ip, i], size, color)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal", adjustable="box")
        ax.set_title(f"Vehicle trajectories (triangles every {marker_every:g} s, first "
                     f"{result.t[last]:g} s) and search paths (dashed)", fontsize=10)
        if len(result.vehicle_names) <= 10:
            ax.legend(loc="best", fontsize=8)
    return fig


def formation_error_figure(result):
    """Fig 3: formation errors of the followers over time (positive = behind)."""
    with style():
        fig, ax = plt.subplots(figsize=(8, 4))
        E = result.formation_error
        colors = plt.get_cmap("tab10")
        for j in range(E.shape[1]):
            ax.plot(result.t, E[:, j], color=colors((j + 1) % 10), linewidth=1.0,
                    label=result.vehicle_names[j + 1] if E.shape[1] <= 10 else None)
        if result.comm_loss_at is not None:
            ax.axvline(result.comm_loss_at, color="k", linestyle=":", linewidth=1.0,
                       label="communication lost")
        ax.axhline(0.0, color="0.6", linewidth=0.6)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("formation error e_x (m)")
        ax.set_title("Formation errors (positive: follower behind its desired position)")
        if E.shape[1] <= 10:
            ax.legend(loc="best", fontsize=8)
    return fig
