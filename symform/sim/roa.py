"""Region of attraction of the guided fleet: fraction converged over initial offsets.

A grid of initial cross-track offsets x heading errors (applied to every vehicle,
along-track offsets drawn per sample seed within +-20 m) is simulated with and
without the guidance saturation (:mod:`symform.sim.guidance`) through the Monte
Carlo machinery (:func:`symform.sim.sweep.run_sweep`, Dask and the resumable store).
Each cell's value is the fraction of its samples that converged (every error
below 0.1 m at the end).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from symform.sim.result import rounded
from symform.sim.sweep import RunParams, run_sweep

__all__ = ["RegionOfAttraction", "region_of_attraction", "cells_meeting"]


@dataclass(frozen=True, eq=False)
class RegionOfAttraction:
    """Fraction converged per (mode, cross-track offset, heading error)."""

    cross_track: np.ndarray
    heading_deg: np.ndarray
    fraction: dict[str, np.ndarray]  # mode -> (len(cross_track), len(heading_deg))
    samples: int
    duration: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "cross_track": [rounded(v) for v in self.cross_track],
            "heading_deg": [rounded(v) for v in self.heading_deg],
            "samples": self.samples,
            "duration": rounded(self.duration),
            "fraction_converged": {m: [[rounded(v) for v in row] for row in f]
                                   for m, f in sorted(self.fraction.items())},
            "overall": {m: rounded(float(f.mean())) for m, f in sorted(self.fraction.items())},
        }

    def format_table(self) -> str:
        lines = []
        for mode, f in sorted(self.fraction.items()):
            lines.append(f"fraction converged, {mode} (rows: cross-track m, cols: heading deg)")
            lines.append(f"{'':>8}" + "".join(f"{h:>7.0f}" for h in self.heading_deg))
            for c, row in zip(self.cross_track, f):
                lines.append(f"{c:>8.0f}" + "".join(f"{v:>7.2f}" for v in row))
            lines.append(f"overall: {f.mean():.3f}")
            lines.append("")
        return "\n".join(lines).rstrip()

    def to_markdown(self) -> str:
        out = []
        for mode, f in sorted(self.fraction.items()):
            out.append(f"**{mode}** (fraction converged; rows: initial cross-track offset in m, "
                       "columns: initial heading error in deg)\n")
            out.append("| d0 \\ theta0 | " + " | ".join(f"{h:g}" for h in self.heading_deg) + " |")
            out.append("|---" * (len(self.heading_deg) + 1) + "|")
            for c, row in zip(self.cross_track, f):
                out.append(f"| {c:g} | " + " | ".join(f"{v:.2f}" for v in row) + " |")
            out.append(f"\noverall: {f.mean():.3f}\n")
        return "\n".join(out)

    def plot(self, stem: str | Path,
             boundary: tuple[np.ndarray, np.ndarray] | None = None) -> list[Path]:
        """Side-by-side maps (with / without saturation) as PNG and SVG.

        Parameters
        ----------
        stem : path
            Output stem (``<stem>.png`` and ``<stem>.svg``).
        boundary : (x, y) arrays, optional
            A closed curve in (cross-track offset in m, heading error in deg), e.g. a
            certified region's :func:`symform.certify.region.region_boundary`: drawn over
            each map and, magnified, in an inset (it can be far smaller than a cell).
        """
        import matplotlib.pyplot as plt

        from symform.sim.plotting import check_plot_stem, save, style

        check_plot_stem(stem, "roa")
        modes = sorted(self.fraction)
        with style():
            fig, axes = plt.subplots(1, len(modes), figsize=(4.5 * len(modes), 4), squeeze=False)
            for ax, mode in zip(axes[0], modes):
                # each cell centred on its grid point, halfway to its neighbours (the cells
                # cells_meeting tests): an imshow extent from the first to the last grid
                # value would shift every cell by up to half a cell
                im = ax.pcolormesh(cell_edges(self.heading_deg), cell_edges(self.cross_track),
                                   self.fraction[mode], vmin=0, vmax=1, cmap="viridis",
                                   shading="flat")
                ax.set_title(mode)
                ax.set_xlabel("initial heading error (deg)")
                ax.set_ylabel("initial cross-track offset (m)")
                if boundary is not None:
                    _draw_boundary(ax, boundary)
            fig.colorbar(im, ax=axes[0].tolist(), label="fraction converged")
        return save(fig, stem)


def _draw_boundary(ax, boundary: tuple[np.ndarray, np.ndarray]) -> None:
    """The curve at scale on ``ax`` and magnified in an inset in its upper corner."""
    d, h = (np.asarray(v, dtype=float) for v in boundary)
    ax.plot(h, d, color="tab:red", lw=1.2)
    inset = ax.inset_axes([0.60, 0.62, 0.36, 0.28])
    inset.fill(h, d, color="tab:red", alpha=0.3)
    inset.plot(h, d, color="tab:red", lw=1.0)
    inset.set_title("certified region (zoom)", fontsize=7, pad=2)
    inset.tick_params(labelsize=6)
    inset.set_xlabel("deg", fontsize=6, labelpad=1)
    inset.set_ylabel("m", fontsize=6, labelpad=1)
    inset.set_facecolor("white")


def cells_meeting(cross_track: Sequence[float], heading_deg: Sequence[float],
                  boundary: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Which cells of a map over ``cross_track`` x ``heading_deg`` meet a closed curve's region.

    A cell is the rectangle half-way to its neighbours (as :meth:`RegionOfAttraction.plot`
    draws it, the outer cells as wide as their neighbour); it meets the region when a
    point of the curve lies in it or its centre lies inside the curve.

    Returns
    -------
    numpy.ndarray of bool, shape ``(len(cross_track), len(heading_deg))``
    """
    from matplotlib.path import Path as CurvePath

    d, h = (np.asarray(v, dtype=float) for v in boundary)
    rows, cols = np.asarray(cross_track, dtype=float), np.asarray(heading_deg, dtype=float)
    re_, ce = cell_edges(rows), cell_edges(cols)
    curve = CurvePath(np.column_stack([d, h]))
    out = np.zeros((rows.size, cols.size), dtype=bool)
    for i in range(rows.size):
        for j in range(cols.size):
            on = ((d >= re_[i]) & (d <= re_[i + 1]) & (h >= ce[j]) & (h <= ce[j + 1])).any()
            out[i, j] = bool(on or curve.contains_point((rows[i], cols[j])))
    return out


def cell_edges(values: np.ndarray) -> np.ndarray:
    """Edges of the map cells centred on grid ``values`` (halfway between neighbours)."""
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def roa_parameters(cross_track: Sequence[float], heading_deg: Sequence[float], samples: int,
                   duration: float, dt: float) -> list[RunParams]:
    """The sweep runs of the map (both modes)."""
    return [
        RunParams(seed=s, saturate=sat, initial_cross_track=float(c),
                  initial_heading_deg=float(h), duration=float(duration), dt=float(dt))
        for sat in (True, False) for c in cross_track for h in heading_deg
        for s in range(samples)
    ]


def region_of_attraction(
    cross_track: Sequence[float] = (-40, -30, -20, -10, 0, 10, 20, 30, 40),
    heading_deg: Sequence[float] = (-90, -60, -30, 0, 30, 60, 90),
    samples: int = 2,
    duration: float = 600.0,
    dt: float = 0.05,
    *,
    scheduler: str | None = None,
    store: str | Path = Path("roa-results"),
    workers: int = 2,
    progress: bool = False,
) -> RegionOfAttraction:
    """Fraction converged over the grid, with and without guidance saturation.

    Every vehicle starts ``cross_track`` m off its path with heading error
    ``heading_deg``; ``samples`` along-track draws (seeds ``0 .. samples - 1``) per
    cell. Runs go through :func:`symform.sim.sweep.run_sweep` (resumable ``store``);
    ``workers=0`` (and no ``scheduler``) runs them serially in this process without
    starting a Dask cluster. Deterministic: the same grid gives the same fractions.
    """
    cross_track = np.asarray(cross_track, dtype=float)
    heading_deg = np.asarray(heading_deg, dtype=float)
    params = roa_parameters(cross_track, heading_deg, samples, duration, dt)
    sweep = run_sweep(parameters=params, scheduler=scheduler, store=store, workers=workers,
                      progress=progress)
    by_key = {r["key"]: r for r in sweep.results}
    fraction = {}
    for sat, mode in ((True, "guidance saturation"), (False, "raw linear feedback")):
        f = np.zeros((cross_track.size, heading_deg.size))
        for i, c in enumerate(cross_track):
            for j, h in enumerate(heading_deg):
                keys = [RunParams(seed=s, saturate=sat, initial_cross_track=float(c),
                                  initial_heading_deg=float(h), duration=float(duration),
                                  dt=float(dt)).key for s in range(samples)]
                f[i, j] = np.mean([bool(by_key[k]["converged"]) for k in keys])
        fraction[mode] = f
    return RegionOfAttraction(cross_track, heading_deg, fraction, samples, float(duration))
