"""The result of one fleet simulation: arrays, a tidy table, the contract JSON, figures."""

from __future__ import annotations

import csv
import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from symform.errors import InputTypeError, SpecError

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
    def to_dict(self, series: bool = False) -> dict[str, Any]:
        """JSON-ready contract keys plus diagnostics (deterministic).

        Parameters
        ----------
        series : bool
            Also include ``series``: the full time series and settings, exactly, so that
            :meth:`from_dict` can rebuild the result (large: ``T x nx x N`` numbers).
        """
        i0 = 0
        out = {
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
        if series:
            out["series"] = self._series()
        return out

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

    # ------------------------------------------------------------ save and load
    _ARRAYS = ("t", "X", "U", "cross_track_error", "heading_error", "formation_error",
               "path_offset")
    _SCALARS = ("path_heading", "tolerance", "duration", "dt", "method", "seed", "comm_loss_at",
                "diverged_at")

    def _series(self) -> dict[str, Any]:
        """Everything :meth:`from_dict` needs, unrounded (arrays as nested lists)."""
        out: dict[str, Any] = {k: np.asarray(getattr(self, k), dtype=float).tolist()
                               for k in self._ARRAYS}
        out.update({k: getattr(self, k) for k in self._SCALARS})
        out.update(state_names=list(self.state_names), input_names=list(self.input_names))
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SimulationResult:
        """Rebuild a result from ``to_dict(series=True)`` (or its JSON).

        Raises
        ------
        InputTypeError
            ``data`` is not a dict.
        SpecError
            ``data`` has no ``series`` (a summary cannot be turned back into a simulation)
            or its arrays do not fit together.
        """
        if not isinstance(data, dict):
            raise InputTypeError(f"SimulationResult.from_dict needs a dict, got "
                                 f"{type(data).__name__}")
        series = data.get("series")
        if not isinstance(series, dict):
            raise SpecError("this simulation dict has no 'series' (it is the summary); save it "
                            "with to_dict(series=True) or SimulationResult.save(path)")
        missing = [k for k in cls._ARRAYS + cls._SCALARS + ("state_names", "input_names")
                   if k not in series]
        if missing:
            raise SpecError(f"the simulation series lacks {', '.join(missing)}")
        arrays = {}
        for k in cls._ARRAYS:
            try:  # JSON writes non-finite numbers as null: they come back as NaN
                arrays[k] = np.array(series[k], dtype=float)
            except (TypeError, ValueError):
                raise SpecError(f"the simulation series {k!r} is not a numeric array") from None
        return cls._build(arrays, {k: series[k] for k in cls._SCALARS},
                          series["state_names"], series["input_names"],
                          data.get("guidance") or {}, data.get("design") or {})

    @classmethod
    def from_json(cls, text: str | os.PathLike) -> SimulationResult:
        """:meth:`from_dict` of JSON text, or of the JSON file at ``text`` (a path)."""
        from symform._files import read_text_file
        from symform.limits import max_memory

        if isinstance(text, os.PathLike):
            text = read_text_file(text, what="simulation JSON file", error=SpecError,
                                  max_bytes=max_memory() // 8)
        elif not isinstance(text, str):
            raise InputTypeError(f"SimulationResult.from_json needs JSON text or a path, got "
                                 f"{type(text).__name__}")
        try:
            data = json.loads(text)
        except (ValueError, RecursionError) as exc:
            raise SpecError(f"simulation JSON is not valid: {' '.join(str(exc).split())[:120]}"
                            ) from None
        return cls.from_dict(data)

    @classmethod
    def _build(cls, arrays: dict[str, np.ndarray], scalars: dict[str, Any], state_names,
               input_names, guidance, design) -> SimulationResult:
        t, X, U = arrays["t"], arrays["X"], arrays["U"]
        T = t.shape[0] if t.ndim == 1 else -1
        n = X.shape[2] if X.ndim == 3 else -1
        shapes = {"X": (T, len(state_names), n), "U": (T, len(input_names), n),
                  "cross_track_error": (T, n), "heading_error": (T, n),
                  "formation_error": (T, n - 1), "path_offset": (n,)}
        bad = [k for k, shape in shapes.items() if arrays[k].shape != shape]
        if T < 1 or n < 1 or bad:
            raise SpecError(f"the simulation arrays do not fit together ({', '.join(bad) or 't'}"
                            f" has the wrong shape); save them with SimulationResult.save")

        def optional(v):
            return None if v is None else float(v)

        return cls(t=t, X=X, U=U, state_names=list(state_names), input_names=list(input_names),
                   cross_track_error=arrays["cross_track_error"],
                   heading_error=arrays["heading_error"],
                   formation_error=arrays["formation_error"], path_offset=arrays["path_offset"],
                   path_heading=float(scalars["path_heading"]),
                   tolerance=float(scalars["tolerance"]), duration=float(scalars["duration"]),
                   dt=float(scalars["dt"]), method=str(scalars["method"]),
                   seed=None if scalars["seed"] is None else int(scalars["seed"]),
                   comm_loss_at=optional(scalars["comm_loss_at"]),
                   diverged_at=optional(scalars["diverged_at"]),
                   guidance=dict(guidance), design=dict(design))

    def columns(self) -> dict[str, np.ndarray]:
        """The time series as named columns: ``t``, then per vehicle ``i`` (0 = leader) its
        states ``<state>_i``, inputs ``<input>_i``, cross-track error ``d_perp_i`` (m),
        heading error ``theta_p_i`` (rad) and, for a follower, formation error ``e_x_i`` (m).
        """
        out = {"t": np.asarray(self.t, dtype=float)}
        for i in range(self.n_vehicles):
            out.update({f"{s}_{i}": self.X[:, j, i] for j, s in enumerate(self.state_names)})
            out.update({f"{u}_{i}": self.U[:, j, i] for j, u in enumerate(self.input_names)})
            out[f"d_perp_{i}"] = self.cross_track_error[:, i]
            out[f"theta_p_{i}"] = self.heading_error[:, i]
            if i:
                out[f"e_x_{i}"] = self.formation_error[:, i - 1]
        return out

    def _meta(self) -> dict[str, Any]:
        meta = {k: getattr(self, k) for k in self._SCALARS}
        meta.update(state_names=list(self.state_names), input_names=list(self.input_names),
                    n_vehicles=self.n_vehicles,
                    path_offset=np.asarray(self.path_offset, dtype=float).tolist(),
                    guidance=self.guidance, design=self.design, format="symform-simulation/1")
        return meta

    def save(self, path: str | os.PathLike) -> Path:
        """Write the time series with named columns (:meth:`columns`) to ``path``.

        ``.npz``: one array per column plus ``meta`` (JSON text of the settings);
        ``.csv``: a ``# symform-simulation {...}`` comment line with the settings, then the
        header ``t,u_0,v_0,...,e_x_1,...`` and one row per output time (17 significant
        digits, so :meth:`load` gives back the same numbers).

        Raises
        ------
        SpecError
            ``path`` does not end in ``.npz`` or ``.csv``, or cannot be written.
        """
        from symform._files import check_output_path
        from symform._jsonutil import dumps

        target = self.check_save_path(path)
        check_output_path(target, what="simulation file")
        cols = self.columns()
        meta = dumps(self._meta(), indent=None)
        if target.suffix.lower() == ".npz":
            with open(target, "wb") as fh:
                np.savez(fh, meta=np.array(meta), **cols)
            return target
        table = np.column_stack(list(cols.values()))
        with open(target, "w", encoding="utf-8", newline="") as fh:
            fh.write(f"# symform-simulation {meta}\n")
            writer = csv.writer(fh, lineterminator="\n")
            writer.writerow(list(cols))
            writer.writerows([[repr(float(v)) for v in row] for row in table])
        return target

    @staticmethod
    def check_save_path(path: Any) -> Path:
        """``path`` as a :class:`Path` ending in ``.npz`` or ``.csv`` (else a one-line
        :class:`SpecError`); used by the CLI's ``--save`` before the simulation runs."""
        if not isinstance(path, (str, os.PathLike)):
            raise InputTypeError(f"the simulation file must be a path, got "
                                 f"{type(path).__name__}")
        target = Path(path)
        if target.suffix.lower() not in (".npz", ".csv"):
            raise SpecError(f"simulation file {str(target)[:120]!r}: the name must end in .npz "
                            "or .csv (which selects the format)")
        return target

    @classmethod
    def load(cls, path: str | os.PathLike) -> SimulationResult:
        """Read a file written by :meth:`save` (``.npz`` or ``.csv``, by suffix).

        Raises
        ------
        SpecError
            Wrong suffix, missing or unreadable file, or not a symform simulation file.
        """
        target = cls.check_save_path(path)
        if not target.is_file():
            raise SpecError(f"simulation file {str(target)[:120]}: no such file (or not a "
                            "regular file)")
        if target.suffix.lower() == ".npz":
            cols, meta = cls._read_npz(target)
        else:
            cols, meta = cls._read_csv(target)
        return cls._from_columns(cols, meta, target)

    @staticmethod
    def _read_npz(target: Path) -> tuple[dict[str, np.ndarray], Any]:
        try:
            with np.load(target, allow_pickle=False) as data:
                cols = {k: np.asarray(data[k]) for k in data.files if k != "meta"}
                meta = json.loads(str(data["meta"])) if "meta" in data.files else None
        except (OSError, ValueError, KeyError, EOFError) as exc:
            raise SpecError(f"simulation file {str(target)[:120]}: not a readable .npz written "
                            f"by SimulationResult.save ({type(exc).__name__})") from None
        return cols, meta

    @staticmethod
    def _read_csv(target: Path) -> tuple[dict[str, np.ndarray], Any]:
        from symform._files import read_text_file
        from symform.limits import max_memory

        text = read_text_file(target, what="simulation file", error=SpecError,
                              max_bytes=max_memory() // 8)
        first, _, rest = text.partition("\n")
        prefix = "# symform-simulation "
        if not first.startswith(prefix):
            raise SpecError(f"simulation file {str(target)[:120]}: not a CSV written by "
                            "SimulationResult.save (its first line is not '# symform-simulation"
                            " {...}')")
        try:
            meta = json.loads(first[len(prefix):])
            rows = list(csv.reader(io.StringIO(rest)))
            header, body = rows[0], rows[1:]
            table = np.array(body, dtype=float).reshape(len(body), len(header))
        except (ValueError, IndexError, RecursionError):
            raise SpecError(f"simulation file {str(target)[:120]}: the CSV is damaged (bad "
                            "settings line, header or numbers)") from None
        return {name: table[:, k] for k, name in enumerate(header)}, meta

    @classmethod
    def _from_columns(cls, cols: dict[str, np.ndarray], meta: Any, target: Path
                      ) -> SimulationResult:
        where = f"simulation file {str(target)[:120]}"
        if not isinstance(meta, dict) or meta.get("format") != "symform-simulation/1":
            raise SpecError(f"{where}: no symform settings (meta); write it with "
                            "SimulationResult.save")
        try:
            n = int(meta["n_vehicles"])
            states, inputs = list(meta["state_names"]), list(meta["input_names"])

            def col(name: str) -> np.ndarray:
                return np.asarray(cols[name], dtype=float)

            arrays = {
                "t": col("t"),
                "X": np.stack([np.column_stack([col(f"{s}_{i}") for s in states])
                               for i in range(n)], axis=2),
                "U": np.stack([np.column_stack([col(f"{u}_{i}") for u in inputs])
                               for i in range(n)], axis=2),
                "cross_track_error": np.column_stack([col(f"d_perp_{i}") for i in range(n)]),
                "heading_error": np.column_stack([col(f"theta_p_{i}") for i in range(n)]),
                "formation_error": (np.column_stack([col(f"e_x_{i}") for i in range(1, n)])
                                    if n > 1 else np.zeros((col("t").size, 0))),
                "path_offset": np.asarray(meta["path_offset"], dtype=float),
            }
        except KeyError as exc:
            raise SpecError(f"{where}: the column or setting {exc.args[0]!r} is missing") from None
        except (TypeError, ValueError):
            raise SpecError(f"{where}: the columns do not fit together") from None
        return cls._build(arrays, {k: meta.get(k) for k in cls._SCALARS}, states, inputs,
                          meta.get("guidance") or {}, meta.get("design") or {})

    # ------------------------------------------------------------ Jupyter
    def __repr__(self) -> str:
        return (f"<SimulationResult {self.n_vehicles - 1} followers, {self.duration:g} s "
                f"({self.method}): {self.status}, max |formation error| in the last 60 s "
                f"{self.max_abs_formation_error_last_60s:.3g} m>")

    def _repr_html_(self) -> str:
        """Jupyter: the status and the final errors of each vehicle (up to 50)."""
        from symform._html import html_pairs, html_section, html_table

        fe, ct = self.final_formation_error, self.final_cross_track_error
        summary = [("followers", str(self.n_vehicles - 1)),
                   ("duration", f"{self.duration:g} s"), ("step", f"{self.dt:g} s"),
                   ("integrator", self.method), ("seed", str(self.seed)),
                   ("status", self.status), ("message", self.message)]
        if self.comm_loss_at is not None:
            summary.append(("communication lost at", f"{self.comm_loss_at:g} s"))
        rows = [[f"{ct[i]:+.4f}", "-" if i == 0 else f"{fe[i - 1]:+.4f}"]
                for i in range(min(self.n_vehicles, 50))]
        return html_section(
            html_pairs(summary, caption="fleet simulation"),
            html_table(rows, header=["vehicle", "final cross-track error (m)",
                                     "final formation error (m)"],
                       row_labels=self.vehicle_names[:50]),
        )
