"""Monte Carlo sweeps of fleet simulations on Dask, with a resumable on-disk store.

Each run is a :class:`RunParams` (seed, trim speed, Q/R weight scale, fleet size,
communication-loss time, guidance saturation, optionally a fixed initial offset).
Runs execute as tasks on a ``dask.distributed`` cluster: a ``LocalCluster`` of
``workers`` processes with one thread each by default, or an existing scheduler.

Store: one JSON file per run, ``<store>/<key>.json``, ``key`` = SHA-256 of the run's
canonical parameter JSON. The task itself writes its file, atomically (temporary
file in the same directory + ``os.replace``), so a file either holds a complete
result or does not exist. Every record is checked against its schema when read
(:func:`record_problem`); an invalid, partial or foreign one (or a directory in its
place) is renamed to ``<key>.json.invalid-<n>``, never deleted, listed in the result's
``invalid_records`` and run again. Re-running a sweep skips every run with a valid file;
a worker killed mid-task loses only the task in flight, which the scheduler runs
again elsewhere, and because the file name is the parameters' hash a repeated run
overwrites its own file: results are never lost and never duplicated.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import logging
import math
import os
import sys
import tempfile
import time
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, fields
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from symform._checks import describe
from symform._files import read_text_file, short_path
from symform._format import fmt as format_number
from symform._progress import progress as progress_bar
from symform.errors import SimulationError, SpecError, SweepError, SymformError
from symform.limits import cap_workers, check_count, check_memory
from symform.sim.result import rounded

__all__ = ["RunParams", "SweepResult", "run_sweep", "sweep_parameters", "iter_sweep_parameters",
           "run_one", "execute", "read_record", "record_problem", "load_stored", "keep_aside",
           "MAX_RUNS"]

#: How long to wait for an existing scheduler before giving up (s).
CONNECT_TIMEOUT = 3.0
#: How long the client waits for a fresh LocalCluster's scheduler (s).
START_TIMEOUT = 30.0
#: Most runs one sweep may have (split larger studies over several sweeps/stores).
MAX_RUNS = 100_000
#: Planned memory per run of a sweep: its parameters, key and summary (bytes).
RUN_BYTES = 8 * 1024
#: How sweeps start a LocalCluster: one thread per worker process, no dashboard, and the
#: scheduler's HTTP endpoint on a free port (its default 8787 would warn whenever
#: another cluster runs on the machine).
LOCAL_CLUSTER_OPTIONS: dict[str, Any] = {
    "threads_per_worker": 1, "processes": True, "dashboard_address": None,
    "scheduler_kwargs": {"dashboard": False, "dashboard_address": "127.0.0.1:0"},
    "silence_logs": logging.CRITICAL,
}
#: Tasks in flight per worker: parameters are submitted in a sliding window.
WINDOW_PER_WORKER = 4


@dataclass(frozen=True)
class RunParams:
    """Parameters of one simulation run of a sweep (all JSON-serializable)."""

    seed: int
    followers: int = 2
    speed: float = 1.5
    q_scale: float = 1.0
    r_scale: float = 1.0
    comm_loss_at: float | None = None
    duration: float = 600.0
    dt: float = 0.05
    saturate: bool = True
    initial_cross_track: float | None = None
    initial_heading_deg: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def key(self) -> str:
        """Hash of the canonical parameter JSON (the run's store file name)."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:24]

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunParams:
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})


def iter_sweep_parameters(
    runs: int,
    seed: int = 0,
    *,
    speeds: Sequence[float] = (1.5, 1.2, 1.8),
    q_scales: Sequence[float] = (1.0, 10.0),
    r_scales: Sequence[float] = (1.0,),
    followers: Sequence[int] = (2, 4),
    comm_loss_at: Sequence[float | None] = (None, 300.0),
    duration: float = 600.0,
    dt: float = 0.05,
) -> Iterator[RunParams]:
    """The runs of :func:`sweep_parameters`, generated one at a time (nothing is kept).

    A communication-loss choice after ``duration`` means no loss within the run and
    becomes ``None``.
    """
    rng = np.random.default_rng(seed)
    for k in range(runs):
        run_seed = int(rng.integers(0, 2**31 - 1))
        pick = [rng.integers(0, len(c)) for c in (speeds, q_scales, r_scales, followers,
                                                    comm_loss_at)]
        if k == 0:
            pick = [0, 0, 0, 0, 0]
        loss = comm_loss_at[pick[4]]
        yield RunParams(
            seed=run_seed, speed=float(speeds[pick[0]]), q_scale=float(q_scales[pick[1]]),
            r_scale=float(r_scales[pick[2]]), followers=int(followers[pick[3]]),
            comm_loss_at=loss if loss is None or loss <= duration else None,
            duration=float(duration), dt=float(dt),
        )


def sweep_parameters(runs: int, seed: int = 0, **options: Any) -> list[RunParams]:
    """``runs`` run parameters drawn deterministically from ``seed``.

    Run 0 is the paper's setup (1.5 m/s, Q = R = I, 2 followers, no loss); the
    others pick each option uniformly from the given choices (keyword options
    ``speeds``, ``q_scales``, ``r_scales``, ``followers``, ``comm_loss_at``,
    ``duration``, ``dt`` of :func:`iter_sweep_parameters`), and every run has its own
    initial-condition seed.
    """
    return list(iter_sweep_parameters(runs, seed, **options))


def execute(params: RunParams) -> dict[str, Any]:
    """Simulate one run; returns its summary (errors are captured, not raised)."""
    from symform.sim.initial import InitialEnvelope, initial_state, sample_initial_state
    from symform.sim.simulate import check_seed, check_times, simulate

    summary: dict[str, Any] = {"params": params.to_dict(), "key": params.key}
    try:
        guidance, info = _guidance(params.followers, params.speed, params.q_scale,
                                   params.r_scale, params.saturate)
        if params.initial_cross_track is not None or params.initial_heading_deg is not None:
            n = guidance.n_vehicles
            along = np.random.default_rng(params.seed).uniform(-20.0, 20.0, n)
            X0 = initial_state(guidance, cross=np.full(n, params.initial_cross_track or 0.0),
                               along=along,
                               heading=np.full(n, math.radians(params.initial_heading_deg or 0)))
        else:
            X0 = sample_initial_state(guidance, InitialEnvelope(), check_seed(params.seed))
        check_times(params.duration, params.dt, params.comm_loss_at)
        result = simulate(guidance, X0, duration=params.duration, dt=params.dt,
                          comm_loss_at=params.comm_loss_at, record_dt=1.0, seed=params.seed,
                          design_info=info)
        d = result.to_dict()
        summary.update({
            "status": d["status"], "converged": d["converged"], "diverged": d["diverged"],
            "settling_time": d["settling_time"], "peak_formation_error": d["peak_formation_error"],
            "final_formation_error": d["final_formation_error"],
            "final_cross_track_error": d["final_cross_track_error"],
            "max_abs_formation_error_last_60s": d["max_abs_formation_error_last_60s"],
            "error": None,
        })
    except (SimulationError, SpecError, SymformError) as exc:
        summary.update({"status": "error", "converged": False, "diverged": False,
                        "settling_time": None, "peak_formation_error": None,
                        "error": " ".join(str(exc).split())})
    return summary


@lru_cache(maxsize=32)
def _guidance(followers: int, speed: float, q_scale: float, r_scale: float, saturate: bool):
    """Guidance and design of one sweep configuration, built once per process (worker):
    runs differing only in seed, comm-loss time or initial offsets share it, so a run
    costs its integration, not a fresh symbolic augmentation and LQR design."""
    from symform.fleet.spec import FleetSpec
    from symform.sim.simulate import guidance_for_spec

    spec = FleetSpec().with_overrides(followers=followers, speed=speed, Q=q_scale, R=r_scale)
    return guidance_for_spec(spec, saturate=saturate)


def write_atomic(path: Path, data: dict[str, Any]) -> None:
    """Write JSON to ``path`` atomically (temporary file + ``os.replace``)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(data, fh, sort_keys=True, indent=1)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def run_one(params: dict[str, Any], store: str) -> dict[str, Any]:
    """Dask task: simulate ``params`` and store the result under its key."""
    run = RunParams.from_dict(params)
    summary = execute(run)
    write_atomic(Path(store) / f"{run.key}.json", summary)
    return summary


_STATUSES = ("converged", "diverged", "not converged", "error")


def _number(value: Any, *, null: bool = True) -> bool:
    if value is None:
        return null
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


def record_problem(data: Any, key: str) -> str | None:
    """Why ``data`` is not a valid store record of run ``key`` (``None`` when it is).

    A record is a JSON object with the run's ``key`` (the file name), ``params`` that
    hash to that key, a known ``status``, boolean ``converged``/``diverged``
    consistent with it, finite numbers (or ``null``) as metrics, and for a finished
    run its final errors.
    """
    if not isinstance(data, dict):
        return f"not a JSON object but {type(data).__name__}"
    if data.get("key") != key:
        return "its key does not match the file name"
    params = data.get("params")
    if not isinstance(params, dict):
        return "it has no params object"
    try:
        if RunParams.from_dict(params).key != key:
            return "its params do not hash to its key"
    except (TypeError, ValueError):
        return "its params are not a run's parameters"
    status = data.get("status")
    if status not in _STATUSES:
        return f"unknown status {describe(status)}"
    for name in ("converged", "diverged"):
        if not isinstance(data.get(name), bool):
            return f"{name} is not true/false"
    if data["converged"] != (status == "converged"):
        return "converged contradicts its status"
    if "error" not in data:
        return "error is missing"
    if not (isinstance(data["error"], str) if status == "error" else data["error"] is None):
        return "error contradicts its status"
    for name in ("settling_time", "peak_formation_error"):
        if name not in data or not _number(data[name]):
            return f"{name} is missing or not a finite number"
    if status == "error":
        return None
    if not _number(data.get("max_abs_formation_error_last_60s", "missing")):
        return "max_abs_formation_error_last_60s is missing or not a finite number"
    for name in ("final_formation_error", "final_cross_track_error"):
        values = data.get(name)
        if not isinstance(values, list) or not all(_number(v) for v in values):
            return f"{name} is missing or not a list of finite numbers"
    if status == "converged" and (data["settling_time"] is None
                                  or None in data["final_formation_error"]):
        return "a converged run without its settling time or final errors"
    return None


def _no_constants(name: str) -> None:
    raise ValueError(f"{name} is not a finite number")


def read_record(store: Path, key: str) -> tuple[dict[str, Any] | None, str | None]:
    """The stored record of run ``key`` and why it is invalid.

    Returns ``(record, None)`` for a valid record, ``(None, None)`` when there is no
    file, and ``(None, reason)`` for a file that is not a valid record (unreadable,
    a directory or special file, not JSON, NaN metrics, wrong schema).
    """
    path = Path(store) / f"{key}.json"
    if not os.path.lexists(path):
        return None, None
    try:
        text = read_text_file(path, what="sweep record", error=SweepError)
        data = json.loads(text, parse_constant=_no_constants)
    except SweepError as exc:
        return None, " ".join(str(exc).split())
    except (ValueError, RecursionError) as exc:
        return None, f"not valid JSON ({' '.join(str(exc).split())[:80]})"
    problem = record_problem(data, key)
    return (None, problem) if problem else (data, None)


def load_stored(store: Path, key: str) -> dict[str, Any] | None:
    """A finished run from the store, or ``None`` (missing or invalid: redo it)."""
    return read_record(store, key)[0]


def keep_aside(path: Path) -> Path:
    """Rename an invalid record to ``<name>.invalid-<n>`` (never deleted); the new path."""
    n = 1
    while os.path.lexists(path.with_name(f"{path.name}.invalid-{n}")):
        n += 1
    target = path.with_name(f"{path.name}.invalid-{n}")
    try:
        os.rename(path, target)
    except OSError as exc:
        raise SweepError(f"cannot move the invalid sweep record {short_path(path)} aside "
                         f"({exc.strerror or exc}); move or remove it by hand") from None
    return target


def _check_store(store: Path) -> Path:
    store = Path(store)
    try:
        store.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=store, prefix=".probe.", delete=True)
        probe.close()
    except OSError as exc:
        raise SweepError(
            f"sweep store {str(store)!r} is not a writable directory ({exc.strerror or exc}); "
            "pass --store with a directory you can write"
        ) from None
    return store


def _check_count(name: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise SweepError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


@contextmanager
def _quiet_dask() -> Iterator[None]:
    """Silence distributed's loggers (start-up and shutdown noise) for a while."""
    loggers = [logging.getLogger(n) for n in ("distributed", "tornado", "asyncio")]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels):
            lg.setLevel(level)


def _first_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())[:160]
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


class _Cluster:
    """A Dask client on an existing scheduler or on a fresh LocalCluster.

    Whatever happens during start-up (a failing or killed worker, Ctrl-C), the
    partly started cluster is closed before the error propagates, and removed from
    distributed's registry so its exit handler has nothing left to close (it would
    print a traceback for a worker interrupted mid-start).
    """

    def __init__(self, scheduler: str | None, workers: int,
                 error: type[SymformError] = SweepError) -> None:
        from dask.distributed import Client, LocalCluster
        from distributed.deploy.spec import SpecCluster

        self.cluster = None
        self.client = None
        if scheduler is not None:
            try:
                with _quiet_dask():
                    self.client = Client(scheduler, timeout=CONNECT_TIMEOUT)
            except Exception as exc:  # noqa: BLE001 - any failure to connect means "unreachable"
                # (refused, timed out, malformed address, or something that is not a
                # Dask scheduler answering with garbage)
                raise error(
                    f"cannot reach the Dask scheduler at {scheduler!r} within "
                    f"{CONNECT_TIMEOUT:g} s ({type(exc).__name__}); start one "
                    "('dask scheduler') or drop --scheduler to use a local cluster"
                ) from None
            return
        before = set(SpecCluster._instances)
        try:
            with _quiet_dask():
                self.cluster = LocalCluster(n_workers=workers, **LOCAL_CLUSTER_OPTIONS)
                self.client = Client(self.cluster, timeout=START_TIMEOUT)
        except BaseException as exc:
            self.close()
            for cluster in set(SpecCluster._instances) - before:
                _close_quietly(cluster)
                SpecCluster._instances.discard(cluster)
            if isinstance(exc, Exception):
                raise error(
                    f"the local Dask cluster of {workers} workers failed to start "
                    f"({_first_line(exc)}); retry, use fewer --workers, or --workers 0 to "
                    "run in this process"
                ) from None
            raise

    @property
    def workers(self) -> int:
        """Workers currently known to the scheduler (at least 1)."""
        try:
            return max(1, len(self.client.scheduler_info().get("workers", {})))
        except Exception:  # noqa: BLE001 - only sizes the submission window
            return 1

    def close(self) -> None:
        """Close client and cluster, quietly, even after a failed start or an interrupt."""
        from distributed.deploy.spec import SpecCluster

        if self.client is not None:
            _close_quietly(self.client)
            self.client = None
        if self.cluster is not None:
            _close_quietly(self.cluster)
            SpecCluster._instances.discard(self.cluster)
            self.cluster = None


def _close_quietly(thing: Any) -> None:
    with _quiet_dask():
        try:
            thing.close(timeout=10)
        except BaseException:  # noqa: BLE001 - cleanup after a failure: never mask it
            pass


def _stats(values: list[float]) -> dict[str, Any]:
    if not values:
        return {"count": 0, "mean": None, "median": None, "p90": None, "max": None,
                "min": None}
    a = np.asarray(values, dtype=float)
    return {"count": int(a.size), "mean": rounded(a.mean()), "median": rounded(np.median(a)),
            "p90": rounded(np.percentile(a, 90)), "max": rounded(a.max()),
            "min": rounded(a.min())}


@dataclass(frozen=True, eq=False)
class SweepResult:
    """Outcome of a sweep: every run's summary (sorted by key) and statistics."""

    runs: int
    store: Path
    results: list[dict[str, Any]]
    resumed: int
    wall_time: float
    invalid_records: tuple[dict[str, str], ...] = ()
    notes: tuple[str, ...] = ()

    @property
    def completed(self) -> int:
        return sum(r.get("status") != "error" for r in self.results)

    @property
    def converged(self) -> int:
        return sum(bool(r.get("converged")) for r in self.results)

    @property
    def failed(self) -> int:
        return sum(r.get("status") == "error" for r in self.results)

    @property
    def convergence_rate(self) -> float:
        return self.converged / self.runs if self.runs else 0.0

    def _values(self, key: str) -> list[float]:
        return [r[key] for r in self.results if r.get(key) is not None]

    def to_dict(self) -> dict[str, Any]:
        """Contract keys ``runs``, ``completed``, ``converged``, ``store`` plus statistics."""
        return {
            "runs": self.runs,
            "completed": self.completed,
            "converged": self.converged,
            "store": str(self.store),
            "failed": self.failed,
            "resumed": self.resumed,
            "convergence_rate": rounded(self.convergence_rate),
            "settling_time": _stats([r["settling_time"] for r in self.results
                                     if r.get("converged") and r.get("settling_time")
                                     is not None]),
            "peak_formation_error": _stats(self._values("peak_formation_error")),
            "errors": sorted({r["error"] for r in self.results if r.get("error")}),
            "invalid_records": len(self.invalid_records),
            "invalid_files": [dict(r) for r in self.invalid_records],
            "notes": list(self.notes),
        }

    def format_table(self) -> str:
        d = self.to_dict()
        st, pk = d["settling_time"], d["peak_formation_error"]

        def fmt(v):
            return format_number(v, 3)

        lines = [
            f"sweep: {self.runs} runs, {self.completed} completed "
            f"({self.resumed} from the store), {self.converged} converged "
            f"({100 * self.convergence_rate:.1f} %), store {self.store}",
            f"{'statistic':<26}{'mean':>9}{'median':>9}{'p90':>9}{'max':>9}",
            f"{'settling time (s)':<26}{fmt(st['mean']):>9}{fmt(st['median']):>9}"
            f"{fmt(st['p90']):>9}{fmt(st['max']):>9}",
            f"{'peak formation error (m)':<26}{fmt(pk['mean']):>9}{fmt(pk['median']):>9}"
            f"{fmt(pk['p90']):>9}{fmt(pk['max']):>9}",
        ]
        lines += [f"error: {e}" for e in d["errors"]]
        if self.invalid_records:
            lines.append(f"{len(self.invalid_records)} invalid store record(s) re-run, the "
                         "files kept aside:")
            lines += [f"  {r['path']} -> {r['kept_as']} ({r['reason']})"
                      for r in self.invalid_records]
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)

    def plot(self, stem: str | Path) -> list[Path]:
        """Histograms of settling time and peak formation error (PNG and SVG)."""
        import matplotlib.pyplot as plt

        from symform.sim.plotting import check_plot_stem, save, style

        check_plot_stem(stem)
        with style():
            fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
            settle = [r["settling_time"] for r in self.results
                      if r.get("converged") and r.get("settling_time") is not None]
            axes[0].hist(settle, bins=20, color="tab:blue")
            axes[0].set_xlabel("settling time (s)")
            axes[0].set_ylabel("runs")
            axes[1].hist(self._values("peak_formation_error"), bins=20, color="tab:orange")
            axes[1].set_xlabel("peak |formation error| (m)")
            fig.suptitle(f"{self.runs} runs, {100 * self.convergence_rate:.0f} % converged")
        return save(fig, stem)


def run_sweep(
    runs: int = 20,
    scheduler: str | None = None,
    store: str | Path = Path("sweep-results"),
    workers: int = 2,
    seed: int = 0,
    progress: bool = False,
    *,
    parameters: Iterable[RunParams] | None = None,
) -> SweepResult:
    """Run a Monte Carlo sweep on Dask, resuming from ``store``.

    Parameters
    ----------
    runs : int
        Number of runs, ``0 <= runs <=`` :data:`MAX_RUNS` and within the memory budget
        (:data:`RUN_BYTES` per run); ignored when ``parameters`` is given.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:8786``), reached within
        :data:`CONNECT_TIMEOUT` s; default: a ``LocalCluster`` of ``workers``
        processes with one thread each, without a dashboard.
    workers : int
        LocalCluster size, capped at the CPU count (the cap is recorded in
        ``notes``); ``0`` runs serially in this process without Dask (no cluster
        start-up: for small sweeps, reports and tests). Same store, same results,
        byte for byte.
    store : path
        Directory of per-run JSON files (created if needed). Every record is checked
        against its schema when read; an invalid one is re-run and its file kept
        aside as ``<key>.json.invalid-<n>`` (listed in ``invalid_records``).
    seed : int
        Seed from which the runs' parameters are drawn (:func:`sweep_parameters`).
    progress : bool
        Show a progress bar (rich, on stderr).
    parameters : iterable of RunParams, optional
        Explicit runs (e.g. the region-of-attraction grid).

    Runs are generated lazily and submitted in a sliding window of
    :data:`WINDOW_PER_WORKER` tasks per worker, so neither the parameter list nor
    the scheduler's task graph grows with ``runs``.

    Raises
    ------
    SweepError
        Bad counts, an unwritable store, an unreachable scheduler, a cluster that
        fails to start.
    ResourceLimitError
        More runs than :data:`MAX_RUNS` or than the memory budget allows.
    """
    from symform.sim.simulate import check_seed

    workers = _check_count("workers", workers, 0)
    if scheduler is not None and not isinstance(scheduler, str):
        raise SweepError(f"scheduler must be an address such as 'tcp://host:8786', "
                         f"got {describe(scheduler)}")
    try:
        seed = check_seed(seed)
    except SimulationError as exc:
        raise SweepError(str(exc)) from None
    if parameters is None:
        total = _check_count("runs", runs, 0)
        _check_runs(total)
        source: Iterable[RunParams] = iter_sweep_parameters(total, seed)
    else:
        if isinstance(parameters, (str, bytes, dict)):
            raise SweepError("parameters must be a sequence of RunParams")
        total = len(parameters) if hasattr(parameters, "__len__") else None
        if total is not None:
            _check_runs(total)
        source = parameters
    notes: list[str] = []
    if scheduler is None and workers > 0:
        workers, note = cap_workers(workers)
        if note:
            notes.append(note)
            if progress:
                print(f"note: {note}", file=sys.stderr)
    store = _check_store(Path(store))
    start = time.perf_counter()
    done: dict[str, dict[str, Any]] = {}
    invalid: list[dict[str, str]] = []
    resumed: list[str] = []
    with progress_bar(progress, total=total, description="sweep") as bar:
        pending = _pending(source, store, done, resumed, invalid, bar.advance)
        _compute(pending, done, scheduler, workers, store, bar.advance)
    results = sorted(done.values(), key=lambda r: r["key"])
    return SweepResult(runs=len(results), store=store, results=results, resumed=len(resumed),
                       wall_time=time.perf_counter() - start, invalid_records=tuple(invalid),
                       notes=tuple(notes))


def _check_runs(count: int) -> None:
    check_count(count, MAX_RUNS, "the number of sweep runs",
                hint="split the study into several sweeps")
    check_memory(count * RUN_BYTES, f"the results of {count:,} sweep runs",
                 hint="use fewer --runs")


def _pending(source: Iterable[RunParams], store: Path, done: dict, resumed: list,
             invalid: list, advance) -> Iterator[RunParams]:
    """The runs of ``source`` still to compute.

    Valid stored runs go to ``done`` (their keys to ``resumed``) on the way; invalid
    records are kept aside and listed in ``invalid``.
    """
    seen: set[str] = set()
    for count, p in enumerate(source, start=1):
        if not isinstance(p, RunParams):
            raise SweepError(f"parameters must be RunParams, got {describe(p)}")
        if count > MAX_RUNS:
            _check_runs(count)
        key = p.key
        if key in seen:
            continue
        seen.add(key)
        record, problem = read_record(store, key)
        if record is not None:
            done[key] = record
            resumed.append(key)
            advance()
            continue
        if problem is not None:
            path = store / f"{key}.json"
            kept = keep_aside(path)
            invalid.append({"path": str(path), "kept_as": str(kept), "reason": problem})
        yield p


def _compute(pending: Iterator[RunParams], done: dict, scheduler, workers, store,
             advance) -> None:
    if scheduler is None and workers == 0:
        for p in pending:
            done[p.key] = run_one(p.to_dict(), str(store))
            advance()
        return
    first = next(pending, None)
    if first is None:  # everything resumed from the store: no cluster needed
        return
    from dask.distributed import as_completed

    cluster = _Cluster(scheduler, workers)
    try:
        client = cluster.client

        def submit(p: RunParams):
            return client.submit(run_one, p.to_dict(), str(store), key=f"symform-run-{p.key}",
                                 retries=3)

        window = WINDOW_PER_WORKER * (workers if scheduler is None else cluster.workers)
        queue = as_completed([submit(first)])
        for p in itertools.islice(pending, max(0, window - 1)):
            queue.add(submit(p))
        for future in queue:
            try:
                summary = future.result()
            except Exception as exc:  # noqa: BLE001 - a task that failed on every retry
                raise SweepError(f"a sweep run failed on the Dask cluster "
                                 f"({_first_line(exc)}); finished runs are kept in the store, "
                                 "re-run the sweep to resume") from None
            future.release()
            done[summary["key"]] = summary
            advance()
            nxt = next(pending, None)
            if nxt is not None:
                queue.add(submit(nxt))
    finally:
        cluster.close()
