"""The command line's contract for bad input.

Whatever the input, ``symform`` ends with exit status 0, 2 (exactly one non-empty
``error: ...`` line on stderr, no traceback) or 130 (interrupted), in bounded time.
Most cases run ``cli.main`` in-process; the ones that need real stdout/stderr
semantics (``/dev/full``, FIFOs, ``python -m symform``) or that could block run a
subprocess with a timeout.
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest

from symform import cli
from symform.errors import SpecError

REPO = Path(__file__).resolve().parents[2]
HUGE = "99999999999999999999999"
TIMEOUT = 60


def run(capsys, *argv: str) -> tuple[int, str, str]:
    """``cli.main(argv)`` in-process: (exit status, stdout, stderr)."""
    try:
        code = cli.main(list(argv))
    except SystemExit as exc:  # argparse usage errors, --help, --version
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def run_process(*argv: str, stdout=subprocess.PIPE, timeout: float = TIMEOUT):
    """``python -m symform argv`` in a subprocess with a timeout."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run([sys.executable, "-m", "symform", *argv], stdout=stdout,
                          stderr=subprocess.PIPE, text=True, timeout=timeout, env=env,
                          cwd=REPO)


def assert_one_error(code: int, err: str, *, contains: str | None = None) -> str:
    """Exit 2 and exactly one non-empty ``error:`` line on stderr, no traceback."""
    assert code == 2, err
    assert "Traceback" not in err, err
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert err.startswith("error: ") and err[len("error: "):].strip(), err
    if contains is not None:
        assert contains in err, err
    return err


def bad(capsys, *argv: str, contains: str | None = None, seconds: float = 30.0) -> str:
    start = time.perf_counter()
    code, _, err = run(capsys, *argv)
    assert time.perf_counter() - start < seconds
    return assert_one_error(code, err, contains=contains)


# --------------------------------------------------------------------------- arguments
@pytest.mark.parametrize("command", ["fleet", "fixed-modes", "design", "certify", "simulate"])
def test_huge_followers(capsys, command):
    bad(capsys, command, "--followers", HUGE)


@pytest.mark.parametrize("argv", [
    ("linearize", "paper-remus-3dof", "--speed", "nan"),
    ("linearize", "paper-remus-3dof", "--yaw-rate=-inf"),
    ("linearize", "paper-remus-3dof", "--dive-angle", "NaN"),
    ("simulate", "--duration", "inf"),
    ("simulate", "--dt", "nan"),
    ("simulate", "--comm-loss-at", "nan"),
    ("simulate", "--rtol", "inf"),
])
def test_nan_and_inf_are_refused_by_the_parser(capsys, argv):
    bad(capsys, *argv, contains="expected a finite number", seconds=2.0)


@pytest.mark.parametrize("argv, word", [
    (("sweep", "--runs", "0"), "--runs"),
    (("sweep", "--runs", "-3"), "--runs"),
    (("sweep", "--workers", "-1"), "--workers"),
])
def test_counts_out_of_range(capsys, argv, word):
    bad(capsys, *argv, contains=word, seconds=2.0)


@pytest.mark.parametrize("option", ["--spec", "--plot"])
def test_empty_path_is_refused(capsys, option):
    command = "simulate"
    bad(capsys, command, option, "", contains="empty", seconds=2.0)


@pytest.mark.parametrize("argv, word", [
    (("certify", "--envelope-proof", "interval"), "--method robust"),
    (("certify", "--method", "composite", "--envelope-proof", "hull"), "--method robust"),
    (("certify", "--method", "robust", "--envelope-proof", "exact"), "invalid choice"),
])
def test_envelope_proof_needs_the_robust_method(capsys, argv, word):
    bad(capsys, *argv, contains=word, seconds=10.0)


def test_comm_loss_after_the_run(capsys):
    bad(capsys, "simulate", "--comm-loss-at", "1e9", "--duration", "5", contains="comm")


def test_rtol_above_one(capsys):
    bad(capsys, "simulate", "--rtol", "10", "--duration", "5", "--method", "cvodes")


# --------------------------------------------------------------------------- memory budget
def test_max_memory_bogus(capsys):
    bad(capsys, "fleet", "--max-memory", "bogus", contains="512M", seconds=2.0)


@pytest.mark.parametrize("position", ["before", "after"])
def test_max_memory_is_applied(capsys, monkeypatch, position):
    from symform import limits

    seen = []
    monkeypatch.setattr(cli, "_cmd_fleet", lambda args: seen.append(limits.max_memory())
                        or cli._Files([], "none"))
    argv = ["--max-memory", "3M", "fleet"] if position == "before" else \
        ["fleet", "--max-memory", "3M"]
    code, _, err = run(capsys, *argv)
    assert code == 0, err
    assert seen == [3 * 1024**2]
    assert limits._override is None  # restored after the command


def test_bad_memory_environment(capsys, monkeypatch):
    monkeypatch.setenv("SYMFORM_MAX_MEMORY", "lots")
    bad(capsys, "fleet", contains="SYMFORM_MAX_MEMORY", seconds=5.0)


def test_max_memory_1k_refuses_a_small_command(capsys):
    bad(capsys, "fleet", "--max-memory", "1K", contains="memory limit")


# --------------------------------------------------------------------------- input files
def test_spec_with_int64_max_followers(capsys, tmp_path):
    spec = tmp_path / "big.toml"
    spec.write_text("[fleet]\nfollowers = 9223372036854775807\n")
    bad(capsys, "fleet", "--spec", str(spec))


def test_binary_spec(capsys, tmp_path):
    spec = tmp_path / "bin.toml"
    spec.write_bytes(b"\x00\xff\xfe\x89PNG\r\n\x1a\n" * 10)
    bad(capsys, "fleet", "--spec", str(spec), contains=str(spec))


def test_deeply_nested_spec(capsys, tmp_path):
    spec = tmp_path / "deep.toml"
    spec.write_text("x = " + "[" * 5000 + "\n")
    bad(capsys, "fleet", "--spec", str(spec))


def test_spec_model_path_does_not_leak_file_content(capsys, tmp_path):
    spec = tmp_path / "passwd.toml"
    spec.write_text('[vehicle]\nmodel = "../../../../../../../../etc/passwd"\n')
    err = bad(capsys, "fleet", "--spec", str(spec))
    assert "root:" not in err


def test_long_model_name(capsys):
    bad(capsys, "linearize", "x" * 5000)


# --------------------------------------------------------------------------- output paths
@pytest.mark.parametrize("command", ["simulate", "sweep"])
def test_plot_parent_is_a_file(capsys, tmp_path, command):
    blocker = tmp_path / "afile"
    blocker.write_text("")
    argv = ["--store", str(tmp_path / "store")] if command == "sweep" else []
    bad(capsys, command, *argv, "--plot", str(blocker / "fig"), contains="not a directory",
        seconds=10.0)


@pytest.mark.parametrize("command", ["simulate", "sweep"])
def test_plot_onto_a_directory(capsys, tmp_path, command):
    argv = ["--store", str(tmp_path / "store")] if command == "sweep" else []
    bad(capsys, command, *argv, "--plot", str(tmp_path), contains="is a directory",
        seconds=10.0)


def test_plot_file_is_a_directory(capsys, tmp_path):
    (tmp_path / "fig-trajectories.svg").mkdir()
    bad(capsys, "simulate", "--plot", str(tmp_path / "fig"), contains="is a directory",
        seconds=10.0)


def test_sweep_store_is_a_file(capsys, tmp_path, monkeypatch):
    import symform.sim

    monkeypatch.setattr(symform.sim, "run_sweep", lambda **kw: pytest.fail("work started"))
    store = tmp_path / "store"
    store.write_text("")
    bad(capsys, "sweep", "--store", str(store), contains="not a directory", seconds=10.0)


@pytest.mark.parametrize("command", ["derive", "report"])
def test_out_is_a_file(capsys, tmp_path, command):
    out = tmp_path / "out"
    out.write_text("")
    bad(capsys, command, "--out", str(out / "sub"), contains="not a directory", seconds=5.0)


def test_sweep_workers_capped_with_a_note(capsys, tmp_path, monkeypatch):
    import symform.sim

    calls = []

    class Result:
        def to_dict(self):
            return {"runs": 1}

    def fake_run_sweep(**kwargs):
        calls.append(kwargs["workers"])
        return Result()

    monkeypatch.setattr(symform.sim, "run_sweep", fake_run_sweep)
    code, out, err = run(capsys, "sweep", "--workers", "1000", "--runs", "1", "--store",
                         str(tmp_path / "s"), "--json")
    assert code == 0, err
    assert calls and calls[0] <= os.cpu_count()
    assert err.startswith("note: --workers 1000 capped") and err.count("\n") == 1
    assert json.loads(out) == {"runs": 1}


# --------------------------------------------------------------------------- output, warnings
def _fake_fleet(monkeypatch, body):
    monkeypatch.setattr(cli, "_cmd_fleet", body)


def test_stdout_write_error_is_one_line(capsys, monkeypatch):
    class Full:
        def write(self, text):
            raise OSError(28, "No space left on device")

        def flush(self):
            raise OSError(28, "No space left on device")

    _fake_fleet(monkeypatch, lambda args: cli._Files(["a"], "files:"))
    monkeypatch.setattr(sys, "stdout", Full())
    code, _, err = run(capsys, "fleet")
    assert_one_error(code, err, contains="No space left on device")


def test_broken_pipe_is_quiet(capsys, monkeypatch):
    class Gone:
        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            pass

    _fake_fleet(monkeypatch, lambda args: cli._Files(["a"], "files:"))
    monkeypatch.setattr(sys, "stdout", Gone())
    code, _, err = run(capsys, "fleet")
    assert code == 0 and err == ""


def test_foreign_warnings_do_not_reach_stderr(capsys, monkeypatch):
    def noisy(args):
        warnings.warn("a foreign library speaks", UserWarning, stacklevel=1)
        return cli._Files(["a"], "files:")

    _fake_fleet(monkeypatch, noisy)
    code, out, err = run(capsys, "fleet")
    assert code == 0 and err == "" and "a" in out


def test_warnings_are_appended_to_a_failure(capsys, monkeypatch):
    def noisy_failure(args):
        warnings.warn("solver is unhappy", RuntimeWarning, stacklevel=1)
        raise SpecError("the spec is wrong; fix it")

    _fake_fleet(monkeypatch, noisy_failure)
    code, _, err = run(capsys, "fleet")
    assert_one_error(code, err, contains="the spec is wrong; fix it")
    assert "RuntimeWarning: solver is unhappy" in err


def test_library_loggers_are_quiet(capsys, monkeypatch, caplog):
    def chatty(args):
        logging.getLogger("distributed.nanny").warning("worker restarted")
        return cli._Files([], "files:")

    _fake_fleet(monkeypatch, chatty)
    # distributed sets its own logger levels when imported (e.g. by an earlier sweep test
    # in this process): the CLI must restore whatever level it found.
    before = logging.getLogger("distributed").level
    with caplog.at_level(logging.WARNING):
        code, _, err = run(capsys, "fleet")
    assert code == 0 and err == ""
    assert not [r for r in caplog.records if r.name.startswith("distributed")]
    assert logging.getLogger("distributed").level == before  # restored


def test_keyboard_interrupt(capsys, monkeypatch):
    def interrupted(args):
        raise KeyboardInterrupt

    _fake_fleet(monkeypatch, interrupted)
    code, out, err = run(capsys, "fleet")
    assert code == 130 and out == "" and err == "error: interrupted\n"


def test_memory_error_is_one_line(capsys, monkeypatch):
    def huge(args):
        raise MemoryError

    _fake_fleet(monkeypatch, huge)
    code, _, err = run(capsys, "fleet")
    assert_one_error(code, err, contains="--max-memory")


def test_bugs_keep_their_traceback(monkeypatch):
    def bug(args):
        raise ZeroDivisionError("a bug")

    _fake_fleet(monkeypatch, bug)
    with pytest.raises(ZeroDivisionError):
        cli.main(["fleet"])


def test_version(capsys):
    import symform

    code, out, err = run(capsys, "--version")
    assert code == 0 and out == f"symform {symform.__version__}\n" and err == ""


def test_help_shows_defaults(capsys):
    code, out, _ = run(capsys, "simulate", "--help")
    assert code == 0
    text = " ".join(out.split())
    for phrase in ("--max-memory SIZE", "SYMFORM_MAX_MEMORY", "(default: 600.0)",
                   "initial conditions (default: 0)",
                   "(default: 0.05)", "(default: never)", "(default: auto)"):
        assert phrase in text, phrase


# --------------------------------------------------------------------------- subprocesses
def test_python_dash_m_and_dev_full():
    assert run_process("--version").stdout == f"symform {_version()}\n"
    with open("/dev/full", "w") as full:
        proc = run_process("fleet", "--json", stdout=full)
    assert_one_error(proc.returncode, proc.stderr, contains="No space left on device")


def _version() -> str:
    import symform

    return symform.__version__


@pytest.mark.parametrize("option", ["model", "spec"])
def test_fifo_does_not_block(tmp_path, option):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    argv = ["linearize", str(fifo)] if option == "model" else ["fleet", "--spec", str(fifo)]
    proc = run_process(*argv, timeout=30)
    assert_one_error(proc.returncode, proc.stderr, contains="FIFO")


@pytest.mark.slow
@pytest.mark.parametrize("argv", [
    ("fleet", "--followers", "1000000000"),
    ("linearize", "/dev/zero"),
    ("simulate", "--dt", "1e-12", "--duration", "1"),
    ("simulate", "--duration", "1e12"),
    ("certify", "--followers", "40", "--method", "monolithic"),
    ("sweep", "--runs", "1000000000", "--workers", "0"),
    ("linearize", "remus100", "--speed", "0"),
    ("linearize", "remus100", "--speed", "1e300"),
], ids=lambda a: " ".join(a))
def test_refused_in_bounded_time(argv, tmp_path):
    extra = ["--store", str(tmp_path / "store")] if argv[0] == "sweep" else []
    start = time.perf_counter()
    proc = run_process(*argv, *extra)
    assert time.perf_counter() - start < TIMEOUT
    assert_one_error(proc.returncode, proc.stderr)


@pytest.mark.slow
def test_spec_follower_count_of_a_billion(tmp_path):
    spec = tmp_path / "count.toml"
    spec.write_text('[[followers]]\nmodel = "paper-remus-3dof"\ncount = 1000000000\n')
    proc = run_process("fleet", "--spec", str(spec))
    assert_one_error(proc.returncode, proc.stderr)


@pytest.mark.slow
def test_certify_json_to_dev_full():
    with open("/dev/full", "w") as full:
        proc = run_process("certify", "--json", stdout=full)
    assert_one_error(proc.returncode, proc.stderr, contains="No space left on device")


# --------------------------------------------------------------------------- issue 15 flags
@pytest.mark.parametrize("command", ["fleet", "fixed-modes", "design", "certify", "simulate",
                                     "codegen paper-remus-3dof --out x"])
@pytest.mark.parametrize("value", ["nan", "inf"])
def test_speed_nan_and_inf(capsys, command, value):
    bad(capsys, *command.split(), "--speed", value, contains="expected a finite number",
        seconds=2.0)


@pytest.mark.parametrize("command", ["fleet", "design"])
def test_unknown_model_flag(capsys, command):
    bad(capsys, command, "--model", "no-such-vehicle", contains="no-such-vehicle", seconds=10.0)


def test_empty_model_flag(capsys):
    bad(capsys, "design", "--model", "", contains="empty", seconds=2.0)


def test_negative_speed_names_the_command_line(capsys):
    err = bad(capsys, "design", "--speed", "-1", seconds=10.0)
    assert "command line" in err or "--speed" in err


@pytest.mark.parametrize("flag", ["--q-scale", "--r-scale"])
@pytest.mark.parametrize("value", ["0", "-2", "inf", "1e400", "abc"])
def test_weight_scales(capsys, flag, value):
    bad(capsys, "design", flag, value, contains=flag, seconds=2.0)


def test_huge_weight_scale_is_refused_by_the_spec(capsys):
    err = bad(capsys, "design", "--q-scale", "1e300", contains="--q-scale 1e+300", seconds=10.0)
    assert "[design] Q" in err


def test_codegen_out_is_a_file(capsys, tmp_path):
    out = tmp_path / "out"
    out.write_text("")
    bad(capsys, "codegen", "paper-remus-3dof", "--out", str(out / "sub"),
        contains="not a directory", seconds=5.0)


def test_codegen_infeasible_trim_advises_the_flag(capsys, tmp_path):
    err = bad(capsys, "codegen", "remus100", "--speed", "1.0", "--out", str(tmp_path),
              seconds=20.0)
    assert "--dive-angle free" in err and "dive_angle=None" not in err
    assert not list(tmp_path.iterdir())  # nothing written


# ------------------------------------------------------------------ simulate --save
@pytest.mark.parametrize("name, match", [
    ("run.txt", "--save: .* must end in .npz or .csv"),
    ("no-such-dir/run.npz", "--save: the directory .* does not exist"),
])
def test_simulate_save_is_checked_before_the_simulation(capsys, tmp_path, monkeypatch, name,
                                                        match):
    import symform.sim

    def never(*args, **kwargs):  # pragma: no cover - the check must come first
        raise AssertionError("the simulation ran before --save was checked")

    monkeypatch.setattr(symform.sim, "simulate_spec", never)
    code, out, err = run(capsys, "simulate", "--save", str(tmp_path / name))
    assert code == 2 and not out
    assert len(err.strip().splitlines()) == 1
    import re
    assert re.search(match, err)
