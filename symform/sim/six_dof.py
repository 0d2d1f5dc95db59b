"""6DOF fleet maps and the seeded example the report shows (issue 12 points 4 and 6).

:func:`region_of_attraction_6dof` simulates a grid of initial conditions applied to every
vehicle of a 6DOF fleet (serially, in this process: each 600 s run of three REMUS 100
takes a fraction of a second) and records which converged (every formation,
cross-track and depth error below 0.1 m at the end), over two planes:

* lateral offset x heading error (along-track and depth at the slot), and
* depth offset x pitch offset (on the path, heading along it).

:func:`six_dof_example` runs the seeded example of ``examples/remus100-fleet.toml``
(nominal and with communication loss), checks the linearization of the simulated loop
against the design's ``F_c`` and writes the figures: what the report's "6DOF
formation" section needs, in one call.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from symform.errors import SimulationError
from symform.sim.result import rounded
from symform.sim.roa import cell_edges

__all__ = ["RegionOfAttraction6DOF", "region_of_attraction_6dof", "six_dof_example",
           "EXAMPLE_SPEC"]

#: The 6DOF example of the report.
EXAMPLE_SPEC = Path(__file__).resolve().parents[2] / "examples" / "remus100-fleet.toml"

_PLANES = {
    "lateral x heading": ("initial lateral offset (m)", "initial heading error (deg)"),
    "depth x pitch": ("initial depth offset (m, down)", "initial pitch offset (deg)"),
}


@dataclass(frozen=True, eq=False)
class RegionOfAttraction6DOF:
    """Converged (1) or not (0) per grid cell, for each plane of :data:`_PLANES`.

    Attributes
    ----------
    axes : dict of str -> (numpy.ndarray, numpy.ndarray)
        Row and column values of each plane (m and deg).
    converged : dict of str -> numpy.ndarray
        ``(rows, columns)`` 0/1 map of each plane.
    duration : float
    """

    axes: dict[str, tuple[np.ndarray, np.ndarray]]
    converged: dict[str, np.ndarray]
    duration: float
    saturate: bool = True
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"duration": rounded(self.duration), "saturate": self.saturate, "planes": {
            name: {"rows": [rounded(v) for v in self.axes[name][0]],
                   "columns": [rounded(v) for v in self.axes[name][1]],
                   "converged": self.converged[name].astype(int).tolist(),
                   "fraction": rounded(float(self.converged[name].mean()))}
            for name in sorted(self.converged)}}

    def to_markdown(self) -> str:
        out = []
        for name in sorted(self.converged):
            rows, cols = self.axes[name]
            r_label, c_label = _PLANES[name]
            out.append(f"**{name}** (1 = converged; rows: {r_label}, columns: {c_label})\n")
            out.append("| | " + " | ".join(f"{c:g}" for c in cols) + " |")
            out.append("|---" * (len(cols) + 1) + "|")
            for r, row in zip(rows, self.converged[name]):
                out.append(f"| {r:g} | " + " | ".join(str(int(v)) for v in row) + " |")
            out.append(f"\nfraction converged: {self.converged[name].mean():.3f}\n")
        return "\n".join(out)

    def plot(self, stem: str | Path) -> list[Path]:
        """Both planes side by side (PNG and SVG, ``<stem>.png``)."""
        import matplotlib.pyplot as plt

        from symform.sim.plotting import check_plot_stem, save, style

        check_plot_stem(stem, "roa")
        names = sorted(self.converged)
        with style():
            fig, axes = plt.subplots(1, len(names), figsize=(5.0 * len(names), 4.2),
                                     squeeze=False)
            for ax, name in zip(axes[0], names):
                rows, cols = self.axes[name]
                im = ax.pcolormesh(cell_edges(cols), cell_edges(rows), self.converged[name],
                                   vmin=0, vmax=1, cmap="viridis", shading="flat")
                ax.set_title(f"6DOF fleet: {name}", fontsize=10)
                ax.set_ylabel(_PLANES[name][0])
                ax.set_xlabel(_PLANES[name][1])
                if name == "depth x pitch":
                    ax.invert_yaxis()  # z is down: deeper starts lower
            fig.colorbar(im, ax=axes[0].tolist(), label="converged (1) / not (0)")
        return save(fig, stem)


def _grid(values: Sequence[float], what: str) -> np.ndarray:
    try:
        v = np.asarray(values, dtype=float).ravel()
    except (TypeError, ValueError):
        raise SimulationError(f"{what} must be a list of numbers") from None
    if v.size == 0 or v.size > 50 or not np.isfinite(v).all():
        raise SimulationError(f"{what} must be 1 to 50 finite numbers, got {v.size}")
    return v


def region_of_attraction_6dof(
    spec=None,
    lateral: Sequence[float] = (-40, -20, 0, 20, 40),
    heading_deg: Sequence[float] = (-90, -45, 0, 45, 90),
    depth: Sequence[float] = (-8, -4, 0, 4, 8),
    pitch_deg: Sequence[float] = (-30, -15, 0, 15, 30),
    duration: float = 600.0,
    *,
    saturate: bool = True,
    method: str = "auto",
) -> RegionOfAttraction6DOF:
    """Which initial offsets of a 6DOF fleet converge, over two planes.

    Parameters
    ----------
    spec : FleetSpec, optional
        A 6DOF fleet spec (default :data:`EXAMPLE_SPEC`).
    lateral, heading_deg : sequence of float
        Grid of the first plane: every vehicle starts ``lateral`` m off its path with
        heading error ``heading_deg`` (at its depth and slot).
    depth, pitch_deg : sequence of float
        Grid of the second plane: every vehicle starts ``depth`` m below (negative:
        above, clipped at the surface) its path depth with its trim pitch plus
        ``pitch_deg``.
    duration : float
        Simulated time of each run (s).
    saturate : bool
        The guidance limits on (default) or the raw linear law.

    Returns
    -------
    RegionOfAttraction6DOF
    """
    from symform.fleet.spec import FleetSpec
    from symform.sim.simulate import guidance_for_spec, simulate

    spec = FleetSpec.from_toml(EXAMPLE_SPEC) if spec is None else spec
    if not spec.is_6dof:
        raise SimulationError(f"region_of_attraction_6dof needs a 6DOF fleet spec; "
                              f"{spec.model!r} is a 3DOF model (use region_of_attraction)")
    g, _ = guidance_for_spec(spec, saturate=saturate)
    n = g.n_vehicles
    zero = np.zeros(n)
    planes = {"lateral x heading": (_grid(lateral, "lateral"),
                                    _grid(heading_deg, "heading_deg")),
              "depth x pitch": (_grid(depth, "depth"), _grid(pitch_deg, "pitch_deg"))}
    converged = {}
    for name, (rows, cols) in planes.items():
        out = np.zeros((rows.size, cols.size), dtype=bool)
        for i, r in enumerate(rows):
            for j, c in enumerate(cols):
                if name == "lateral x heading":
                    X0 = g.initial_state(zero + r, zero, zero, zero + np.radians(c))
                else:
                    X0 = g.initial_state(zero, zero, np.maximum(zero + r, -g.path_depth),
                                         zero, pitch=zero + np.radians(c))
                out[i, j] = simulate(g, X0, duration=duration, method=method).converged
        converged[name] = out
    return RegionOfAttraction6DOF(axes=planes, converged=converged, duration=float(duration),
                                  saturate=bool(saturate))


def six_dof_example(out_dir: str | Path, seed: int = 0, *, comm_loss_at: float = 300.0,
                    roa: bool = True, spec=None) -> dict[str, Any]:
    """The seeded 6DOF example of the report, its figures and checks.

    Parameters
    ----------
    out_dir : path
        Directory for the figures (``six-dof-*.png``/``.svg``).
    seed : int
        Initial condition (:class:`~symform.sim.initial.InitialEnvelope`).
    comm_loss_at : float
        Time of the communication-loss variant (s).
    roa : bool
        Also compute and plot :func:`region_of_attraction_6dof` (about 50 runs).
    spec : FleetSpec, optional
        Default :data:`EXAMPLE_SPEC`.

    Returns
    -------
    dict
        ``result`` and ``comm_loss`` (:class:`~symform.sim.result.SimulationResult`),
        ``linearization_error`` (max ``|A_sim - F_c|``, with and without the leader-speed
        feedforward), ``roa`` (or ``None``) and ``figures`` (written paths).
    """
    from symform.fleet.spec import FleetSpec
    from symform.sim.linearization import closed_loop_linearization
    from symform.sim.simulate import simulate_spec

    spec = FleetSpec.from_toml(EXAMPLE_SPEC) if spec is None else spec
    out = Path(out_dir)
    result = simulate_spec(spec, seed=seed)
    lost = simulate_spec(spec, seed=seed, comm_loss_at=comm_loss_at)
    errors = {}
    for ff in (False, True):
        s = spec.with_overrides(leader_speed_feedforward=ff)
        lin = closed_loop_linearization(s)
        errors["feedforward" if ff else "designed law"] = float(
            np.abs(lin.A - s.design().closed_loop.Fc.toarray()).max())
    figures = result.plot(out / "six-dof") + lost.plot(out / "six-dof-comm-loss")
    region = None
    if roa:
        region = region_of_attraction_6dof(spec)
        figures += region.plot(out / "six-dof-roa")
    return {"result": result, "comm_loss": lost, "linearization_error": errors, "roa": region,
            "figures": figures}
