"""Runtime C compilation is optional and safe: no compiler, a failing or hanging one,
or ``SYMFORM_NATIVE=0`` all fall back to CasADi's virtual machine, quickly, leaving
nothing in the cache. These tests do not need a compiler (unlike test_native.py)."""

from __future__ import annotations

import os
import stat
import time

import numpy as np
import pytest

from symform.numeric import NumericModel
from symform.numeric import compiled as compiled_mod
from symform.numeric import model as model_mod


def _batch(model, n, seed=3):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-0.4, 0.4, (n, model.nx))
    X[:, 0] = rng.uniform(0.5, 2.3, n)
    return X, rng.uniform(-0.2, 0.2, (n, model.nu))


def _assert_vm_fallback(model, cache_dir):
    """A batch above the native threshold and a hot loop of single calls both work on
    the virtual machine and agree with it; no library or build directory is left."""
    X, U = _batch(model, model_mod.NATIVE_THRESHOLD + 3)
    auto = model.linearize_batch((X, U))  # "auto" would compile at this size
    vm = model.linearize_batch((X, U), backend="vm")
    np.testing.assert_array_equal(auto.A, vm.A)
    np.testing.assert_array_equal(auto.B, vm.B)
    t = model.trim(speed=1.5, yaw_rate=0.05)
    first = model.linearize(t)
    for _ in range(model_mod.NATIVE_HOT_CALLS + 1):
        lin = model.linearize(t)
    np.testing.assert_array_equal(lin.A, first.A)
    assert model.native("jacobian") is None and model.native("rhs") is None
    if cache_dir.exists():
        assert not list(cache_dir.glob("*.so"))
        assert not [p for p in cache_dir.iterdir() if p.name.startswith(".build-")]


@pytest.mark.parametrize("setup", ["empty PATH", "CC names no executable"])
def test_no_compiler(toy6_symbolic, monkeypatch, tmp_path, _tmp_cache, setup):
    """No compiler on the PATH, or ``$CC`` naming a compiler that does not exist (even
    with gcc on the PATH: ``$CC`` is honoured, not silently replaced): the VM is used."""
    if setup == "empty PATH":
        monkeypatch.delenv("CC", raising=False)
        monkeypatch.setenv("PATH", str(tmp_path / "empty-bin"))
    else:
        monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    assert compiled_mod.find_compiler() is None and compiled_mod.compiler_command() is None
    _assert_vm_fallback(NumericModel(toy6_symbolic), _tmp_cache)


def test_cc_with_arguments_is_run_with_them(toy6_symbolic, monkeypatch, tmp_path, _tmp_cache):
    """``CC="<compiler> <args>"`` (e.g. ``ccache gcc``) runs that command with those
    arguments (split like a shell, never evaluated); here it fails: VM fallback."""
    log = tmp_path / "args.txt"
    cc = _script(tmp_path, "wrapcc", f'echo "$@" > "{log}"; exit 1')
    monkeypatch.setenv("CC", f"{cc} --wrapped-flag")
    assert compiled_mod.compiler_command() == [str(cc), "--wrapped-flag"]
    _assert_vm_fallback(NumericModel(toy6_symbolic), _tmp_cache)
    assert log.read_text().startswith("--wrapped-flag ")


def _script(tmp_path, name, body):
    path = tmp_path / name
    path.write_text(f"#!/bin/sh\n{body}\n", encoding="utf-8")
    path.chmod(path.stat().st_mode | stat.S_IEXEC)
    return path


def test_failing_compiler(toy6_symbolic, monkeypatch, tmp_path, _tmp_cache):
    monkeypatch.setenv("CC", str(_script(tmp_path, "badcc", "echo broken >&2; exit 1")))
    _assert_vm_fallback(NumericModel(toy6_symbolic), _tmp_cache)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", encoding="utf-8") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie is dead
    except FileNotFoundError:
        return False


def test_hanging_compiler_is_killed(toy6_symbolic, monkeypatch, tmp_path, _tmp_cache):
    # The "compiler" starts a child (like cc starting cc1) that a plain kill of the
    # driver would leave running.
    pidfile = tmp_path / "child.pid"
    hang = _script(tmp_path, "slowcc", f"sleep 30 & echo $! > {pidfile}; wait")
    monkeypatch.setenv("CC", str(hang))
    monkeypatch.setattr(compiled_mod, "COMPILE_TIMEOUT", 0.5)
    m = NumericModel(toy6_symbolic)
    start = time.perf_counter()
    assert m.native("jacobian") is None
    assert time.perf_counter() - start < 10
    child = int(pidfile.read_text().strip())
    deadline = time.monotonic() + 5
    while _alive(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(child)
    _assert_vm_fallback(m, _tmp_cache)


def test_native_switched_off_by_environment(toy6_symbolic, monkeypatch, _tmp_cache):
    monkeypatch.setenv("SYMFORM_NATIVE", "0")
    assert not compiled_mod.native_enabled()
    _assert_vm_fallback(NumericModel(toy6_symbolic), _tmp_cache)


@pytest.mark.skipif(compiled_mod.find_compiler() is None, reason="no C compiler")
def test_switched_off_also_ignores_a_cached_library(toy6_symbolic, monkeypatch, _tmp_cache):
    m = NumericModel(toy6_symbolic)
    assert m.native("jacobian") is not None
    assert list(_tmp_cache.glob("*_jacobian.so"))
    monkeypatch.setenv("SYMFORM_NATIVE", "off")
    again = NumericModel(toy6_symbolic)
    assert again.native("jacobian") is None


@pytest.mark.skipif(compiled_mod.find_compiler() is None, reason="no C compiler")
def test_uncached_models_compile_into_a_session_directory(toy6_symbolic):
    m = NumericModel(toy6_symbolic, cache=False)
    assert m.native("jacobian") is not None
    session = compiled_mod.session_directory()
    assert m._native.directory == session and list(session.glob("*_jacobian.so"))
    assert os.path.basename(session).startswith("symform-native-")
