"""The ``symform`` command line: parse, call the public API, print.

Every command takes ``--json`` and then prints exactly one JSON object (sorted
keys, complex numbers as ``[re, im]``). Without ``--json`` it prints a readable
table. Any :class:`symform.SymformError` is printed as ``error: <message>`` on
one line and the exit status is 2; no traceback.

The handlers below stay thin on purpose: each builds its inputs from the
arguments, calls one API function and returns an object with ``to_dict()`` and
``format_table()``.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from symform._jsonutil import dumps
from symform.errors import SymformError

__all__ = ["main", "build_parser"]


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


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


def _angle_or_free(text: str) -> float | None:
    if text.strip().lower() == "free":
        return None
    return _float(text)


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def _fleet_spec(args: argparse.Namespace):
    """The fleet spec from ``--spec`` with the command-line overrides applied."""
    from symform.fleet.spec import FleetSpec

    return FleetSpec.from_cli(
        spec_path=getattr(args, "spec", None),
        followers=getattr(args, "followers", None),
        measure_distance=False if getattr(args, "no_distance", False) else None,
        topology=getattr(args, "topology", None),
    )


def _progress(args: argparse.Namespace) -> bool:
    return not args.json and sys.stderr.isatty()


# --------------------------------------------------------------------------- handlers
def _cmd_derive(args: argparse.Namespace):
    from symform.report.derivations import run_derivations
    from symform.report.pdf import compile_pdfs, latex_engine

    if args.pdf:
        latex_engine()  # no LaTeX: fail before the derivations run
    files = run_derivations(args.out)
    return _Files(files + (compile_pdfs(files) if args.pdf else []), "derivation reports written:")


def _cmd_linearize(args: argparse.Namespace):
    import symform

    model = symform.vehicle(args.model)
    trim = model.trim(speed=args.speed, yaw_rate=args.yaw_rate, dive_angle=args.dive_angle)
    return model.linearize(trim)


def _cmd_fleet(args: argparse.Namespace):
    return _fleet_spec(args).fleet()


def _cmd_fixed_modes(args: argparse.Namespace):
    from symform.fleet import fixed_modes

    return fixed_modes(_fleet_spec(args).fleet(), method=args.method)


def _cmd_design(args: argparse.Namespace):
    return _fleet_spec(args).design()


def _cmd_certify(args: argparse.Namespace):
    from symform.certify import certify_spec

    return certify_spec(_fleet_spec(args), method=args.method, progress=_progress(args))


def _cmd_simulate(args: argparse.Namespace):
    from symform.sim import simulate_spec

    result = simulate_spec(
        _fleet_spec(args),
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
        result.plot(args.plot)
    return result


def _cmd_sweep(args: argparse.Namespace):
    from symform.sim import run_sweep

    result = run_sweep(
        runs=args.runs,
        scheduler=args.scheduler,
        store=args.store,
        workers=args.workers,
        seed=args.seed,
        progress=_progress(args),
    )
    if args.plot:
        result.plot(args.plot)
    return result


def _cmd_report(args: argparse.Namespace):
    from symform.report import build_report

    return _Files(build_report(args.out, progress=_progress(args)), "report written:")


# --------------------------------------------------------------------------- parser
class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line, like every other error."""

    def error(self, message: str) -> None:  # type: ignore[override]
        print(f"error: {self.prog}: {message} (see '{self.prog} --help')", file=sys.stderr)
        raise SystemExit(2)


def _add_fleet_options(p: argparse.ArgumentParser, *, distance: bool = True,
                       topology: bool = True) -> None:
    p.add_argument("--followers", type=_int, default=None,
                   help="number of followers (default: the spec's, else 2)")
    if distance:
        p.add_argument("--no-distance", action="store_true",
                       help="followers do not measure the distance to the leader (C_i2 = 0)")
    if topology:
        p.add_argument("--topology", choices=["star", "chain"], default=None,
                       help="who each follower regulates its distance to")
    p.add_argument("--spec", type=Path, default=None, help="fleet spec TOML file")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``symform`` command."""
    parser = _Parser(
        prog="symform",
        description="Derive, linearize, analyse, certify and simulate vehicle formations.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND",
                                parser_class=_Parser)

    def command(name: str, handler: Callable, help_text: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.add_argument("--json", action="store_true", help="print one JSON object")
        p.set_defaults(handler=handler)
        return p

    p = command("derive", _cmd_derive, "write the derivation reports (Markdown + LaTeX)")
    p.add_argument("--out", type=Path, default=Path("reports/derivations"))
    p.add_argument("--pdf", action="store_true", help="also compile each .tex to PDF (LaTeX)")

    p = command("linearize", _cmd_linearize, "trim a vehicle and linearize it there")
    p.add_argument("model", help="built-in vehicle name or path to a vehicle TOML")
    p.add_argument("--speed", type=_float, default=1.5, help="trim speed u in m/s")
    p.add_argument("--yaw-rate", type=_float, default=0.0, help="trim yaw rate in rad/s")
    p.add_argument("--dive-angle", type=_angle_or_free, default=0.0,
                   help="flight-path angle in rad (positive dives), or 'free' for the straight "
                        "trim closest to level")

    p = command("fleet", _cmd_fleet, "assemble the n-vehicle leader-follower system (Eq 14)")
    _add_fleet_options(p)

    p = command("fixed-modes", _cmd_fixed_modes, "fixed modes of the fleet (Eq 18)")
    _add_fleet_options(p)
    p.add_argument("--method", choices=["auto", "structured", "rank", "random"], default="auto")

    p = command("design", _cmd_design, "decentralized LQR design (Eq 28 ff.)")
    _add_fleet_options(p)

    p = command("certify", _cmd_certify, "LMI stability certificate of the designed fleet")
    _add_fleet_options(p)
    p.add_argument("--method", choices=["auto", "monolithic", "composite", "robust"],
                   default="auto")

    p = command("simulate", _cmd_simulate, "nonlinear fleet simulation (paper Figs 2 and 3)")
    _add_fleet_options(p)
    p.add_argument("--seed", type=_int, default=0)
    p.add_argument("--duration", type=_float, default=600.0, help="simulated time in s")
    p.add_argument("--dt", type=_float, default=0.05, help="integration step in s")
    p.add_argument("--comm-loss-at", type=_float, default=None,
                   help="time in s at which the followers lose the leader's broadcast")
    p.add_argument("--method", choices=["auto", "rk4", "rk4-numpy", "cvodes", "scipy", "dopri5"],
                   default="auto",
                   help="integrator: rk4 variants step with --dt, the others are adaptive")
    p.add_argument("--rtol", type=_float, default=1e-6, help="relative tolerance (adaptive)")
    p.add_argument("--atol", type=_float, default=1e-8, help="absolute tolerance (adaptive)")
    p.add_argument("--plot", type=Path, default=None,
                   help="write Fig 2 and Fig 3 (PNG and SVG) with this path stem")

    p = command("sweep", _cmd_sweep, "Monte Carlo sweep of simulations on Dask")
    p.add_argument("--runs", type=_int, default=20)
    p.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler")
    p.add_argument("--store", type=Path, default=Path("sweep-results"))
    p.add_argument("--workers", type=_int, default=2, help="LocalCluster workers")
    p.add_argument("--seed", type=_int, default=0)
    p.add_argument("--plot", type=Path, default=None,
                   help="write the settling-time and peak-error histograms with this stem")

    p = command("report", _cmd_report, "reproduce the paper end to end as one report")
    p.add_argument("--out", type=Path, default=Path("reports"))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``symform`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        result = args.handler(args)
        text = dumps(result) if args.json else result.format_table()
    except SymformError as exc:
        message = " ".join(str(exc).split())
        print(f"error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    try:
        print(text)
        sys.stdout.flush()
    except BrokenPipeError:
        # The reader (e.g. `| head`) went away; that is not an error of ours.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

