"""Bad vehicle names, paths and files: one-line ModelErrors, never a hang or a traceback."""

from __future__ import annotations

import os
import re
import signal
from pathlib import Path

import pytest

import symform
from symform.errors import InputTypeError, ModelError
from symform.vehicles import load
from symform.vehicles.loader import DATA_DIR, MAX_BASE_DEPTH, resolve_model_path

PAPER = (DATA_DIR / "paper-remus-3dof.toml").read_text()


@pytest.fixture(autouse=True)
def _private_cache_and_alarm(tmp_path, monkeypatch):
    """A private cache, and a SIGALRM so that a blocking read fails the test, not the run."""
    monkeypatch.setenv("SYMFORM_CACHE_DIR", str(tmp_path / "cache"))

    def blocked(signum, frame):
        raise AssertionError("the call blocked")

    previous = signal.signal(signal.SIGALRM, blocked)
    signal.alarm(20)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, previous)


def one_line(call, *fragments, error=ModelError) -> str:
    with pytest.raises(error) as info:
        call()
    message = str(info.value)
    assert "\n" not in message, message
    for fragment in fragments:
        assert fragment in message, message
    return message


def both(arg):
    """Both doors: ``symform.vehicle`` (fingerprint first) and ``vehicles.load``."""
    return [lambda: symform.vehicle(arg), lambda: symform.vehicle(arg, cache=False),
            lambda: load(arg)]


def reduction(name: str, base: str) -> str:
    return (f'[vehicle]\nname = "{name}"\nform = "horizontal-plane-reduction"\n'
            f'description = "x"\nbase = "{base}"\n')


def test_overlong_name():
    for call in both("r" * 5000):
        msg = one_line(call, "5000 characters")
        assert len(msg) < 400


def test_overlong_path_component(tmp_path):
    for call in both(str(tmp_path / ("a" * 300 + ".toml"))):
        one_line(call, "vehicle file")


@pytest.mark.parametrize("path", ["/dev/zero", "/etc/passwd", "/tmp"])
def test_non_toml_paths_are_refused(path):
    for call in both(path):
        one_line(call, "does not end in .toml")


def test_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    for call in both(fifo):
        one_line(call, "is a FIFO")


def test_directory_is_refused(tmp_path):
    (tmp_path / "dir.toml").mkdir()
    for call in both(tmp_path / "dir.toml"):
        one_line(call, "is a directory")


def test_binary_file_is_refused(tmp_path):
    path = tmp_path / "bin.toml"
    path.write_bytes(bytes(range(256)) * 4)
    for call in both(path):
        one_line(call, "not UTF-8")


def test_deep_nesting_is_a_model_error(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text("x = " + "[" * 5000)
    for call in both(path):
        one_line(call, "too deeply")


def test_foreign_content_is_never_echoed(tmp_path):
    path = tmp_path / "passwd.toml"
    path.write_text("root:x:0:0:root:/root:/bin/bash\n")
    for call in both(path):
        msg = one_line(call, "line 1", str(path))
        assert "root:x" not in msg and "/bin/bash" not in msg


def test_syntax_error_names_the_key_and_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(re.sub(r"value = -2.78", "value = -2.78.1", PAPER, count=1))
    msg = one_line(lambda: load(path), "A_vv", "line")
    assert "-2.78.1" not in msg  # the key, never the line's content


def test_base_is_itself(tmp_path):
    path = tmp_path / "a.toml"
    path.write_text(reduction("a", "a.toml"))
    for call in both(path):
        one_line(call, "cycle", "a.toml -> a.toml")


def test_base_cycle_of_two(tmp_path):
    (tmp_path / "a.toml").write_text(reduction("a", "b.toml"))
    (tmp_path / "b.toml").write_text(reduction("b", "a.toml"))
    for call in both(tmp_path / "a.toml"):
        one_line(call, "cycle", "a.toml -> b.toml -> a.toml")


def test_base_chain_depth_is_bounded(tmp_path):
    for i in range(MAX_BASE_DEPTH + 3):
        (tmp_path / f"c{i}.toml").write_text(reduction(f"c{i}", f"c{i + 1}.toml"))
    for call in both(tmp_path / "c0.toml"):
        one_line(call, f"deeper than {MAX_BASE_DEPTH}")


def test_base_must_be_a_toml_file(tmp_path):
    path = tmp_path / "a.toml"
    path.write_text(reduction("a", "/dev/zero"))
    one_line(lambda: load(path), "vehicle.base", "does not end in .toml")


def test_resolve_model_path():
    assert resolve_model_path("remus100") == DATA_DIR / "remus100.toml"
    assert resolve_model_path("v.toml", relative_to="/specs") == Path("/specs/v.toml")
    assert resolve_model_path("/abs/v.toml", relative_to="/specs") == Path("/abs/v.toml")
    one_line(lambda: resolve_model_path("models/v.json"), "does not end in .toml")
    one_line(lambda: resolve_model_path("nope"), "unknown vehicle 'nope'")
    one_line(lambda: resolve_model_path(""), "empty")
    one_line(lambda: resolve_model_path(3.5), "built-in name or a path", error=InputTypeError)


@pytest.mark.parametrize("value", ["1e300", "-1e300", "1e7"])
def test_coefficient_range(tmp_path, value):
    path = tmp_path / "v.toml"
    path.write_text(PAPER.replace("B_r_rudder = { value = -1.60",
                                  f"B_r_rudder = {{ value = {value}"))
    one_line(lambda: load(path), "coefficients.B_r_rudder.value", "out of range")


def test_coefficient_string_is_not_parsed(tmp_path):
    path = tmp_path / "v.toml"
    path.write_text(PAPER.replace("B_r_rudder = { value = -1.60",
                                  "B_r_rudder = { value = \"__import__('os').getpid()\""))
    one_line(lambda: load(path), "coefficients.B_r_rudder.value must be a number")


def test_positive_coefficient_must_not_be_tiny(tmp_path):
    path = tmp_path / "v.toml"
    path.write_text(re.sub(r"U_ref = \{ value = [0-9.]+", "U_ref = { value = 1e-300", PAPER,
                           count=1))
    one_line(lambda: load(path), "coefficients.U_ref.value", "too small")


def test_input_limit_range(tmp_path):
    path = tmp_path / "v.toml"
    path.write_text(re.sub(r"^max = 20.0", "max = 1e300", PAPER, count=1, flags=re.MULTILINE))
    one_line(lambda: load(path), "inputs.thrust.max", "out of range")


def test_vehicle_options_and_types():
    one_line(lambda: symform.vehicle("paper-remus-3dof", bogus=1), "bogus", "cache, native",
             error=InputTypeError)
    one_line(lambda: symform.vehicle(None), "built-in name or a path", error=InputTypeError)
