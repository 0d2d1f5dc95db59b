"""Structured (lower-block-triangular) simulation of large fleets, in chunks, on Dask.

In a star a follower depends on the leader only through the leader's broadcast, in a
chain on its predecessor only: the closed loop is lower block triangular, like the
composite certificate's Lyapunov structure. So the fleet is simulated in pieces:

1. the leader alone, recording its trajectory as the integrator's dense output
   (:class:`~symform.sim.broadcast.DenseTrajectory`);
2. the followers in chunks of ``chunk_size`` vehicles, each chunk integrated on its own
   (``scipy.integrate.RK45``, the stacked ``scipy`` method's integrator) reading the
   broadcast it needs: the leader's (star) or the previous chunk's last vehicle's
   (chain: chunk ``c`` reads chunk ``c - 1``'s; on Dask the run is cut into time windows
   and the chunks advance as a wavefront, see :data:`WAVEFRONT_PER_WORKER`).

Every chunk evaluates the same per-vehicle law as the stacked simulation
(:attr:`~symform.sim.guidance.HybridGuidance.law`, mapped over the chunk and compiled),
so the result equals the stacked one to the integrators' tolerance. Each chunk reduces
its errors on the worker (final errors, peaks, the last 60 s, settling times) and returns
only those per-vehicle numbers: no process ever holds an array of fleet size x samples x
states. The chunk size follows from :func:`symform.limits.max_memory` (see
:func:`chunk_size_for`). Full trajectories are written per chunk only when asked
(``save``).

The vehicle state size comes from the plant, so any plant the per-vehicle law drives plugs
in: a fleet of 6DOF vehicles (:class:`~symform.sim.guidance3d.Guidance3D`, heterogeneous
``[[followers]]`` included) runs the same chunks on its 3D law, each chunk keeping its
vehicles' models, trims and paths and its columns of the fleet's law parameters; its
reductions add the depth error ``d_z`` (``final_depth_error``, the last 60 s, and a
regulated error for ``converged`` and the settling time, as the stacked 6DOF result).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import time
import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.integrate import RK45

from symform._checks import as_int, describe
from symform._progress import Progress
from symform._progress import progress as progress_bar
from symform.errors import SimulationError
from symform.limits import cap_workers, check_memory, max_memory
from symform.sim.broadcast import CONTINUOUS, BroadcastLink, DenseTrajectory
from symform.sim.guidance import HybridGuidance, _fleet_io, wrap_angle
from symform.sim.result import rounded
from symform.sim.trajectory import OVERFLOW, output_grid

__all__ = ["simulate_structured", "simulate_spec_structured", "StructuredResult",
           "chunk_size_for", "broadcast_sweep", "STRUCTURED_FROM", "MAX_CHUNK_VEHICLES",
           "WINDOW"]

#: From this many followers on, ``symform simulate`` uses the structured simulation even
#: without ``--workers`` (in process): the stacked arrays (fleet x samples x states) would
#: take gigabytes from about 10,000 followers on.
STRUCTURED_FROM = 2000
#: Largest chunk: beyond it a chunk's RHS call is long enough that bigger chunks only cost
#: memory and load balance.
MAX_CHUNK_VEHICLES = 2000
#: Time windows per worker of a chain's wavefront on Dask: chunk ``c`` integrates window
#: ``w`` once chunk ``c - 1`` has done window ``w`` and itself window ``w - 1``, so up to
#: ``min(chunks, windows)`` chunks run at once instead of one after the other.
WAVEFRONT_PER_WORKER = 4
#: Seconds at the end of the run over which ``max_abs_*_last_60s`` are taken.
WINDOW = 60.0
#: Above this many followers, a run saved to a directory leaves its per-vehicle lists out of
#: the JSON on stdout (they are in the directory's ``vehicles.json``).
STDOUT_VEHICLES = 1000


# ----------------------------------------------------------------------------- chunks
@dataclass(frozen=True)
class _Chunk:
    """What a worker needs to simulate one chunk (picklable)."""

    index: int
    ids: np.ndarray            # fleet indices of the vehicles (followers >= 1)
    guidance: HybridGuidance   # the chunk's vehicles only (fresh, nothing compiled)
    parameters: np.ndarray     # (n_par, m): the law's columns of these vehicles in the fleet
    X0: np.ndarray             # (m, nx)
    leader: bool
    chain: bool
    duration: float
    record_dt: float
    comm_loss_at: float | None
    link: BroadcastLink
    rtol: float
    atol: float
    tolerance: float
    save: str | None
    t_start: float = 0.0        # the time window this task integrates (a chain's wavefront)
    t_stop: float | None = None  # None: to the end of the run


#: Per-vehicle fields of :class:`~symform.sim.guidance3d.Guidance3D` a chunk keeps its rows of.
_PER_VEHICLE_3D = ("model_index", "path_trim", "input_trim", "path_depth", "depth_limit")


def _is_3d(g: HybridGuidance) -> bool:
    return hasattr(g, "path_errors_3d")


def _sub_guidance(g: HybridGuidance, ids: np.ndarray, leader: bool) -> HybridGuidance:
    """``g`` restricted to the vehicles ``ids`` (followers keep their follower flag; a 6DOF
    fleet's vehicles and a mixed planar fleet's keep their model, trim and path)."""
    m = ids.size
    reference = np.zeros(1, dtype=int) if leader else np.full(m, -1)
    extra = {k: getattr(g, k)[ids] for k in _PER_VEHICLE_3D} if _is_3d(g) else {}
    if not _is_3d(g) and g.heterogeneous:  # a mixed planar fleet: each vehicle's trim, model
        extra = {"vehicle_trims": g.vehicle_trims[ids], "model_index": g.model_index[ids]}
    return dataclasses.replace(
        g, gains=g.gains[ids], reference=reference, path_offset=g.path_offset[ids],
        cross_track_limit=g.cross_track_limit[ids], along_track_limit=g.along_track_limit[ids],
        **extra)


class _ChunkLoop:
    """``(Y, R, comm) -> Y_dot`` of a chunk on vehicle-major ``(m, nx)`` arrays (compiled).

    ``parameters`` are the chunk's columns of the whole fleet's
    :attr:`~symform.sim.guidance.HybridGuidance.parameters` (a 6DOF follower's reads its
    reference's trim speed, which the chunk alone does not hold).
    """

    def __init__(self, g: HybridGuidance, parameters: np.ndarray) -> None:
        m, nx = g.n_vehicles, g.plant.nx
        fun = _fleet_io(g, False, True)
        self._buf, self._eval = fun.buffer()
        self.R = np.zeros((m, nx))
        self.comm = np.ones(m)
        self._par = np.ascontiguousarray(np.asarray(parameters, dtype=float).T)
        self._buf.set_arg(1, memoryview(self.R))
        self._buf.set_arg(2, memoryview(self._par))
        self._buf.set_arg(3, memoryview(self.comm))

    def __call__(self, y: np.ndarray) -> np.ndarray:
        y = np.ascontiguousarray(y)
        out = np.empty_like(y)
        self._buf.set_arg(0, memoryview(y))
        self._buf.set_res(0, memoryview(out))
        self._eval()
        return out


class _Reducer:
    """Per-vehicle errors reduced on the record grid (nothing per sample is kept)."""

    def __init__(self, g: HybridGuidance, m: int, leader: bool, duration: float,
                 tolerance: float) -> None:
        p = g.plant
        self.ix, self.iy, self.ipsi = p.index("x"), p.index("y"), p.index("psi")
        # a 6DOF fleet: the depth error d_z = z - z_path is regulated too
        self.iz = p.index("z") if _is_3d(g) else None
        self.depth = np.asarray(g.path_depth, dtype=float) if _is_3d(g) else None
        self.cb, self.sb = math.cos(g.path_heading), math.sin(g.path_heading)
        self.beta, self.offset, self.d = g.path_heading, g.path_offset, g.desired_distance
        self.leader, self.tol, self.window_from = leader, tolerance, duration - WINDOW - 1e-9
        z = np.zeros(m)
        self.initial = None
        self.final = None
        self.peak_e, self.win_e, self.win_c, self.win_z = z.copy(), z.copy(), z.copy(), z.copy()
        self.settle = np.zeros(m)  # first record time after the last one outside tolerance
        self.samples = 0

    def along(self, Y: np.ndarray) -> np.ndarray:
        return Y[:, self.ix] * self.cb + Y[:, self.iy] * self.sb

    def add(self, t: float, Y: np.ndarray, ref_along: np.ndarray | None) -> None:
        along = self.along(Y)
        cross = -Y[:, self.ix] * self.sb + Y[:, self.iy] * self.cb - self.offset
        theta = wrap_angle(Y[:, self.ipsi] - self.beta)
        e = np.zeros_like(along) if self.leader else ref_along - self.d - along
        dz = None if self.iz is None else Y[:, self.iz] - self.depth
        if self.initial is None:
            self.initial = (cross.copy(), e.copy(), theta.copy(),
                            None if dz is None else dz.copy())
        ae, ac = np.abs(e), np.abs(cross)
        np.maximum(self.peak_e, ae, out=self.peak_e)
        if t >= self.window_from:
            np.maximum(self.win_e, ae, out=self.win_e)
            np.maximum(self.win_c, ac, out=self.win_c)
            if dz is not None:
                np.maximum(self.win_z, np.abs(dz), out=self.win_z)
        outside = (ae >= self.tol) | (ac >= self.tol)
        if dz is not None:
            outside |= np.abs(dz) >= self.tol
        self.settle[outside] = np.inf  # resolved to the next record time below
        self.settle[~outside & np.isinf(self.settle)] = t
        self.final = (cross, e, theta, dz)
        self.samples += 1

    def summary(self) -> dict[str, np.ndarray]:
        c0, e0, h0, z0 = self.initial
        c, e, h, z = self.final
        out = {"initial_cross": c0, "initial_e": e0, "initial_heading": h0, "final_cross": c,
               "final_e": e, "final_heading": h, "peak_e": self.peak_e, "window_e": self.win_e,
               "window_cross": self.win_c, "settle": self.settle}
        if z is not None:
            out.update(initial_depth=z0, final_depth=z, window_depth=self.win_z)
        return out


def _breakpoints(task: _Chunk, send: np.ndarray, t_stop: float) -> np.ndarray:
    """Times in the task's window where the right-hand side jumps (the loss time, the
    packets' arrivals) and its end."""
    points = np.asarray([t_stop] + ([task.comm_loss_at] if task.comm_loss_at is not None
                                    else []) + ([] if task.leader else
                                                list(send + task.link.delay)))
    return np.unique(points[(points > task.t_start) & (points <= t_stop)])


def run_chunk(task: _Chunk, upstream: Any = None, carry: dict | None = None) -> dict[str, Any]:
    """Integrate one chunk over its time window and reduce its errors (on a Dask worker).

    ``upstream`` is the broadcast the chunk reads: ``None`` for the leader, else a
    :class:`~symform.sim.broadcast.DenseTrajectory` or a previous chunk's result (a chain),
    whose ``"broadcast"`` is its last vehicle's trajectory. ``carry`` is this chunk's
    result for the previous window (``None`` for the first): state, reductions, packets.
    A window that ends before the run does returns ``{"carry", "broadcast"}``, the last
    one the chunk's per-vehicle results.
    """
    if isinstance(upstream, dict):
        upstream = upstream["broadcast"]
    g = task.guidance
    m, nx = task.X0.shape
    t_stop = task.duration if task.t_stop is None else float(task.t_stop)
    loop = _ChunkLoop(g, task.parameters)
    grid = output_grid(task.duration, task.record_dt)
    link = task.link
    zoh = not task.leader and not link.continuous
    send = link.send_times(task.duration) if zoh else np.zeros(0)
    got = link.received(task.ids, send.size) if zoh else None
    if carry is None:
        carry = {"y": np.array(task.X0, dtype=float).ravel(), "next_k": 0, "arrived": 0,
                 "red": _Reducer(g, m, task.leader, task.duration, task.tolerance),
                 "sent": {}, "held": np.zeros((m, nx)), "held_ok": np.zeros(m, dtype=bool),
                 "saved": np.full((grid.size, m, nx), np.nan) if task.save else None,
                 "diverged_at": None}
    else:  # a copy: Dask may hand the same object to a retry of this task
        carry = copy.deepcopy(carry["carry"])
    red, sent, held_ok, saved = carry["red"], carry["sent"], carry["held_ok"], carry["saved"]
    loop.R[:] = carry["held"]
    dense = DenseTrajectory(nx) if task.chain or task.leader else None

    def reference_along(t: float, Y: np.ndarray) -> np.ndarray | None:
        if task.leader:
            return None
        up = red.along(upstream(t)[None, :])
        if not task.chain:
            return np.broadcast_to(up, (m,))
        return np.concatenate([up, red.along(Y[:-1])])

    def comm_at(t: float) -> float:
        return 0.0 if task.comm_loss_at is not None and t >= task.comm_loss_at else 1.0

    def fill_reference(t: float, Y: np.ndarray) -> None:
        if task.leader:
            loop.R[:] = Y
        elif task.chain:
            loop.R[0] = upstream(t)
            loop.R[1:] = Y[:-1]
        else:
            loop.R[:] = upstream(t)

    def fun(t: float, y: np.ndarray) -> np.ndarray:
        Y = y.reshape(m, nx)
        if not zoh:
            fill_reference(t, Y)
        return loop(y)

    def record(k: int, t: float, Y: np.ndarray) -> None:
        red.add(t, Y, reference_along(t, Y))
        if saved is not None:
            saved[k] = Y

    def packets(t0: float, t1: float, evaluate) -> None:
        """Store the packets sent in ``(t0, t1]`` (``evaluate(t)``: the chunk's state)."""
        for k in np.flatnonzero((send > t0) & (send <= t1 + 1e-12)):
            packet = np.empty((m, nx))
            if task.chain:
                packet[0] = upstream(send[k])
                packet[1:] = evaluate(send[k])[:-1]
            else:
                packet[:] = upstream(send[k])
            sent[int(k)] = packet

    y, next_k, arrived = carry["y"], carry["next_k"], carry["arrived"]
    t, diverged_at = float(task.t_start), carry["diverged_at"]
    if next_k == 0:
        record(0, 0.0, y.reshape(m, nx))
        if zoh:
            packets(-1.0, 0.0, lambda _t: y.reshape(m, nx))
        next_k = 1
    arrivals = send + link.delay
    for t_end in ([] if diverged_at is not None else _breakpoints(task, send, t_stop)):
        if zoh:  # the packets that have arrived by t: hold the latest received one
            while arrived < send.size and arrivals[arrived] <= t + 1e-12:
                ok = got[:, arrived]
                loop.R[ok] = sent.pop(arrived)[ok]
                held_ok |= ok
                arrived += 1
        loop.comm[:] = comm_at(t) * (held_ok if zoh else 1.0)
        solver = RK45(fun, t, y, float(t_end), rtol=task.rtol, atol=task.atol)
        while solver.status == "running":
            message = solver.step()
            if solver.status == "failed":
                raise SimulationError(f"the integrator failed in chunk {task.index} "
                                      f"({message}); loosen rtol/atol")
            t_old, t_new = solver.t_old, solver.t
            interp = solver.dense_output()
            if dense is not None:
                rows = slice((m - 1) * nx, m * nx)
                dense.add(t_old, t_new - t_old, interp.y_old[rows], interp.Q[rows])
            if zoh:
                packets(t_old, t_new, lambda s, f=interp: f(s).reshape(m, nx))
            while next_k < grid.size and grid[next_k] <= t_new + 1e-12:
                record(next_k, float(grid[next_k]), interp(grid[next_k]).reshape(m, nx))
                next_k += 1
            y = solver.y
            if not (np.isfinite(y).all() and np.abs(y).max() < OVERFLOW):
                diverged_at = float(t_new)
                break
        if diverged_at is not None:
            break
        t = float(t_end)
    if t_stop < task.duration:  # a wavefront window: hand the chunk on to the next one
        carry.update(y=y, next_k=next_k, arrived=arrived, diverged_at=diverged_at,
                     held=loop.R.copy())
        if dense is not None and not dense.freeze()._frozen[0].size:  # diverged earlier
            dense.add(t, max(t_stop - t, 1e-9), y[(m - 1) * nx:], np.zeros((nx, 4)))
        return {"carry": carry, "broadcast": None if dense is None else dense.freeze()}
    out = {"index": task.index, "ids": task.ids, "diverged_at": diverged_at,
           "samples": red.samples, "peak_rss": _peak_rss(), **red.summary()}
    if dense is not None:
        out["broadcast"] = dense.freeze()
    if saved is not None:
        name = "leader" if task.leader else f"chunk-{task.index:05d}"
        path = Path(task.save) / f"{name}.npz"
        np.savez_compressed(path, t=grid, X=saved.transpose(0, 2, 1), vehicles=task.ids,
                            state_names=np.array(g.plant.states))
    return out


def _peak_rss() -> int:
    """Peak resident memory of this process (bytes; 0 where unknown)."""
    try:
        import resource
    except ImportError:  # not on Windows
        return 0
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024


# ----------------------------------------------------------------------------- sizing
def chunk_size_for(nx: int, samples: int, workers: int, save: bool = False,
                   budget: int | None = None, in_flight: int = 0) -> int:
    """Vehicles per chunk so that ``workers`` chunks in flight fit half the memory budget.

    :func:`simulate_structured` then evens the chunks out over ``workers`` local workers
    (a multiple of ``workers`` chunks of equal size); with ``scheduler`` it keeps this size.

    A vehicle in a chunk costs about ``40 nx`` floats (RK45's seven stages, its state, error
    estimate and dense output), ``nx`` per packet in flight (``in_flight``: a sampled link
    keeps ``delay x rate + 2`` packets) and ``samples x nx`` floats when its trajectory is
    saved; the budget is :func:`symform.limits.max_memory` unless given.
    At most :data:`MAX_CHUNK_VEHICLES`, at least 1.
    """
    budget = max_memory() if budget is None else budget
    per_vehicle = _vehicle_bytes(nx, samples, save, in_flight)
    size = int(budget // 2 // max(1, workers) // per_vehicle)
    return max(1, min(MAX_CHUNK_VEHICLES, size))


def _vehicle_bytes(nx: int, samples: int, save: bool, in_flight: int) -> int:
    return 8 * nx * (40 + in_flight + (samples if save else 0))


# ----------------------------------------------------------------------------- result
@dataclass
class StructuredResult:
    """Per-vehicle reductions of a structured simulation (no trajectories).

    ``to_dict()`` has the keys of :meth:`symform.sim.SimulationResult.to_dict` with the
    same meaning, plus ``summary`` (``max``, ``p50``, ``p99`` of the final and last-60-s
    errors over the fleet), ``chunks``, ``chunk_size``, ``workers``, ``link`` and
    ``peak_memory`` (the largest peak resident memory of the processes that ran follower chunks,
    bytes).
    """

    followers: int
    data: dict[str, np.ndarray]
    tolerance: float
    duration: float
    dt: float
    seed: int | None
    comm_loss_at: float | None
    diverged_at: float | None
    chunks: int
    chunk_size: int
    workers: int
    link: BroadcastLink
    guidance: dict[str, Any]
    design: dict[str, Any]
    notes: tuple[str, ...] = ()
    wall_time: float = 0.0
    saved: str | None = None
    peak_memory: int = 0
    method: str = "structured"

    @property
    def final_formation_error(self) -> np.ndarray:
        return self.data["final_e"][1:]

    @property
    def final_cross_track_error(self) -> np.ndarray:
        return self.data["final_cross"]

    @property
    def max_abs_formation_error_last_60s(self) -> float:
        return float(np.max(self.data["window_e"][1:])) if self.followers else 0.0

    @property
    def peak_formation_error(self) -> float:
        return float(np.max(self.data["peak_e"][1:])) if self.followers else 0.0

    @property
    def six_dof(self) -> bool:
        """A 6DOF fleet: the depth errors are regulated errors too."""
        return "final_depth" in self.data

    @property
    def final_depth_error(self) -> np.ndarray | None:
        return self.data["final_depth"] if self.six_dof else None

    def _final_errors(self) -> np.ndarray:
        parts = [self.data["final_cross"], self.data["final_e"][1:]]
        if self.six_dof:
            parts.append(self.data["final_depth"])
        return np.abs(np.concatenate(parts))

    @property
    def converged(self) -> bool:
        return self.diverged_at is None and bool(np.all(self._final_errors() < self.tolerance))

    @property
    def diverged(self) -> bool:
        if self.diverged_at is not None:
            return True
        d = self.data
        start = max(float(np.max(np.abs(d["initial_cross"]))),
                    float(np.max(np.abs(d["initial_e"]))))
        window = max(float(np.max(d["window_cross"])), float(np.max(d["window_e"])))
        if self.six_dof:
            start = max(start, float(np.max(np.abs(d["initial_depth"]))))
            window = max(window, float(np.max(d["window_depth"])))
        return window > 2.0 * start + 10.0

    @property
    def settling_time(self) -> float | None:
        return float(np.max(self.data["settle"])) if self.converged else None

    @property
    def status(self) -> str:
        if self.converged:
            return "converged"
        return "diverged" if self.diverged else "not converged"

    def summary(self) -> dict[str, Any]:
        """Fleet percentiles and worst cases of the per-vehicle errors (m)."""
        d = self.data

        def stats(values: np.ndarray, first: int = 1) -> dict[str, Any]:
            """``worst``: the fleet index (0 = leader) of the vehicle with the largest value."""
            a = np.abs(np.asarray(values, dtype=float))
            if a.size == 0:
                return {"max": None, "p50": None, "p99": None, "worst": None}
            return {"max": rounded(float(a.max())), "p50": rounded(float(np.percentile(a, 50))),
                    "p99": rounded(float(np.percentile(a, 99))),
                    "worst": int(np.argmax(a)) + first}

        settle = d["settle"]
        out = {
            "final_formation_error": stats(d["final_e"][1:]),
            "final_cross_track_error": stats(d["final_cross"], first=0),
            "max_abs_formation_error_last_60s": stats(d["window_e"][1:]),
            "peak_formation_error": stats(d["peak_e"][1:]),
            "settling_time": stats(settle, first=0) if np.isfinite(settle).all() else
            {"max": None, "p50": None, "p99": None, "worst": int(np.argmax(settle)),
             "unsettled": int(np.isinf(settle).sum())},
        }
        if self.six_dof:
            out["final_depth_error"] = stats(d["final_depth"], first=0)
            out["max_abs_depth_error_last_60s"] = stats(d["window_depth"], first=0)
        return out

    def to_dict(self) -> dict[str, Any]:
        """The run as JSON. A fleet of more than :data:`STDOUT_VEHICLES` followers saved to a
        directory (``save=DIR``) keeps its per-vehicle lists in ``DIR/vehicles.json`` only:
        the list keys are then ``null``, ``per_vehicle_file`` names the file and ``summary``
        has the fleet's ``max``, ``p50`` and ``p99``."""
        d = self.data
        in_store = self.saved is not None and self.followers > STDOUT_VEHICLES

        def values(a) -> list | None:
            return None if in_store else [rounded(float(v)) for v in a]

        message = (f"every error below {self.tolerance:g} m by t = {self.duration:g} s"
                   if self.converged else
                   f"largest final error {float(np.nanmax(self._final_errors())):.3g} m"
                   f" >= {self.tolerance:g} m")
        return {
            "final_formation_error": values(d["final_e"][1:]),
            "final_cross_track_error": values(d["final_cross"]),
            "max_abs_formation_error_last_60s": rounded(self.max_abs_formation_error_last_60s),
            "max_abs_cross_track_error_last_60s": rounded(float(np.max(d["window_cross"]))),
            "final_heading_error_deg": values(np.degrees(d["final_heading"])),
            "peak_formation_error": rounded(self.peak_formation_error),
            "converged": self.converged,
            "diverged": self.diverged,
            "diverged_at": rounded(self.diverged_at),
            "status": self.status,
            "message": message,
            "settling_time": rounded(self.settling_time),
            "tolerance": rounded(self.tolerance),
            "followers": self.followers,
            "seed": self.seed,
            "duration": rounded(self.duration),
            "dt": rounded(self.dt),
            "method": self.method,
            "comm_loss_at": rounded(self.comm_loss_at),
            "initial_cross_track_error": values(d["initial_cross"]),
            "initial_formation_error": values(d["initial_e"][1:]),
            "initial_heading_error_deg": values(np.degrees(d["initial_heading"])),
            **({} if not self.six_dof else {
                "final_depth_error": values(d["final_depth"]),
                "max_abs_depth_error_last_60s": rounded(float(np.max(d["window_depth"]))),
                "initial_depth_error": values(d["initial_depth"]),
            }),
            "summary": self.summary(),
            "chunks": self.chunks,
            "chunk_size": self.chunk_size,
            "workers": self.workers,
            "link": self.link.to_dict(),
            "wall_time": rounded(self.wall_time, 3),
            "peak_memory": self.peak_memory,
            "saved": self.saved,
            "per_vehicle_file": (str(Path(self.saved) / "vehicles.json") if in_store else None),
            "notes": list(self.notes),
            "guidance": self.guidance,
            "design": self.design,
        }

    def format_table(self) -> str:
        s = self.summary()
        where = f"on {self.workers} worker(s)" if self.workers else "in this process"
        link = self.link
        lines = [f"structured fleet simulation: {self.followers} followers, {self.duration:g} s, "
                 f"{self.chunks} chunks of <= {self.chunk_size} {where}, "
                 f"{self.wall_time:.1f} s wall",
                 "link: continuous" if link.continuous else
                 f"link: {link.rate:g} Hz, delay {link.delay:g} s, packet loss "
                 f"{link.packet_loss:g}",
                 *[f"note: {n}" for n in self.notes],
                 f"status: {self.status}", "",
                 f"{'over the fleet (m)':<36}{'max':>12}{'p50':>12}{'p99':>12}"]
        for key in ("final_formation_error", "final_cross_track_error",
                    "max_abs_formation_error_last_60s", "peak_formation_error",
                    *(("final_depth_error",) if self.six_dof else ())):
            row = s[key]
            cells = "".join("           -" if row[k] is None else f"{row[k]:>12.4g}"
                            for k in ("max", "p50", "p99"))
            lines.append(f"{key:<36}{cells}")
        return "\n".join(lines)


# ----------------------------------------------------------------------------- driver
def simulate_structured(
    guidance: HybridGuidance,
    initial_state: np.ndarray,
    *,
    topology: str | None = None,
    duration: float = 600.0,
    comm_loss_at: float | None = None,
    rtol: float = 1e-6,
    atol: float = 1e-8,
    record_dt: float = 0.5,
    tolerance: float = 0.1,
    link: BroadcastLink | None = None,
    workers: int = 0,
    scheduler: str | None = None,
    chunk_size: int | None = None,
    save: str | Path | None = None,
    seed: int | None = None,
    design_info: dict[str, Any] | None = None,
    dt: float = 0.05,
    windows: int | None = None,
    progress: bool = False,
) -> StructuredResult:
    """Simulate the fleet leader first, then the followers in chunks (see the module doc).

    Parameters
    ----------
    guidance : HybridGuidance
        The whole fleet's guidance (vehicle 0 = leader).
    initial_state : numpy.ndarray
        ``(nx, N)`` initial states, as :func:`symform.sim.simulate`.
    topology : {"star", "chain"}, optional
        Default: read from ``guidance.reference``.
    duration, comm_loss_at, rtol, atol, record_dt, tolerance
        As :func:`symform.sim.simulate` (``method="scipy"``: RK45).
    link : BroadcastLink, optional
        How followers receive their reference's state (default: continuous).
    workers : int
        ``0``: chunks in this process; ``>= 1``: a ``LocalCluster`` of that many workers
        (capped at the CPU count, with a note). Ignored with ``scheduler``.
    scheduler : str, optional
        Address of an existing Dask scheduler.
    chunk_size : int, optional
        Followers per chunk; default :func:`chunk_size_for`.
    windows : int, optional
        Time windows of a chain's wavefront (default: 1 in process,
        :data:`WAVEFRONT_PER_WORKER` per worker on Dask); a star ignores it.
    progress : bool
        Show a progress bar on stderr (rich) counting the chunks done (the leader is one).
    save : path, optional
        Directory (created if needed) for the per-chunk trajectories ``chunk-NNNNN.npz``
        (``t``, ``X`` as samples x states x vehicles, ``vehicles``), ``leader.npz`` and the
        per-vehicle results ``vehicles.json``.

    Returns
    -------
    StructuredResult

    Raises
    ------
    SimulationError
        Bad options (as :func:`symform.sim.simulate`), a bad link, an unreachable scheduler
        or a chunk that failed on every retry.
    """
    from symform.sim.simulate import check_initial_state, check_times, check_tolerances

    start = time.perf_counter()
    if not isinstance(guidance, HybridGuidance):
        raise SimulationError(
            f"the structured simulation drives a fleet guidance (HybridGuidance or "
            f"Guidance3D), not {describe(guidance)}; build one with "
            "symform.sim.guidance_for_spec")
    duration, _dt, comm_loss_at, record_dt = check_times(duration, dt, comm_loss_at, record_dt)
    rtol, atol = check_tolerances(rtol, atol)
    link = CONTINUOUS if link is None else link
    if not isinstance(link, BroadcastLink):
        raise SimulationError(f"link must be a BroadcastLink, got {describe(link)}")
    link.check(duration)
    workers = as_int(workers, "workers", minimum=0, error=SimulationError)
    n = guidance.n_vehicles
    p = guidance.plant
    X0 = np.asarray(initial_state, dtype=float)
    if X0.shape != (p.nx, n):
        raise SimulationError(f"initial state has shape {X0.shape}; expected ({p.nx}, {n}) "
                              "(states x vehicles)")
    check_initial_state(X0)
    chain = bool(n > 2 and np.array_equal(guidance.reference[1:], np.arange(n - 1)))
    if topology is not None:
        chain = topology == "chain"
    notes: list[str] = []
    if scheduler is None and workers > 0:
        workers, note = cap_workers(workers)
        if note:
            notes.append(note)
    samples = output_grid(duration, record_dt).size
    if save is not None:
        save = Path(save)
        try:
            save.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise SimulationError(f"--save {str(save)!r}: cannot create the directory "
                                  f"({exc.strerror or type(exc).__name__}); choose another "
                                  "directory") from None
    followers = n - 1
    in_flight = 0 if link.continuous else int(math.ceil(link.delay * link.rate)) + 2
    if chunk_size is None:
        chunk_size = chunk_size_for(p.nx, samples, max(1, workers), save is not None,
                                    in_flight=in_flight)
        if workers > 1:  # whole rounds of equal chunks, so every worker gets as many
            count = workers * math.ceil(followers / (workers * chunk_size))
            chunk_size = max(1, math.ceil(followers / count))
    chunk_size = as_int(chunk_size, "chunk_size", minimum=1, error=SimulationError)
    per_vehicle = _vehicle_bytes(p.nx, samples, save is not None, in_flight)
    check_memory(per_vehicle * chunk_size * max(1, workers) + 8 * 30 * n,
                 f"simulating {followers:,} followers in chunks of {chunk_size:,}",
                 hint="use a smaller chunk_size or fewer workers")

    parameters = guidance.parameters  # (n_par, N), sliced per chunk

    def task(index: int, ids: np.ndarray, leader: bool) -> _Chunk:
        return _Chunk(index=index, ids=ids, guidance=_sub_guidance(guidance, ids, leader),
                      parameters=np.ascontiguousarray(parameters[:, ids]),
                      X0=np.ascontiguousarray(X0[:, ids].T), leader=leader, chain=chain,
                      duration=duration, record_dt=record_dt, comm_loss_at=comm_loss_at,
                      link=link, rtol=rtol, atol=atol, tolerance=float(tolerance),
                      save=None if save is None else str(save))

    if windows is None:
        windows = 1 if scheduler is None and workers == 0 else WAVEFRONT_PER_WORKER * max(
            1, workers)
    windows = as_int(windows, "windows", minimum=1, maximum=10_000, error=SimulationError)
    bounds = list(range(1, n, chunk_size)) + [n]
    with progress_bar(bool(progress), total=len(bounds),
                      description=f"simulating {followers:,} followers") as bar:
        lead = run_chunk(task(-1, np.array([0]), True))
        bar.advance()
        tasks = [task(c, np.arange(bounds[c], bounds[c + 1]), False)
                 for c in range(len(bounds) - 1)]
        if scheduler is None and workers == 0:
            results = _run_here(tasks, lead, chain, windows, bar)
        else:
            results = _run_dask(tasks, lead, chain, scheduler, workers, windows, bar)
    data = _gather(n, [lead] + results)
    diverged = [r["diverged_at"] for r in [lead] + results if r["diverged_at"] is not None]

    result = StructuredResult(
        followers=followers, data=data, tolerance=float(tolerance), duration=duration, dt=dt,
        seed=seed, comm_loss_at=comm_loss_at, diverged_at=min(diverged) if diverged else None,
        chunks=len(tasks), chunk_size=chunk_size,
        workers=0 if scheduler is None and workers == 0 else max(1, workers),
        link=link, guidance=guidance.info(per_vehicle=False), design=design_info or {},
        notes=tuple(notes), saved=None if save is None else str(save),
        peak_memory=max([r["peak_rss"] for r in results], default=0))
    result.wall_time = time.perf_counter() - start
    if save is not None:
        (save / "vehicles.json").write_text(json.dumps(
            {k: [rounded(float(v)) for v in a] for k, a in data.items()}))
    return result


def _schedule(tasks: Sequence[_Chunk], leader, chain: bool, windows: int, submit) -> list:
    """Each chunk's last task, submitted in dependency order.

    A star: one task per chunk reading ``leader``. A chain: ``windows`` tasks per chunk, the
    wavefront (chunk ``c``'s window ``w`` reads ``(c - 1, w)``'s broadcast and continues
    from ``(c, w - 1)``). ``submit(task, upstream, carry, w)`` runs or schedules one.
    """
    if not chain:
        return [submit(t, leader, None, 0) for t in tasks]
    count = max(1, windows)
    # windows short at first, where the transient makes the steps small (cubic spacing)
    edges = tasks[0].duration * np.linspace(0.0, 1.0, count + 1) ** 3 if tasks else [0.0]
    last, above = [], [leader] * count
    for t in tasks:
        row, carry = [], None
        for w in range(count):
            piece = dataclasses.replace(t, t_start=float(edges[w]),
                                        t_stop=None if w == count - 1 else float(edges[w + 1]))
            carry = submit(piece, above[w], carry, w)
            row.append(carry)
        above = row
        last.append(row[-1])
    return last


def _run_here(tasks: Sequence[_Chunk], lead: dict, chain: bool, windows: int = 1,
              bar: Progress | None = None) -> list[dict]:
    bar = Progress() if bar is None else bar

    def submit(t: _Chunk, upstream, carry, w: int) -> dict:
        out = run_chunk(t, upstream, carry)
        if t.t_stop is None:  # the chunk's last window
            bar.advance()
        return out

    results = _schedule(tasks, lead, chain, windows, submit)
    for r in results:  # the last vehicles' trajectories were needed by the next chunk only
        r.pop("broadcast", None)
    return results


def _run_dask(tasks: Sequence[_Chunk], lead: dict, chain: bool, scheduler: str | None,
              workers: int, windows: int = 1, bar: Progress | None = None) -> list[dict]:
    from dask.distributed import as_completed

    from symform.sim.sweep import _Cluster, _first_line

    bar = Progress() if bar is None else bar

    cluster = _Cluster(scheduler, workers, error=SimulationError)
    try:
        client = cluster.client
        leader_traj = client.scatter(lead["broadcast"], broadcast=True)
        tag = uuid.uuid4().hex[:12]

        try:
            hosts = sorted(client.scheduler_info().get("workers", {}))
        except Exception:  # noqa: BLE001 - placement is only a hint
            hosts = []

        def submit(t: _Chunk, upstream, carry, w: int):
            # Chunk c prefers worker c mod W: left to data locality, a chain's whole
            # wavefront would follow its carried state onto one worker.
            where = {"workers": [hosts[t.index % len(hosts)]],
                     "allow_other_workers": True} if hosts else {}
            return client.submit(run_chunk, t, upstream, carry, retries=3, pure=False,
                                 key=f"symform-chunk-{tag}-{t.index}-{w}", **where)

        futures = _schedule(tasks, leader_traj, chain, windows, submit)
        done: dict[str, dict] = {}
        for f in as_completed(futures):  # the bar moves as chunks finish, in any order
            try:
                r = f.result()
            except Exception as exc:  # noqa: BLE001 - a chunk that failed on every retry
                raise SimulationError(f"a chunk of the structured simulation failed on the "
                                      f"Dask cluster ({_first_line(exc)}); retry, or use "
                                      "--workers 0 to run in this process") from None
            r.pop("broadcast", None)
            done[f.key] = r
            bar.advance()
        return [done[f.key] for f in futures]
    finally:
        cluster.close()


def _gather(n: int, results: Sequence[dict]) -> dict[str, np.ndarray]:
    """Per-vehicle arrays of the whole fleet (fleet size x a few numbers, no samples)."""
    keys = ("initial_cross", "initial_e", "initial_heading", "final_cross", "final_e",
            "final_heading", "peak_e", "window_e", "window_cross", "settle")
    if results and "final_depth" in results[0]:  # a 6DOF fleet
        keys += ("initial_depth", "final_depth", "window_depth")
    data = {k: np.full(n, np.nan) for k in keys}
    for r in results:
        for k in keys:
            data[k][r["ids"]] = r[k]
    return data


def simulate_spec_structured(spec, seed: int = 0, duration: float = 600.0,
                             comm_loss_at: float | None = None, *,
                             link: BroadcastLink | None = None, workers: int = 0,
                             scheduler: str | None = None, chunk_size: int | None = None,
                             save: str | Path | None = None, rtol: float = 1e-6,
                             atol: float = 1e-8, record_dt: float = 0.5,
                             tolerance: float = 0.1, saturate: bool = True,
                             initial_state: np.ndarray | None = None,
                             windows: int | None = None,
                             progress: bool = False) -> StructuredResult:
    """:func:`simulate_structured` of a fleet spec from the seeded initial condition of
    :func:`symform.sim.simulate_spec` (the same draw, so the two are comparable); a 6DOF
    spec (heterogeneous ``[[followers]]`` included) runs on its 3D guidance.
    ``progress`` shows a bar on stderr counting the chunks."""
    from symform.sim.initial import InitialEnvelope, sample_initial_state
    from symform.sim.simulate import check_seed, check_times, check_tolerances, guidance_for_spec

    seed = check_seed(seed)
    check_times(duration, 0.05 if duration >= 0.05 else duration, comm_loss_at, record_dt)
    check_tolerances(rtol, atol)
    if link is not None:
        if not isinstance(link, BroadcastLink):
            raise SimulationError(f"link must be a BroadcastLink, got {describe(link)}")
        link.check(float(duration))
    guidance, info = guidance_for_spec(spec, saturate=saturate)
    if initial_state is None:
        initial_state = sample_initial_state(guidance, InitialEnvelope(), seed)
    return simulate_structured(
        guidance, initial_state, topology=str(spec.topology), duration=duration,
        comm_loss_at=comm_loss_at, rtol=rtol, atol=atol, record_dt=record_dt,
        tolerance=tolerance, link=link, workers=workers, scheduler=scheduler,
        chunk_size=chunk_size, save=save, seed=seed, design_info=info, windows=windows,
        progress=progress)


def broadcast_sweep(spec, rates: Sequence[float], losses: Sequence[float], *,
                    delay: float = 0.0, seed: int = 0, duration: float = 600.0,
                    link_seed: int = 0, **options: Any) -> list[dict[str, Any]]:
    """Formation error over a grid of communication rates x packet-loss probabilities.

    Each cell simulates ``spec`` (:func:`simulate_spec_structured`, same initial
    condition) over a :class:`~symform.sim.broadcast.BroadcastLink` of that rate, loss and
    ``delay``. Returns one row per cell: ``rate``, ``packet_loss``, ``delay``,
    ``final_formation_error`` (max over the fleet, m), ``peak_formation_error``,
    ``max_abs_formation_error_last_60s``, ``converged`` (every error below the tolerance
    at the end), ``diverged`` and ``status``; the report draws it.

    A sampled link leaves a steady lag of about ``speed x (delay + 1 / (2 rate))`` behind
    the slot even when the loop is stable, so ``converged`` turns false long before
    ``diverged`` turns true (low rates with heavy loss).
    """
    rows = []
    for rate in rates:
        for loss in losses:
            link = BroadcastLink(rate=rate, delay=delay, packet_loss=loss, seed=link_seed)
            r = simulate_spec_structured(spec, seed=seed, duration=duration, link=link,
                                         **options)
            rows.append({"rate": link.rate, "packet_loss": link.packet_loss,
                         "delay": link.delay,
                         "final_formation_error": rounded(float(np.max(np.abs(
                             r.final_formation_error))) if r.followers else 0.0),
                         "peak_formation_error": rounded(r.peak_formation_error),
                         "max_abs_formation_error_last_60s":
                             rounded(r.max_abs_formation_error_last_60s),
                         "converged": r.converged, "diverged": r.diverged,
                         "status": r.status})
    return rows
