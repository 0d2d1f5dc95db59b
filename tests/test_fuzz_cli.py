"""Fuzzing the command line: generated argument lists never make ``symform`` crash.

Hypothesis draws a real command and options of the real parser with hostile values
(huge, negative, zero, NaN and infinite numbers, odd and unicode strings, empty
strings, files of random bytes). Every example must end with exit status 0 or 2,
on 2 with exactly one ``error:`` line on stderr, never with a traceback, and within
a wall-clock bound (enforced with a timer signal, so a hang fails instead of
blocking the run). The memory budget is always set low, so work that would be large
is refused instead of attempted.
"""

from __future__ import annotations

import argparse
import itertools
import os
import signal
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from symform import cli

#: Wall-clock bound of one example (s).
EXAMPLE_SECONDS = 20.0
#: Appended to every argument list (argparse keeps the last occurrence), so a generated
#: ``--max-memory`` can only exercise the parser, not lift the budget.
BUDGET = ["--max-memory", "256M"]
#: Options that name files or directories: generated values stay inside a temporary
#: folder so that nothing is written into the working tree.
PATH_OPTIONS = {"--spec", "--plot", "--store", "--out"}

CHEAP = ["fleet", "fixed-modes", "design", "linearize"]
EXPENSIVE = CHEAP + ["certify", "simulate"]


class ExampleTimeout(BaseException):
    """Raised by the timer signal; a BaseException so that no handler swallows it."""


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = cli.build_parser()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    raise AssertionError("the symform parser has no subcommands")


SUBPARSERS = _subparsers()


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


_counter = itertools.count()

numbers = st.one_of(
    st.sampled_from(["0", "-0", "-1", "1", "99999999999999999999999", "-99999999999999999999999",
                     "9223372036854775807", "1000000000", "nan", "-nan", "inf", "-inf",
                     "1e300", "-1e300", "1e-300", "1e-12", "0.0", "2", "0.5", "1e9", "0x10",
                     "1_000", " 3 ", "½", "٣"]),
    st.integers(min_value=-(10**30), max_value=10**30).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
)
# Real argv strings cannot hold NUL or lone surrogates (the OS passes bytes).
odd_text = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"),
                   max_size=30)


def _path_values(root: Path):
    def random_file(data: bytes) -> str:
        path = root / f"f{next(_counter)}.toml"
        path.write_bytes(data)
        return str(path)

    return st.one_of(
        st.binary(max_size=300).map(random_file),
        st.sampled_from(["", str(root), str(root / "missing" / "x"), str(root / "a" / ".."),
                         "/dev/null"]),
        odd_text.map(lambda t: str(root / t) if t.strip() and "/" not in t else t),
    )


def _value(action: argparse.Action, root: Path):
    """Half plausible values (so that the work starts), half hostile ones."""
    if action.option_strings and action.option_strings[-1] in PATH_OPTIONS:
        return _path_values(root)
    plausible = (st.sampled_from(list(action.choices)) if action.choices
                 else st.sampled_from(["1", "2", "3", "0.5", "1.5", "5"]))
    return st.one_of(plausible, st.one_of(numbers, odd_text, st.just("")))


@st.composite
def argument_lists(draw, commands: list[str], root: Path) -> list[str]:
    command = draw(st.sampled_from(commands))
    sub = SUBPARSERS[command]
    argv = [command]
    if command == "linearize":
        argv.append(draw(st.one_of(st.just("paper-remus-3dof"), st.just("paper-remus-3dof"),
                                   _path_values(root), odd_text)))
    optional = [a for a in sub._actions
                if a.option_strings and a.dest not in ("help", "max_memory")]
    chosen = draw(st.lists(st.sampled_from(optional), max_size=3, unique_by=lambda a: a.dest))
    for action in chosen:
        flag = draw(st.sampled_from(action.option_strings))
        if action.nargs == 0:
            argv.append(flag)
        else:
            argv += [flag, draw(_value(action, root))]
    if command == "simulate":
        # Keep runs short unless a generated duration says otherwise.
        argv = [argv[0], "--duration", "5", *argv[1:]]
    return argv + BUDGET


_running: list[list[str]] = [[]]


def _on_alarm(signum, frame):
    raise ExampleTimeout(f"symform {' '.join(_running[0])} took longer than {EXAMPLE_SECONDS} s")


def check(argv: list[str], capsys) -> None:
    capsys.readouterr()
    _running[0] = argv
    previous = signal.signal(signal.SIGALRM, _on_alarm)
    signal.setitimer(signal.ITIMER_REAL, EXAMPLE_SECONDS)
    start = time.perf_counter()
    try:
        try:
            code = cli.main(argv)
        except SystemExit as exc:
            code = exc.code
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    elapsed = time.perf_counter() - start
    err = capsys.readouterr().err
    assert elapsed < EXAMPLE_SECONDS, argv
    assert "Traceback" not in err, (argv, err)
    assert code in (0, 2), (argv, code, err)
    if code == 2:
        assert err.endswith("\n") and err.count("\n") == 1, (argv, err)
        assert err.startswith("error: ") and err[7:].strip(), (argv, err)
    else:
        assert all(line.startswith("note: ") for line in err.splitlines()), (argv, err)


#: The examples are fixed (reproducible CI); SYMFORM_FUZZ_RANDOM=1 draws new ones each run.
_DERANDOMIZE = os.environ.get("SYMFORM_FUZZ_RANDOM") != "1"
_FAST = settings(max_examples=30, deadline=None, database=None, derandomize=_DERANDOMIZE,
                 suppress_health_check=[HealthCheck.function_scoped_fixture,
                                        HealthCheck.too_slow])
_SLOW = settings(max_examples=150, deadline=None, database=None, derandomize=_DERANDOMIZE,
                 suppress_health_check=[HealthCheck.function_scoped_fixture,
                                        HealthCheck.too_slow])


@pytest.mark.parametrize("commands", [CHEAP])
def test_fuzz_cheap_commands(commands, fuzz_dir, capsys):
    @_FAST
    @given(argument_lists(commands, fuzz_dir))
    def run(argv):
        check(argv, capsys)

    run()


@pytest.mark.slow
@pytest.mark.parametrize("commands", [EXPENSIVE])
def test_fuzz_all_computing_commands(commands, fuzz_dir, capsys):
    @_SLOW
    @given(argument_lists(commands, fuzz_dir))
    def run(argv):
        check(argv, capsys)

    run()
