"""C code for an embedded target: the vehicle model, its Jacobians, trim and control law.

:func:`generate_c` writes one CasADi-generated C file with its header (``PREFIX.c``,
``PREFIX.h``, ``PREFIX`` being the model name as a C identifier) and a ``README.md``
saying what each function computes, the argument order, the units and how to compile.
The functions use CasADi's calling convention (``PREFIX_rhs(arg, res, iw, w, mem)``,
with ``PREFIX_rhs_work`` giving the work sizes); matrices are stored column-major.

Sign convention of the control law: symform's ``mu = K zeta`` (the paper's Eq 28,
``K = -R^-1 B^T P``), the opposite sign of python-control's and MATLAB's ``u = -K x``.
``mu`` is the deviation of the inputs from the trim: apply ``u = u_trim + mu``.
"""

from __future__ import annotations

import os
import re
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from symform._checks import describe
from symform._files import check_output_dir, short_path
from symform.errors import CompilerError, InputTypeError
from symform.numeric.compiled import COMPILE_TIMEOUT, _run_compiler, find_compiler
from symform.numeric.units import input_unit, quantity, state_unit

__all__ = ["generate_c", "compile_c", "c_prefix"]

#: Flags of the shared library built by :func:`compile_c` (and quoted in the README).
CFLAGS = ("-shared", "-fPIC", "-O2")


def c_prefix(name: str) -> str:
    """The model name as a C identifier: ``paper-remus-3dof`` -> ``paper_remus_3dof``."""
    ident = re.sub(r"\W", "_", name, flags=re.ASCII).strip("_") or "model"
    return ident if not ident[0].isdigit() else f"v_{ident}"


def _model(model: Any):
    if isinstance(model, (str, os.PathLike)):
        import symform

        return symform.vehicle(model)
    if not (hasattr(model, "rhs") and hasattr(model, "trim") and hasattr(model, "states")):
        raise InputTypeError(f"generate_c: model must be a vehicle name, a vehicle TOML path "
                             f"or a vehicle model (symform.vehicle), got {describe(model)}")
    return model


def _laws(prefix: str, design: Any) -> list[tuple[ca.Function, list[str], list[str], str]]:
    """``mu = (K C) state`` of the leader and of each distinct follower design."""
    if not (hasattr(design, "leader_gain") and hasattr(design, "fleet")):
        raise InputTypeError(f"generate_c: design must be a Design (FleetSpec.design()), got "
                             f"{describe(design)}")
    fleet = design.fleet
    laws = []
    leader = fleet.leader
    laws.append((np.asarray(design.leader_gain) @ np.asarray(leader.C), list(leader.states),
                 list(leader.inputs), "leader"))
    seen: dict[tuple[int, int], int] = {}
    for block, K in zip(fleet.followers, design.follower_gains):
        key = (id(block), id(K))
        if key in seen:
            continue
        seen[key] = len(seen)
        laws.append((np.asarray(K) @ np.asarray(block.C),
                     list(block.states) + list(block.error_names), list(block.inputs),
                     "follower"))
    if len(seen) > 1:  # heterogeneous: number the distinct follower laws from 1
        laws = [laws[0]] + [(g, s, i, f"follower{k}") for k, (g, s, i, _) in
                            enumerate(laws[1:], start=1)]
    out = []
    for gain, states, inputs, role in laws:
        zeta = ca.SX.sym("zeta", gain.shape[1])
        fun = ca.Function(f"{prefix}_{role}_law", [zeta], [ca.DM(gain) @ zeta],
                          ["zeta"], ["mu"])
        out.append((fun, states, inputs, role))
    return out


def generate_c(model: Any, out_dir: str | os.PathLike, *, speed: float | None = None,
               dive_angle: float | None = 0.0, design: Any = None,
               compile: bool = False) -> list[Path]:
    """Write CasADi-generated C code of a vehicle model (and a control law) to ``out_dir``.

    Parameters
    ----------
    model : str, path or vehicle model
        A built-in name (``remus100``), a vehicle TOML or :func:`symform.vehicle`'s result.
    out_dir : str or path
        Directory to write into (created if missing).
    speed : float, optional
        Trim speed in m/s (default: the model's reference speed).
    dive_angle : float or None
        Flight-path angle of the trim in rad; ``None`` lets the solver choose a straight
        climb/dive (see the model's ``trim``).
    design : Design, optional
        A fleet design (``FleetSpec.design()``): adds ``PREFIX_leader_law`` and
        ``PREFIX_follower_law`` (``mu = K zeta``, around the design's trim).
    compile : bool
        Also build ``libPREFIX.so`` with the system C compiler (:func:`compile_c`).

    Returns
    -------
    list of Path
        The files written: ``PREFIX.c``, ``PREFIX.h``, ``README.md`` (and the library).

    Raises
    ------
    InputTypeError
        ``model`` or ``design`` is of the wrong type.
    SpecError
        ``out_dir`` cannot be written.
    TrimError
        No trim at the requested condition.
    CompilerError
        ``compile=True`` and there is no C compiler, or it fails.
    """
    model = _model(model)
    out = check_output_dir(out_dir, what="codegen output directory")
    if compile and find_compiler() is None:
        raise _no_compiler()
    trim = model.trim(speed=speed, dive_angle=dive_angle)
    prefix = c_prefix(model.name)
    nx, nu = len(model.states), len(model.inputs)
    sym = ca.SX if model.rhs.is_a("SXFunction") else ca.MX
    x, u = sym.sym("x", nx), sym.sym("u", nu)
    x_dot = model.rhs(x, u)
    functions = [
        ca.Function(f"{prefix}_rhs", [x, u], [x_dot], ["x", "u"], ["x_dot"]),
        ca.Function(f"{prefix}_jacobians", [x, u],
                    [ca.densify(ca.jacobian(x_dot, x)), ca.densify(ca.jacobian(x_dot, u))],
                    ["x", "u"], ["A", "B"]),
        ca.Function(f"{prefix}_trim", [], [ca.SX(ca.DM(trim.x)), ca.SX(ca.DM(trim.u))],
                    [], ["x_trim", "u_trim"]),
    ]
    laws = _laws(prefix, design) if design is not None else []
    functions += [law for law, *_ in laws]

    try:
        out.mkdir(parents=True, exist_ok=True)
        generator = ca.CodeGenerator(f"{prefix}.c", {"with_header": True})
        for fun in functions:
            generator.add(fun)
        generator.generate(f"{out}{os.sep}")
        readme = out / "README.md"
        readme.write_text(_readme(model, trim, prefix, laws), encoding="utf-8")
    except OSError as exc:
        raise CompilerError(f"codegen: cannot write into {short_path(out)}: "
                            f"{exc.strerror or exc}") from None
    files = [out / f"{prefix}.c", out / f"{prefix}.h", readme]
    if compile:
        files.append(compile_c(files[0]))
    return files


def _no_compiler() -> CompilerError:
    cc = os.environ.get("CC")
    where = f"$CC={cc!r} is not an executable" if cc else "no cc, gcc or clang on the PATH"
    return CompilerError(f"no C compiler found ({where}); install one or set CC to its path")


def compile_c(source: str | os.PathLike, library: str | os.PathLike | None = None) -> Path:
    """Compile generated C into a shared library (``cc -shared -fPIC -O2 ... -lm``).

    Parameters
    ----------
    source : path
        The ``.c`` file.
    library : path, optional
        The library to write (default: ``libSTEM.so`` beside ``source``).

    Raises
    ------
    CompilerError
        No C compiler (``$CC`` or ``cc``/``gcc``/``clang`` on the PATH), it fails or it
        takes longer than ``COMPILE_TIMEOUT`` seconds.
    """
    source = Path(source)
    library = Path(library) if library is not None else source.with_name(
        f"lib{source.stem}.so")
    compiler = find_compiler()
    if compiler is None:
        raise _no_compiler()
    command = [compiler, *CFLAGS, str(source), "-o", str(library), "-lm"]
    try:
        _run_compiler(command)
    except subprocess.CalledProcessError as exc:
        first = (exc.stderr or b"").decode(errors="replace").strip().splitlines()[:1]
        raise CompilerError(f"{Path(compiler).name} failed on {short_path(source)}"
                            f"{': ' + first[0][:200] if first else ''}") from None
    except subprocess.TimeoutExpired:
        raise CompilerError(f"{Path(compiler).name} took longer than {COMPILE_TIMEOUT:g} s "
                            f"on {short_path(source)}") from None
    except OSError as exc:
        raise CompilerError(f"cannot run the C compiler {compiler}: "
                            f"{exc.strerror or exc}") from None
    return library


def _names(names: Sequence[str], unit) -> str:
    return ", ".join(f"{n} [{unit(n)}]" if unit(n) else n for n in names)


def _readme(model, trim, prefix: str, laws) -> str:
    nx, nu = len(model.states), len(model.inputs)
    x_trim = ", ".join(f"{n} = {quantity(float(v), state_unit(n))}"
                       for n, v in zip(model.states, trim.x))
    u_trim = ", ".join(f"{n} = {quantity(float(v), input_unit(n))}"
                       for n, v in zip(model.inputs, trim.u))
    lines = [
        f"# C code of the vehicle model `{model.name}` (generated by symform with CasADi)",
        "",
        f"Files: `{prefix}.c`, `{prefix}.h`. Every function uses CasADi's calling "
        f"convention: `int {prefix}_rhs(const casadi_real** arg, casadi_real** res, "
        f"casadi_int* iw, casadi_real* w, int mem)`; `{prefix}_rhs_work(&sz_arg, &sz_res, "
        "&sz_iw, &sz_w)` gives the work sizes. `casadi_real` is `double`. Matrices are dense "
        "and stored column-major.",
        "",
        f"States x ({nx}): {_names(model.states, state_unit)}.",
        f"Inputs u ({nu}): {_names(model.inputs, input_unit)}.",
        "",
        "| function | arguments | results |",
        "|---|---|---|",
        f"| `{prefix}_rhs` | x[{nx}], u[{nu}] | x_dot[{nx}] = f(x, u) |",
        f"| `{prefix}_jacobians` | x[{nx}], u[{nu}] | A[{nx}x{nx}] = df/dx, "
        f"B[{nx}x{nu}] = df/du |",
        f"| `{prefix}_trim` | (none) | x_trim[{nx}], u_trim[{nu}] |",
    ]
    for fun, states, inputs, _role in laws:
        lines.append(f"| `{fun.name()}` | zeta[{len(states)}] | mu[{len(inputs)}] = K zeta |")
    lines += [
        "",
        f"Trim (residual {trim.residual:.2g}): {x_trim}; {u_trim}.",
    ]
    if laws:
        lines += [
            "",
            "## Control law",
            "",
            "Sign convention: symform's `mu = K zeta` (the paper's Eq 28, K = -R^-1 B^T P), "
            "the opposite sign of python-control's and MATLAB's `u = -K x`. `zeta` is the "
            "deviation of the path-following state from the trim and `mu` that of the "
            "inputs: apply `u = u_trim + mu`.",
            "",
        ]
        for fun, states, inputs, _role in laws:
            lines.append(f"* `{fun.name()}`: zeta = ({', '.join(states)}), "
                         f"mu = ({', '.join(inputs)})")
    lines += [
        "",
        "## Build",
        "",
        "```sh",
        f"cc {' '.join(CFLAGS)} {prefix}.c -o lib{prefix}.so -lm",
        "```",
        "",
        "or compile `" + prefix + ".c` into the target's firmware and include `"
        + prefix + ".h`. From Python: `casadi.external('" + prefix + "_rhs', './lib"
        + prefix + ".so')`.",
        "",
    ]
    return "\n".join(lines)
