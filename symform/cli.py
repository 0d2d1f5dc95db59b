"""The ``symform`` command line: parse, call the public API, print.

Every command takes ``--json`` and then prints exactly one JSON object (sorted
keys, complex numbers as ``[re, im]``). Without ``--json`` it prints a readable
table. Every command also takes ``--max-memory SIZE`` (``512M``, ``2G``; default
``$SYMFORM_MAX_MEMORY``, else half the physical memory): work whose planned
allocation exceeds it is refused before it starts (:mod:`symform.limits`).

Exit status and messages
------------------------
0
    Success; the result is on stdout, nothing is on stderr (except notes such as
    a capped ``--workers``, each on its own ``note:`` line).
2
    Error: bad arguments, bad input files, a refused resource budget, a failed
    solve or an output that cannot be written. Exactly one line,
    ``error: <message>``, is printed on stderr, naming the problem and what to
    change; there is no traceback. Python warnings raised by the libraries
    underneath (CasADi, SciPy, cvxpy, Dask) never reach stderr: they are recorded
    and, if the command fails, summarised at the end of the error line.
130
    Interrupted (Ctrl-C): ``error: interrupted``. The layers below clean up on
    the way out (the sweep closes its Dask cluster in a ``finally``, files are
    written atomically), so nothing is left running and no traceback follows.

Any other exception is a bug in symform and keeps its traceback on purpose.

The handlers below stay thin on purpose: each builds its inputs from the
arguments, calls one API function and returns an object with ``to_dict()`` and
``format_table()``.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import sys
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from symform import __version__
from symform._files import check_output_dir, check_output_path, short_path
from symform._jsonutil import dumps
from symform.errors import SpecError, SymformError, TrimError
from symform.limits import MEMORY_ENV, format_size, max_memory, memory_limit, parse_size

__all__ = ["main", "build_parser"]

#: Loggers of the libraries underneath whose chatter (Dask start-up and shutdown
#: messages, solver notices) is silenced below ERROR while a command runs.
_FOREIGN_LOGGERS = ("distributed", "dask", "tornado", "asyncio", "bokeh", "cvxpy",
                    "matplotlib", "numexpr")
#: Environment for worker processes started during a command (Dask LocalCluster):
#: their warnings and logs would otherwise reach our stderr.
_CHILD_ENV = {"PYTHONWARNINGS": "ignore", "DASK_LOGGING__DISTRIBUTED": "error"}
#: The files ``sweep --plot STEM`` writes (``simulate``'s come from ``sim.plotting``).
_SWEEP_PLOTS = (".png", ".svg")
#: The LMI solver of ``certify`` unless ``--solver`` says otherwise.
_DEFAULT_SOLVER = "clarabel"


# --------------------------------------------------------------------------- helpers
class _Files:
    """Result of a command that writes files."""

    def __init__(self, files: Sequence[str | Path], title: str) -> None:
        self.files = sorted(str(f) for f in files)
        self.title = title

    def to_dict(self) -> dict[str, Any]:
        return {"files": self.files}

    def format_table(self) -> str:
        return "\n".join([self.title, *(f"  {f}" for f in self.files)])


def _short(text: str) -> str:
    return text if len(text) <= 40 else f"{text[:37]}..."


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {_short(text)!r}") from None


def _int_at_least(minimum: int, what: str) -> Callable[[str], int]:
    def parse(text: str) -> int:
        value = _int(text)
        if value < minimum:
            raise argparse.ArgumentTypeError(
                f"{what} must be an integer >= {minimum}, got {_short(text)!r}")
        return value

    parse.__name__ = "integer"  # argparse names the type in some messages
    return parse


def _float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {_short(text)!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {_short(text)!r}")
    return value


def _angle_or_free(text: str) -> float | None:
    if text.strip().lower() == "free":
        return None
    return _float(text)


def _text(text: str) -> str:
    """A file name or model name: never empty, never with a NUL byte."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a name or path, got an empty string")
    if "\0" in text:
        raise argparse.ArgumentTypeError("a path cannot contain a NUL character")
    return text


def _path(text: str) -> Path:
    return Path(_text(text))


def _size(text: str) -> int:
    try:
        return parse_size(text, what="the size")
    except SpecError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _positive(text: str) -> float:
    value = _float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {_short(text)!r}")
    return value


def _scaled(weight: Any, factor: float) -> Any:
    """A ``[design]`` Q/R value (``"identity"``, number, diagonal, matrix, or per role)
    multiplied by ``factor``."""
    if isinstance(weight, str):  # "identity" (the spec has checked the name)
        return factor
    if isinstance(weight, dict):
        return {role: _scaled(w, factor) for role, w in weight.items()}
    import numpy as np

    return (np.asarray(weight, dtype=float) * factor).tolist()


def _fleet_spec(args: argparse.Namespace):
    """The fleet spec from ``--spec`` with the command-line overrides applied."""
    from symform.fleet.spec import FleetSpec

    spec = FleetSpec.from_cli(
        spec_path=getattr(args, "spec", None),
        followers=getattr(args, "followers", None),
        measure_distance=False if getattr(args, "no_distance", False) else None,
        topology=getattr(args, "topology", None),
        model=getattr(args, "model", None),
        speed=getattr(args, "speed", None),
        leader_speed_feedforward=True if getattr(args, "leader_speed_feedforward", False)
        else None,
    )
    q_scale, r_scale = getattr(args, "q_scale", 1.0), getattr(args, "r_scale", 1.0)
    if q_scale == 1.0 and r_scale == 1.0:
        return spec
    scale = {"Q": q_scale, "R": r_scale}
    followers = tuple({k: _scaled(v, scale[k]) if k in scale else v for k, v in entry.items()}
                      for entry in spec.follower_specs)
    try:
        return spec.with_overrides(Q=_scaled(spec.Q, q_scale), R=_scaled(spec.R, r_scale),
                                   follower_specs=followers)
    except SpecError as exc:  # name the flags, not the generic "override:"
        flags = f"--q-scale {q_scale:g} --r-scale {r_scale:g}: "
        raise type(exc)(str(exc).replace("override: ", flags, 1)) from None


def _progress(args: argparse.Namespace) -> bool:
    return not args.json and sys.stderr.isatty()


def _check_plot_stem(stem: Path | None, suffixes: Sequence[str]) -> None:
    """Refuse a ``--plot STEM`` that cannot be written, before the work starts."""
    if stem is None:
        return
    if stem.is_dir() or not stem.name:
        raise SpecError(f"--plot: {short_path(stem)} is a directory; give a file stem, "
                        f"e.g. {short_path(stem / 'fig')}")
    # The plot writer creates missing directories; an existing one must be writable.
    check_output_dir(stem.parent, what="--plot")
    if stem.parent.is_dir():
        for suffix in suffixes:
            check_output_path(stem.with_name(stem.name + suffix), what="--plot")


def _write_plots(result: Any, stem: Path) -> None:
    try:
        result.plot(stem)
    except OSError as exc:
        raise SpecError(f"--plot: cannot write the figures at {short_path(stem)}: "
                        f"{exc.strerror or exc}") from None


# --------------------------------------------------------------------------- handlers
def _cmd_derive(args: argparse.Namespace):
    from symform.report.derivations import run_derivations
    from symform.report.pdf import compile_pdfs, latex_engine

    check_output_dir(args.out, what="--out")
    if args.pdf:
        latex_engine()  # no LaTeX: fail before the derivations run
    files = run_derivations(args.out, progress=_progress(args))
    return _Files(files + (compile_pdfs(files) if args.pdf else []), "derivation reports written:")


def _cmd_linearize(args: argparse.Namespace):
    import symform

    model = symform.vehicle(args.model)
    trim = model.trim(speed=args.speed, yaw_rate=args.yaw_rate, dive_angle=args.dive_angle)
    return model.linearize(trim)


def _cmd_codegen(args: argparse.Namespace):
    from symform.numeric.codegen import generate_c

    check_output_dir(args.out, what="--out")
    design, speed = None, args.speed
    if args.spec is not None:
        from symform.fleet.spec import FleetSpec

        spec = FleetSpec.from_cli(spec_path=args.spec, model=args.model, speed=args.speed)
        design, speed = spec.design(), spec.speed
    files = generate_c(args.model, args.out, speed=speed, dive_angle=args.dive_angle,
                       design=design, compile=args.compile)
    return _Files(files, "C code written:")


def _cmd_fleet(args: argparse.Namespace):
    return _fleet_spec(args).fleet()


def _cmd_fixed_modes(args: argparse.Namespace):
    from symform.fleet import fixed_modes

    return fixed_modes(_fleet_spec(args).fleet(), method=args.method)


def _cmd_design(args: argparse.Namespace):
    return _fleet_spec(args).design()


def _cmd_certify(args: argparse.Namespace):
    from symform.certify import certify_spec

    options = {}
    if args.envelope_proof is not None:
        if args.method != "robust":
            raise SpecError(f"--envelope-proof applies to --method robust, not {args.method}")
        options["envelope_proof"] = args.envelope_proof
    return certify_spec(_fleet_spec(args), method=args.method, progress=_progress(args),
                        solver=args.solver, **options)


def _cmd_simulate(args: argparse.Namespace):
    from symform.sim import simulate_spec

    spec = _fleet_spec(args)
    if _structured(args, spec):
        return _simulate_structured(args, spec)
    if args.plot is not None:
        from symform.sim.plotting import FORMATS, PLOT_SUFFIXES

        # Planar and 6DOF runs name their figures differently: check every name.
        names = sorted({suffix for kind in ("simulation", "simulation-6dof")
                        for suffix in PLOT_SUFFIXES[kind]})
        _check_plot_stem(args.plot, [f"{n}.{ext}" for n in names for ext in FORMATS])
    save = _check_save_file(args.save)
    result = simulate_spec(
        spec,
        seed=args.seed,
        duration=args.duration,
        comm_loss_at=args.comm_loss_at,
        dt=args.dt,
        method=args.method,
        rtol=args.rtol,
        atol=args.atol,
        progress=_progress(args),
    )
    if args.plot:
        _write_plots(result, args.plot)
    if save is not None:
        result.save(save)
    return result


def _structured(args: argparse.Namespace, spec) -> bool:
    """The structured (chunked) simulation: asked for, a sampled link, or a large fleet."""
    from symform.sim.structured import STRUCTURED_FROM

    return (args.workers is not None or args.scheduler is not None
            or (args.save is not None and _is_save_dir(args.save))
            or args.comm_rate is not None or spec.followers >= STRUCTURED_FROM)


def _simulate_structured(args: argparse.Namespace, spec):
    from symform.errors import SimulationError
    from symform.limits import cap_workers
    from symform.sim.broadcast import BroadcastLink
    from symform.sim.structured import simulate_spec_structured

    if args.plot:
        raise SimulationError("--plot needs the stacked simulation's trajectories; drop "
                              "--workers/--scheduler/--save/--comm-rate (and use fewer "
                              "followers) or plot the chunks written by --save")
    if args.method not in ("auto", "scipy"):
        raise SimulationError(f"the structured simulation integrates with RK45 (--method "
                              f"scipy), not {args.method!r}; drop --method or drop --workers")
    if args.save is not None:
        if not _is_save_dir(args.save):
            raise SpecError(f"--save: the structured simulation writes a directory of chunks, "
                            f"not the file {short_path(args.save)}; give --save DIR (a name "
                            "without a suffix)")
        check_output_dir(args.save, what="--save")
    link = BroadcastLink(rate=args.comm_rate, delay=args.comm_delay,
                         packet_loss=args.packet_loss, seed=args.seed)
    workers = 0 if args.workers is None else args.workers
    workers, note = cap_workers(workers, remote=args.scheduler is not None)
    if note:
        _say(f"note: {note}")
    return simulate_spec_structured(
        spec, seed=args.seed, duration=args.duration, comm_loss_at=args.comm_loss_at,
        link=link, workers=workers, scheduler=args.scheduler, save=args.save,
        rtol=args.rtol, atol=args.atol, progress=_progress(args))


def _check_save_file(path: Path | None) -> Path | None:
    """``simulate --save FILE.npz|FILE.csv``: checked before the simulation runs."""
    if path is None:
        return None
    if path.suffix.lower() not in (".npz", ".csv"):
        # Only files are handled here; a directory of chunks (structured simulation) is not.
        raise SpecError(f"--save: {short_path(path)} must end in .npz or .csv (the format)")
    check_output_path(path, what="--save")
    return path


def _is_save_dir(path: Path) -> bool:
    """``--save DIR`` (structured chunks: an existing directory or a name without a suffix)
    rather than ``--save FILE.npz|FILE.csv`` (the stacked time series)."""
    return path.is_dir() or not path.suffix


def _cmd_sweep(args: argparse.Namespace):
    from symform.limits import cap_workers
    from symform.sim import run_sweep

    _check_plot_stem(args.plot, _SWEEP_PLOTS)
    check_output_dir(args.store, what="--store")
    workers, note = cap_workers(args.workers, remote=args.scheduler is not None)
    if note:
        _say(f"note: {note}")
    result = run_sweep(
        runs=args.runs,
        scheduler=args.scheduler,
        store=args.store,
        workers=workers,
        seed=args.seed,
        progress=_progress(args),
    )
    if args.plot:
        _write_plots(result, args.plot)
    return result


def _cmd_report(args: argparse.Namespace):
    from symform.report import build_report

    check_output_dir(args.out, what="--out")
    return _Files(build_report(args.out, progress=_progress(args)), "report written:")


# --------------------------------------------------------------------------- parser
class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line, like every other error."""

    def error(self, message: str) -> None:  # type: ignore[override]
        message = " ".join(message.split())
        _say(f"error: {self.prog}: {message} (see '{self.prog} --help')")
        raise SystemExit(2)


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows ``(default: X)`` for every option with a real default.

    Options whose default is ``None`` or a flag's ``False`` say their default in
    their own help text instead of printing ``(default: None)``.
    """

    def _get_help_string(self, action: argparse.Action) -> str:
        if action.default is None or action.default is False or "(default" in (action.help or ""):
            return action.help or ""
        return super()._get_help_string(action)


def _memory_help() -> str:
    try:
        current = f"; now {format_size(max_memory())}"
    except SymformError:
        current = ""
    return (f"memory budget, e.g. 512M or 2G: work planned to need more is refused before it "
            f"starts (default: ${MEMORY_ENV} if set, else half the physical memory{current})")


def _add_fleet_options(p: argparse.ArgumentParser, *, distance: bool = True,
                       topology: bool = True, design: bool = False) -> None:
    """The fleet spec's options; each given one overrides the ``--spec`` file's value."""
    p.add_argument("--model", type=_text, default=None, metavar="NAME|FILE",
                   help="vehicle of the fleet: a built-in name (paper-remus-3dof, "
                        "remus100-3dof, remus100) or a vehicle TOML "
                        "(default: the spec's, else paper-remus-3dof)")
    p.add_argument("--speed", type=_float, default=None, metavar="U",
                   help="trim speed in m/s (default: the spec's, else 1.5)")
    p.add_argument("--followers", type=_int, default=None,
                   help="number of followers (default: the spec's, else 2)")
    if distance:
        p.add_argument("--no-distance", action="store_true",
                       help="followers do not measure the distance to the leader (C_i2 = 0)")
    if topology:
        p.add_argument("--topology", choices=["star", "chain"], default=None,
                       help="who each follower regulates its distance to "
                            "(default: the spec's, else star)")
    if design:
        p.add_argument("--q-scale", type=_positive, default=1.0, metavar="S",
                       help="multiply the spec's LQR state weights Q (every vehicle's) by S")
        p.add_argument("--r-scale", type=_positive, default=1.0, metavar="S",
                       help="multiply the spec's LQR input weights R (every vehicle's) by S")
        p.add_argument("--leader-speed-feedforward", action="store_true",
                       help="followers also use the leader's speed, as part of the designed "
                            "and certified closed loop (default: the spec's, else off)")
    p.add_argument("--spec", type=_path, default=None,
                   help="fleet spec TOML file; the options above override its values "
                        "(default: the paper's fleet)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``symform`` command."""
    memory_help = _memory_help()
    parser = _Parser(
        prog="symform",
        description="Derive, linearize, analyse, certify and simulate vehicle formations.",
        epilog="Every command takes --json and --max-memory SIZE; see 'symform COMMAND "
               "--help'. Exit status: 0 ok, 2 error (one 'error:' line on stderr), "
               "130 interrupted.",
        formatter_class=_HelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"symform {__version__}")
    parser.add_argument("--max-memory", type=_size, default=None, metavar="SIZE",
                        help=memory_help)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND",
                                parser_class=_Parser)

    def command(name: str, handler: Callable, help_text: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_text, description=help_text,
                           formatter_class=_HelpFormatter)
        p.add_argument("--json", action="store_true", help="print one JSON object")
        # SUPPRESS: without the option here, a --max-memory before the command stays.
        p.add_argument("--max-memory", type=_size, default=argparse.SUPPRESS, metavar="SIZE",
                       help=memory_help)
        p.set_defaults(handler=handler)
        return p

    p = command("derive", _cmd_derive, "write the derivation reports (Markdown + LaTeX)")
    p.add_argument("--out", type=_path, default=Path("reports/derivations"),
                   help="output directory")
    p.add_argument("--pdf", action="store_true", help="also compile each .tex to PDF (LaTeX)")

    p = command("linearize", _cmd_linearize, "trim a vehicle and linearize it there")
    p.add_argument("model", type=_text, help="built-in vehicle name or path to a vehicle TOML")
    p.add_argument("--speed", type=_float, default=1.5, help="trim speed u in m/s")
    p.add_argument("--yaw-rate", type=_float, default=0.0, help="trim yaw rate in rad/s")
    p.add_argument("--dive-angle", type=_angle_or_free, default=0.0,
                   help="flight-path angle in rad (positive dives), or 'free' for the straight "
                        "trim closest to level")

    p = command("codegen", _cmd_codegen,
                "write CasADi-generated C of a vehicle: right-hand side, Jacobians, trim and "
                "(with --spec) the decentralized control law")
    p.add_argument("model", type=_text, help="built-in vehicle name or path to a vehicle TOML")
    p.add_argument("--speed", type=_float, default=None, metavar="U",
                   help="trim speed in m/s (default: the spec's, else the model's reference "
                        "speed)")
    p.add_argument("--dive-angle", type=_angle_or_free, default=0.0,
                   help="flight-path angle of the trim in rad, or 'free'")
    p.add_argument("--spec", type=_path, default=None,
                   help="fleet spec TOML whose design's control law (mu = K zeta) is added, "
                        "with MODEL and --speed overriding its [vehicle] (default: no law)")
    p.add_argument("--out", type=_path, required=True, metavar="DIR",
                   help="output directory (required)")
    p.add_argument("--compile", action="store_true",
                   help="also build libMODEL.so with the C compiler ($CC, else cc)")

    p = command("fleet", _cmd_fleet, "assemble the n-vehicle leader-follower system (Eq 14)")
    _add_fleet_options(p)

    p = command("fixed-modes", _cmd_fixed_modes, "fixed modes of the fleet (Eq 18)")
    _add_fleet_options(p)
    p.add_argument("--method", choices=["auto", "structured", "rank", "random"], default="auto",
                   help="fixed-mode test")

    p = command("design", _cmd_design, "decentralized LQR design (Eq 28 ff.)")
    _add_fleet_options(p, design=True)

    p = command("certify", _cmd_certify, "LMI stability certificate of the designed fleet")
    _add_fleet_options(p, design=True)
    p.add_argument("--method", choices=["auto", "monolithic", "composite", "robust", "region"],
                   default="auto", help="certificate")
    p.add_argument("--solver", choices=["clarabel", "scs"], default=_DEFAULT_SOLVER,
                   help="LMI solver (certify is the only command that solves LMIs; the "
                        "Riccati equations of design use SciPy)")
    p.add_argument("--envelope-proof", choices=["auto", "hull", "interval"], default=None,
                   help="--method robust: prove the speed envelope on the convex hull of "
                        "(s, s^2) (hull: closed loops polynomial in the speed), by interval "
                        "arithmetic on the grid's Lyapunov function (interval: any smooth "
                        "model), or the hull and else interval arithmetic (auto, the "
                        "default)")

    p = command("simulate", _cmd_simulate, "nonlinear fleet simulation (paper Figs 2 and 3)")
    _add_fleet_options(p, design=True)
    p.add_argument("--seed", type=_int, default=0,
                   help="seed of the initial conditions")
    p.add_argument("--duration", type=_float, default=600.0,
                   help="simulated time in s")
    p.add_argument("--dt", type=_float, default=0.05,
                   help="integration step in s")
    p.add_argument("--comm-loss-at", type=_float, default=None,
                   help="time in s at which the followers lose the leader's broadcast "
                        "(default: never)")
    p.add_argument("--method", choices=["auto", "rk4", "rk4-numpy", "cvodes", "scipy", "dopri5"],
                   default="auto",
                   help="integrator: rk4 variants step with --dt, the others are adaptive")
    p.add_argument("--rtol", type=_float, default=1e-6,
                   help="relative tolerance (adaptive)")
    p.add_argument("--atol", type=_float, default=1e-8,
                   help="absolute tolerance (adaptive)")
    p.add_argument("--plot", type=_path, default=None, metavar="STEM",
                   help="write Fig 2 and Fig 3 as STEM-trajectories.png/.svg and "
                        "STEM-formation-errors.png/.svg (default: no plots)")
    p.add_argument("--workers", type=_int_at_least(0, "--workers"), default=None,
                   help="structured simulation: followers in chunks on a LocalCluster of "
                        "this many workers (capped at the CPU count; 0: in this process); "
                        "default: stacked in this process below 2000 followers")
    p.add_argument("--scheduler", default=None,
                   help="structured simulation on an existing Dask scheduler (default: "
                        "none; a local cluster with --workers)")
    p.add_argument("--save", type=_path, default=None, metavar="FILE|DIR",
                   help="write the time series (columns t, u_0, v_0, ..., e_x_1, ...) to "
                        "FILE.npz or FILE.csv, by suffix; a DIR (no suffix) runs the "
                        "structured simulation and writes each chunk's trajectories "
                        "(DIR/chunk-NNNNN.npz, DIR/leader.npz) and the per-vehicle results "
                        "(DIR/vehicles.json) (default: not saved)")
    p.add_argument("--comm-rate", type=_float, default=None, metavar="HZ",
                   help="broadcast received at this rate, held in between (default: the "
                        "paper's continuous link)")
    p.add_argument("--comm-delay", type=_float, default=0.0, metavar="S",
                   help="delay of each broadcast packet in s (with --comm-rate)")
    p.add_argument("--packet-loss", type=_float, default=0.0, metavar="P",
                   help="probability in [0, 1) that a packet is lost (with --comm-rate)")

    p = command("sweep", _cmd_sweep, "Monte Carlo sweep of simulations on Dask")
    p.add_argument("--runs", type=_int_at_least(1, "--runs"), default=20,
                   help="number of simulation runs")
    p.add_argument("--scheduler", default=None,
                   help="address of an existing Dask scheduler (default: a local cluster)")
    p.add_argument("--store", type=_path, default=Path("sweep-results"),
                   help="directory of the per-run result files (resumable)")
    p.add_argument("--workers", type=_int_at_least(0, "--workers"), default=2,
                   help="LocalCluster worker processes, capped at the CPU count; 0 runs "
                        "serially in this process")
    p.add_argument("--seed", type=_int, default=0,
                   help="seed of the runs' parameters")
    p.add_argument("--plot", type=_path, default=None, metavar="STEM",
                   help="write the settling-time and peak-error histograms as STEM.png/.svg "
                        "(default: no plots)")

    p = command("report", _cmd_report, "reproduce the paper end to end as one report")
    p.add_argument("--out", type=_path, default=Path("reports"), help="output directory")
    return parser


# --------------------------------------------------------------------------- running
def _say(line: str) -> None:
    """Print one line on stderr; a closed or full stderr is not worth a traceback."""
    try:
        print(line, file=sys.stderr, flush=True)
    except (OSError, ValueError):
        pass


@contextmanager
def _foreign_output_quiet() -> Iterator[list[warnings.WarningMessage]]:
    """Record Python warnings instead of printing them; silence library loggers.

    Yields the list of recorded warnings. Loggers, the environment of child
    processes and the warning filters are restored on the way out.
    """
    saved_levels = {name: logging.getLogger(name).level for name in _FOREIGN_LOGGERS}
    saved_env = {key: os.environ.get(key) for key in _CHILD_ENV}
    try:
        for name in _FOREIGN_LOGGERS:
            logging.getLogger(name).setLevel(logging.ERROR)
        for key, value in _CHILD_ENV.items():
            os.environ.setdefault(key, value)
        with warnings.catch_warnings(record=True) as caught:
            yield caught
    finally:
        for name, level in saved_levels.items():
            logging.getLogger(name).setLevel(level)
        for key, value in saved_env.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _with_warnings(message: str, caught: Sequence[warnings.WarningMessage]) -> str:
    """The error message with the distinct recorded warnings appended (at most three)."""
    seen: list[str] = []
    for w in caught:
        text = " ".join(f"{w.category.__name__}: {w.message}".split())
        text = text if len(text) <= 160 else text[:157] + "..."
        if text not in seen:
            seen.append(text)
    if not seen:
        return message
    more = f" and {len(seen) - 3} more" if len(seen) > 3 else ""
    return f"{message} (warnings during the run: {'; '.join(seen[:3])}{more})"


def _cli_text(exc: BaseException, args: argparse.Namespace | None = None) -> str:
    """The error's message with Python advice (``dive_angle=None``) phrased as CLI flags.

    A wrapped :class:`~symform.errors.TrimError` (in ``__cause__``/``__context__``)
    contributes its hint as well, since the wrapper quotes its message. A command
    without ``--dive-angle`` (the fleet commands) drops that hint instead.
    """
    has_flag = args is None or hasattr(args, "dive_angle")
    text, seen = str(exc), set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, TrimError):
            text = exc.cli_message(text, hint=has_flag)
        exc = exc.__cause__ or exc.__context__
    return text


def _run(args: argparse.Namespace) -> str:
    """Run the command's handler under the memory budget; returns the text to print."""
    with memory_limit(args.max_memory):
        max_memory()  # a bad $SYMFORM_MAX_MEMORY is reported before any work
        result = args.handler(args)
        return dumps(result) if args.json else result.format_table()


def _print_stdout(text: str) -> int:
    try:
        print(text)
        sys.stdout.flush()
    except BrokenPipeError:
        # The reader (e.g. `| head`) went away; that is not an error of ours.
        _discard_stdout()
        return 0
    except OSError as exc:
        _discard_stdout()
        _say(f"error: cannot write the output: {exc.strerror or exc}")
        return 2
    return 0


def _discard_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush cannot fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass  # stdout is not a real file (e.g. captured in tests)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``symform`` console script; returns the exit status.

    Exit status 0 on success, 2 on any :class:`symform.SymformError` or usage
    error (one ``error:`` line on stderr), 130 when interrupted. Usage errors,
    ``--help`` and ``--version`` leave through ``SystemExit`` as with argparse.
    """
    try:
        args = build_parser().parse_args(argv)
        with _foreign_output_quiet() as caught:
            try:
                text = _run(args)
            except SymformError as exc:
                _say(f"error: {_with_warnings(' '.join(_cli_text(exc, args).split()), caught)}")
                return 2
            except MemoryError:
                _say("error: " + _with_warnings(
                    "out of memory; make the problem smaller or lower --max-memory so that "
                    "the work is refused before it starts", caught))
                return 2
    except KeyboardInterrupt:
        _say("error: interrupted")
        return 130
    return _print_stdout(text)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
