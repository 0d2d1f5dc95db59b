"""CLI conventions (issue 15): flags override the spec, defaults in --help, hints per door."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import symform
from symform import cli
from symform._progress import Progress
from symform.errors import TrimError
from symform.numeric.compiled import find_compiler


def run(capsys, *argv):
    code = cli.main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def run_json(capsys, *argv):
    code, out, err = run(capsys, *argv, "--json")
    assert code == 0, err
    return json.loads(out)


# ------------------------------------------------------------------ entry points
def test_version_and_python_m(capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"symform {symform.__version__}"
    done = subprocess.run([sys.executable, "-m", "symform", "--version"], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0 and done.stdout.strip() == f"symform {symform.__version__}"


COMMANDS = ["derive", "linearize", "codegen", "fleet", "fixed-modes", "design", "certify",
            "simulate", "sweep", "report"]


@pytest.mark.parametrize("command", COMMANDS)
def test_help_shows_every_default(command):
    """Each option either prints argparse's (default: X) or says its default in its help."""
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices[command]
    for action in sub._actions:
        if not action.option_strings or action.dest in ("help", "json", "max_memory"):
            continue
        text = cli._HelpFormatter("x")._get_help_string(action)
        if action.required or isinstance(action.default, bool):
            continue
        assert "default" in text, f"{command} {action.option_strings[0]}: {text!r}"
    page = sub.format_help()
    assert "--json" in page and "--max-memory" in page


# ------------------------------------------------------------------ fleet flags
FLEET_COMMANDS = ["fleet", "fixed-modes", "design", "certify", "simulate"]


@pytest.mark.parametrize("command", FLEET_COMMANDS)
def test_fleet_commands_take_model_and_speed(command):
    sub = next(a for a in cli.build_parser()._actions if a.dest == "command").choices[command]
    flags = {s for a in sub._actions for s in a.option_strings}
    assert {"--model", "--speed", "--spec", "--followers"} <= flags
    if command in ("design", "certify", "simulate"):
        assert {"--q-scale", "--r-scale", "--leader-speed-feedforward"} <= flags
    assert ("--solver" in flags) == (command == "certify")


def _spec_file(tmp_path, speed=1.5, followers=3):
    path = tmp_path / "fleet.toml"
    path.write_text(f"[fleet]\nfollowers = {followers}\n[vehicle]\nspeed = {speed}\n")
    return str(path)


def test_flags_override_the_spec_file(tmp_path):
    spec_path = _spec_file(tmp_path, speed=1.5, followers=3)
    args = cli.build_parser().parse_args(
        ["design", "--spec", spec_path, "--speed", "1.2", "--followers", "2",
         "--model", "paper-remus-3dof", "--leader-speed-feedforward"])
    spec = cli._fleet_spec(args)
    assert (spec.speed, spec.followers, spec.model) == (1.2, 2, "paper-remus-3dof")
    assert spec.leader_speed_feedforward is True
    plain = cli._fleet_spec(cli.build_parser().parse_args(["design", "--spec", spec_path]))
    assert (plain.speed, plain.followers, plain.leader_speed_feedforward) == (1.5, 3, False)


def test_speed_flag_changes_the_design(capsys):
    base = run_json(capsys, "design")
    slow = run_json(capsys, "design", "--speed", "1.2")
    assert not np.allclose(base["leader"]["K"], slow["leader"]["K"])


def test_q_and_r_scale(capsys, tmp_path):
    args = cli.build_parser().parse_args(["design", "--q-scale", "10", "--r-scale", "0.5"])
    spec = cli._fleet_spec(args)
    assert (spec.Q, spec.R) == (10.0, 0.5)
    with_matrix = tmp_path / "w.toml"
    with_matrix.write_text('[design]\nQ = [1, 1, 1, 1, 2]\nR = "identity"\n'
                           "[[followers]]\ncount = 2\nQ = [1, 1, 1, 1, 1, 3]\n")
    spec = cli._fleet_spec(cli.build_parser().parse_args(
        ["design", "--spec", str(with_matrix), "--q-scale", "2"]))
    assert spec.Q == [2, 2, 2, 2, 4] and spec.follower_specs[0]["Q"] == [2, 2, 2, 2, 2, 6]
    # Q scaled by c, R unchanged: K = -R^-1 B^T P changes; scaling both leaves K unchanged
    base = run_json(capsys, "design")
    both = run_json(capsys, "design", "--q-scale", "3", "--r-scale", "3")
    q_only = run_json(capsys, "design", "--q-scale", "3")
    np.testing.assert_allclose(both["leader"]["K"], base["leader"]["K"], atol=1e-6)
    assert not np.allclose(q_only["leader"]["K"], base["leader"]["K"])


@pytest.mark.parametrize("value", ["0", "-1", "nan", "x"])
def test_scale_must_be_positive(capsys, value):
    with pytest.raises(SystemExit) as info:
        cli.main(["design", "--q-scale", value])
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.startswith("error: ") and err.count("\n") == 1
    assert "--q-scale" in err


def test_certify_passes_the_solver(capsys, monkeypatch):
    import symform.certify as certify_module

    seen = {}
    real = certify_module.certify

    def spy(closed_loop, method="auto", **kwargs):
        seen.update(kwargs, method=method)
        return real(closed_loop, method="composite")

    monkeypatch.setattr(certify_module, "certify", spy)
    d = run_json(capsys, "certify", "--method", "monolithic", "--solver", "scs")
    assert seen["solver"] == "scs" and seen["method"] == "monolithic"
    assert d["certified"] is True
    with pytest.raises(SystemExit):
        cli.main(["certify", "--solver", "mosek"])
    assert "invalid choice" in capsys.readouterr().err


@pytest.mark.slow
def test_certify_with_scs(capsys):
    d = run_json(capsys, "certify", "--method", "monolithic", "--solver", "scs",
                 "--followers", "1")
    assert d["method"] == "monolithic" and "certified" in d


# ------------------------------------------------------------------ hints per door
def test_trim_hint_python_vs_cli(capsys):
    model = symform.vehicle("remus100")
    with pytest.raises(TrimError) as info:
        model.trim(speed=1.0)
    message = str(info.value)
    assert "dive_angle=None" in message and "--dive-angle" not in message
    assert "-0.237365 rad (-13.6 deg)" in message
    assert info.value.bounds == ({"name": "stern_plane", "side": "lower",
                                  "value": pytest.approx(-0.2373648), "unit": "rad"},)
    code, _, err = run(capsys, "linearize", "remus100", "--speed", "1.0")
    assert code == 2 and "--dive-angle free" in err and "dive_angle=None" not in err
    assert "rad (-13.6 deg)" in err


def test_no_dive_hint_when_thrust_is_the_limit(capsys):
    code, _, err = run(capsys, "linearize", "remus100", "--speed", "50")
    assert code == 2 and "thrust at its upper bound 10 N" in err
    assert "dive" not in err.split("failed:")[1]


# ------------------------------------------------------------------ codegen
def test_codegen_json_files(capsys, tmp_path):
    d = run_json(capsys, "codegen", "paper-remus-3dof", "--out", str(tmp_path / "c"),
                 "--speed", "1.5", "--spec", _spec_file(tmp_path))
    names = sorted(p.rsplit("/", 1)[-1] for p in d["files"])
    assert names == ["README.md", "paper_remus_3dof.c", "paper_remus_3dof.h"]
    assert "paper_remus_3dof_follower_law" in (tmp_path / "c" / "paper_remus_3dof.h").read_text()


def test_codegen_needs_out(capsys):
    with pytest.raises(SystemExit):
        cli.main(["codegen", "remus100"])
    assert "--out" in capsys.readouterr().err


def test_codegen_without_compiler(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent")
    monkeypatch.setenv("PATH", "")
    code, out, err = run(capsys, "codegen", "paper-remus-3dof", "--out", str(tmp_path / "c"),
                         "--compile")
    assert code == 2 and out == "" and err.count("\n") == 1
    assert err.startswith("error: no C compiler found") and "CC" in err


@pytest.mark.skipif(find_compiler() is None, reason="no C compiler")
def test_codegen_compile(capsys, tmp_path):
    d = run_json(capsys, "codegen", "paper-remus-3dof", "--out", str(tmp_path), "--compile")
    assert any(f.endswith("libpaper_remus_3dof.so") for f in d["files"])


# ------------------------------------------------------------------ progress
class _Recorder(Progress):
    def __init__(self):
        super().__init__()
        self.calls: list[tuple] = []

    def advance(self, n: float = 1) -> None:
        self.calls.append(("advance", n))

    def update(self, completed=None, *, description=None, total=None) -> None:
        self.calls.append(("update", description))


def test_derivations_advance_the_bar_per_script(tmp_path):
    from symform.report.derivations import run_derivations

    bar = _Recorder()
    run_derivations(tmp_path, only=["kinematics"], progress=bar)
    assert bar.calls == [("update", "derive kinematics"), ("advance", 1)]


def test_progress_is_quiet_under_json_and_without_a_terminal():
    args = cli.build_parser().parse_args(["derive", "--json"])
    assert cli._progress(args) is False
    args = cli.build_parser().parse_args(["derive"])
    assert cli._progress(args) is sys.stderr.isatty()


def test_dive_hint_dropped_where_the_flag_does_not_exist():
    error = TrimError("trim failed; widen the bounds, or use dive_angle=None",
                      hint_python=", or use dive_angle=None", hint_cli=", or use --dive-angle free")
    wrapped = SymformErrorWrapper("fleet: " + str(error))
    wrapped.__cause__ = error
    fleet_args = cli.build_parser().parse_args(["design"])
    assert cli._cli_text(wrapped, fleet_args) == "fleet: trim failed; widen the bounds"
    lin_args = cli.build_parser().parse_args(["linearize", "remus100"])
    assert cli._cli_text(wrapped, lin_args).endswith("or use --dive-angle free")


class SymformErrorWrapper(symform.SymformError):
    pass
