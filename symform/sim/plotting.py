"""Deterministic figures of the sim layer (paper Figs 2 and 3, ROA map, sweep histograms).

Figures are written as PNG (200 dpi) and SVG with fixed metadata (no date, no
software string) and a fixed SVG hash salt, so the same data give byte-identical
files; the style is :mod:`symform._style`, shared with the report's figures.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from symform._checks import describe  # noqa: E402
from symform._files import check_output_dir, check_output_path, short_path  # noqa: E402
from symform._style import finish, style  # noqa: E402  (one style for every figure)
from symform.errors import InputTypeError, SimulationError, SpecError  # noqa: E402

__all__ = ["save", "style", "check_plot_stem", "trajectories_figure", "formation_error_figure",
           "PLOT_SUFFIXES"]


#: File-name suffixes each kind of figure adds to its stem (before ``.png``/``.svg``).
PLOT_SUFFIXES = {
    "simulation": ("-trajectories", "-formation-errors"),
    "simulation-6dof": ("-trajectories", "-errors"),
    "sweep": ("",),
    "roa": ("",),
}
FORMATS = ("png", "svg")


def check_plot_stem(stem: str | os.PathLike, kind: str = "simulation",
                    formats: Iterable[str] = FORMATS) -> Path:
    """Check, before a simulation or sweep runs, that its figures can be written.

    Parameters
    ----------
    stem : str or path
        Path stem of the figures (``figs/run`` -> ``figs/run-trajectories.png``, ...).
        Missing parent directories are fine when they can be created.
    kind : {"simulation", "sweep", "roa"}
        Which figures: :meth:`SimulationResult.plot
        <symform.sim.result.SimulationResult.plot>` writes two per format, the sweep
        and region-of-attraction plots one.

    Returns
    -------
    pathlib.Path
        The stem.

    Raises
    ------
    symform.errors.SpecError
        An empty stem, a stem naming a directory, an unwritable or non-directory
        parent, or a target that is a directory or not writable.
    """
    if kind not in PLOT_SUFFIXES:
        raise SpecError(f"unknown figure kind {kind!r}; use one of {sorted(PLOT_SUFFIXES)}")
    if not isinstance(stem, (str, os.PathLike)):
        raise InputTypeError(f"plot stem must be a path, got {describe(stem)}")
    text = os.fspath(stem)
    if not isinstance(text, str) or not text.strip():
        raise SpecError("plot stem is empty; give a path stem such as figs/run")
    path = Path(text)
    if text.endswith(("/", os.sep)) or path.name in ("", ".", "..") or path.is_dir():
        raise SpecError(f"plot stem {short_path(text)!r} names a directory; give a file "
                        "stem inside it such as <dir>/run")
    parent = path.parent
    check_output_dir(parent, what="plot directory")
    if parent.is_dir():
        for suffix in PLOT_SUFFIXES[kind]:
            for fmt in formats:
                check_output_path(parent / f"{path.name}{suffix}.{fmt}", what="plot file")
    return path


def save(fig, stem: str | Path, formats: Iterable[str] = FORMATS) -> list[Path]:
    """Write ``fig`` as ``<stem>.png`` and ``<stem>.svg`` with fixed metadata; close it.

    The target is checked first (:func:`check_plot_stem`); a write that fails anyway
    (disk full, permissions changed) is a one-line :class:`SimulationError`.
    """
    formats = tuple(formats)
    try:
        stem = check_plot_stem(stem, "sweep", formats)
        written = []
        try:
            stem.parent.mkdir(parents=True, exist_ok=True)
            with style():
                finish(fig)
                for fmt in formats:
                    path = stem.with_name(stem.name + f".{fmt}")
                    metadata = ({"Software": None} if fmt == "png"
                                else {"Date": None, "Creator": None})
                    fig.savefig(path, format=fmt, metadata=metadata)
                    written.append(path)
        except OSError as exc:
            raise SimulationError(f"cannot write the figure {short_path(stem)}.* "
                                  f"({exc.strerror or exc}); choose another --plot path") from None
    finally:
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
