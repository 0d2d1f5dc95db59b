"""C-compiled batch functions: same numbers as the virtual machine, cached, never trusted."""

from __future__ import annotations

import numpy as np
import pytest

from symform.numeric import NumericModel
from symform.numeric import compiled as compiled_mod

pytestmark = pytest.mark.skipif(
    compiled_mod.find_compiler() is None, reason="no C compiler on this machine"
)


def _batch(model, n=64, seed=2):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-0.4, 0.4, (n, model.nx))
    X[:, 0] = rng.uniform(0.5, 2.3, n)
    return X, rng.uniform(-0.2, 0.2, (n, model.nu))


def test_native_matches_virtual_machine(toy6_symbolic, _tmp_cache):
    m = NumericModel(toy6_symbolic)
    X, U = _batch(m)
    vm = m.linearize_batch((X, U), backend="vm")
    for mode in ("serial", "thread"):
        nat = m.linearize_batch((X, U), backend="native", mode=mode)
        np.testing.assert_array_equal(nat.A, vm.A)
        np.testing.assert_array_equal(nat.B, vm.B)
    np.testing.assert_allclose(
        m.evaluate_batch(X, U, backend="native"), m.evaluate_batch(X, U, backend="vm"),
        rtol=1e-13, atol=1e-15,
    )
    assert m.native("jacobian") is not None
    assert list(_tmp_cache.glob("*_jacobian.so"))


_CHECK = """
import numpy as np
from symform.numeric import NumericModel
from tests.numeric.conftest import toy_6dof
m = NumericModel(toy_6dof())
rng = np.random.default_rng(2)
X = rng.uniform(-0.4, 0.4, (64, 12)); X[:, 0] += 1.5
U = rng.uniform(-0.2, 0.2, (64, 3))
assert m.native("jacobian") is not None
nat = m.linearize_batch((X, U), backend="native").A
vm = m.linearize_batch((X, U), backend="vm").A
np.testing.assert_allclose(nat, vm, rtol=1e-13, atol=1e-15)
print("ok")
"""


def _fresh_process(cache_dir):
    # A corrupt library must be tested in a process that has not loaded the good one:
    # dlopen would hand back the mapping it already has.
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    env = dict(os.environ, SYMFORM_CACHE_DIR=str(cache_dir))
    out = subprocess.run(
        [sys.executable, "-c", _CHECK], cwd=root, env=env, capture_output=True, text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "ok"


def test_blocked_native_batch_matches_virtual_machine(toy6_symbolic):
    from symform.numeric.strided import BLOCK

    m = NumericModel(toy6_symbolic, cache=False)
    X, U = _batch(m, n=2 * BLOCK + 37, seed=5)  # two full blocks and a remainder
    vm = m.linearize_batch((X, U), backend="vm")
    nat = m.linearize_batch((X, U), backend="native", mode="serial")
    np.testing.assert_array_equal(nat.A, vm.A)
    np.testing.assert_array_equal(nat.B, vm.B)
    F = m.evaluate_batch(X, U, backend="native")
    np.testing.assert_allclose(F, m.evaluate_batch(X, U, backend="vm"), rtol=1e-13, atol=1e-15)


def test_cached_library_is_reused_and_a_corrupt_one_rebuilt(toy6_symbolic, _tmp_cache):
    import os

    m = NumericModel(toy6_symbolic)
    m.native("jacobian")
    (lib,) = _tmp_cache.glob("*_jacobian.so")
    mtime = lib.stat().st_mtime_ns
    _fresh_process(_tmp_cache)
    assert lib.stat().st_mtime_ns == mtime  # loaded and verified, not recompiled
    bad = lib.with_suffix(".tmp")
    bad.write_bytes(b"\x7fELF this is not a shared library")
    os.replace(bad, lib)  # never overwrite a mapped library in place
    _fresh_process(_tmp_cache)
    assert lib.stat().st_size > 1000  # rebuilt


def test_without_compiler_batches_use_the_virtual_machine(toy6_symbolic, monkeypatch):
    monkeypatch.setattr(compiled_mod, "compiler_command", lambda: None)
    m = NumericModel(toy6_symbolic)  # a fresh cache: no library compiled earlier
    X, U = _batch(m)
    assert m.native("jacobian") is None
    out = m.linearize_batch((X, U), backend="native")
    np.testing.assert_array_equal(out.A, m.linearize_batch((X, U), backend="vm").A)


def test_native_disabled(toy6_symbolic):
    m = NumericModel(toy6_symbolic, cache=False, native=False)
    assert m.native("jacobian") is None


def test_bad_backend(toy6):
    X, U = _batch(toy6, 3)
    from symform.errors import SpecError

    with pytest.raises(SpecError, match="backend"):
        toy6.linearize_batch((X, U), backend="gpu")


def test_reference_check_rejects_a_different_function(toy6, toy3):
    assert compiled_mod.matches_reference(toy6.jacobian, toy6.jacobian)
    assert not compiled_mod.matches_reference(toy3.jacobian, toy6.jacobian)
    assert not compiled_mod.matches_reference(toy6.jac_x, toy6.jacobian)


def test_hot_single_calls_switch_to_native_in_the_background(toy6_symbolic, monkeypatch):
    """After NATIVE_HOT_CALLS single calls the Jacobian is compiled in a background
    thread: the loop keeps running on the VM meanwhile (no call waits for the compiler),
    switches to the compiled code once it is loaded, and the results do not change."""
    import threading

    from symform.numeric import compiled as compiled_mod
    from symform.numeric import native as native_mod

    monkeypatch.setattr(native_mod, "NATIVE_HOT_CALLS", 5)
    release = threading.Event()
    real = compiled_mod.load_or_compile

    def slow_compile(*args, **kwargs):
        release.wait(30)  # the "compiler" runs until the test lets it finish
        return real(*args, **kwargs)

    monkeypatch.setattr(compiled_mod, "load_or_compile", slow_compile)
    m = NumericModel(toy6_symbolic, cache=False)
    t = m.trim(speed=1.5, yaw_rate=0.05)
    first = [m.linearize(t) for _ in range(4)]
    assert not m._native.attempted("jacobian")
    during = [m.linearize(t) for _ in range(20)]  # the compile is blocked: calls go on
    assert not m._native.attempted("jacobian") and m._buffer[0] is False
    release.set()
    assert m._native.wait(60)
    assert m._native.loaded("jacobian") is not None
    later = m.linearize(t)
    assert m._buffer[0] is True  # this call ran the compiled Jacobian
    for lin in [*during, later]:
        np.testing.assert_allclose(lin.A, first[0].A, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(lin.B, first[0].B, rtol=1e-13, atol=1e-15)


def test_library_of_another_model_under_this_key_is_rejected(
    toy6_symbolic, toy3_symbolic, _tmp_cache
):
    """A well-formed library that computes something else (another model's Jacobian,
    same function names) fails the reference check at load and is recompiled."""
    import os
    import shutil

    small = NumericModel(toy3_symbolic)
    small.native("jacobian")
    (small_lib,) = _tmp_cache.glob(f"{small._native.stem('jacobian')}.so")
    big = NumericModel(toy6_symbolic, native=False)  # only to learn its key
    target = _tmp_cache / f"{big._native.stem('jacobian')}.so"
    shutil.copy(small_lib, target.with_suffix(".tmp"))
    os.replace(target.with_suffix(".tmp"), target)
    size = target.stat().st_size
    _fresh_process(_tmp_cache)  # asserts the native result equals the VM's
    assert target.stat().st_size != size  # rebuilt for toy-6dof


def test_strided_loop_serves_native_batches_bit_for_bit(toy6_symbolic, monkeypatch):
    """Native batches run the compiled strided loop (no copy of strided rows, both map
    modes, several threads) and give the virtual machine's numbers bit for bit."""
    from symform.numeric import strided

    m = NumericModel(toy6_symbolic, cache=False)
    n = 2 * strided.BLOCK + 37
    X, U = _batch(m, n=n, seed=8)
    XU = np.hstack([X, U, np.zeros((n, 1))])  # rows with a stride, as a list of Trims has
    Xs, Us = XU[:, :m.nx], XU[:, m.nx:-1]
    vm = m.linearize_batch((X, U), backend="vm")
    assert "jacobian_strided" in m._native.library("jacobian")
    calls = []
    real_call = strided.StridedDriver.__call__

    def spy(self, X, U, results, threads=1):
        calls.append((threads, X.base is not None))
        return real_call(self, X, U, results, threads=threads)

    monkeypatch.setattr(strided.StridedDriver, "__call__", spy)
    monkeypatch.setattr("symform.numeric.batch.cpu_count", lambda: 3)
    for mode in ("serial", "thread"):
        nat = m.linearize_batch((Xs, Us), backend="native", mode=mode)
        np.testing.assert_array_equal(nat.A, vm.A)
        np.testing.assert_array_equal(nat.B, vm.B)
    assert calls == [(1, True), (3, True)]  # the strided views themselves, not copies
    F = m.evaluate_batch(Xs, Us, backend="native", mode="thread")
    np.testing.assert_allclose(F, m.evaluate_batch(X, U, backend="vm"), rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("mode", ["serial", "thread"])
@pytest.mark.parametrize("backend", ["native", "vm"])
def test_first_non_finite_point_of_a_batch_is_named(toy6_symbolic, monkeypatch, backend, mode):
    """The strided loop's own finiteness check (and the NumPy one of the other paths)
    names the first point whose Jacobian overflows, also when it is in a later block."""
    from symform.errors import ModelError
    from symform.numeric import strided

    monkeypatch.setattr("symform.numeric.batch.cpu_count", lambda: 2)
    m = NumericModel(toy6_symbolic, cache=False)
    n = 2 * strided.BLOCK + 11
    X, U = _batch(m, n=n, seed=9)
    X[[n - 5, n - 200], 0] = 1e200  # surge speed: its square overflows in the Jacobian
    with pytest.raises(ModelError, match=f"not finite at index {n - 200} of the batch"):
        m.linearize_batch((X, U), backend=backend, mode=mode)
    X[n - 200, 0] = X[n - 5, 0] = 1.0
    m.linearize_batch((X, U), backend=backend, mode=mode)  # finite again: no error


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="needs fork")
def test_threaded_batch_in_a_forked_child(toy6_symbolic):
    """A child forked after a threaded batch gets its own pool (an inherited one has no
    threads and would never run the blocks submitted to it)."""
    import os

    from symform.numeric import strided

    m = NumericModel(toy6_symbolic, cache=False)
    X, U = _batch(m, n=3 * strided.BLOCK, seed=3)
    want = m.linearize_batch((X, U), backend="native", mode="serial").A
    parent = m._native.loaded("jacobian")["jacobian_strided"]
    res = [np.empty((len(X), 12, 12)), np.empty((len(X), 3, 12))]
    assert parent(X, U, res, threads=2) == len(X)  # the parent's pool thread has run
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child reports through its exit status
        ok = False
        try:
            res = [np.empty((len(X), 12, 12)), np.empty((len(X), 3, 12))]
            ok = parent(X, U, res, threads=2) == len(X) and np.array_equal(
                res[0].transpose(0, 2, 1), want)
        finally:
            os._exit(0 if ok else 1)
    import signal
    import time

    deadline = time.monotonic() + 60
    while (done := os.waitpid(pid, os.WNOHANG))[0] == 0 and time.monotonic() < deadline:
        time.sleep(0.02)
    if done[0] == 0:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        pytest.fail("the forked child's threaded batch never finished")
    assert os.waitstatus_to_exitcode(done[1]) == 0


def test_long_list_of_trims_is_pipelined_and_keeps_every_check(toy6_symbolic, monkeypatch):
    """A long list of Trims (the README form) is joined block by block while the
    compiled loop already runs on the blocks before: same numbers as the virtual
    machine, bit for bit, and a bad Trim, a gimbal-locked or a singular point in a
    later block still gets its precise error with its index."""
    from dataclasses import replace

    from symform.errors import GimbalLockError, ModelError, SpecError
    from symform.numeric import strided

    monkeypatch.setattr("symform.numeric.batch.cpu_count", lambda: 2)
    m = NumericModel(toy6_symbolic, cache=False)
    t0 = m.trim(speed=1.5)
    n = 5 * strided.BLOCK + 321  # the bad points below sit in later blocks
    X, U = _batch(m, n=n, seed=12)
    trims = [replace(t0, x=X[i], u=U[i]) for i in range(n)]
    assert m.native("jacobian") is not None  # loaded (and verified) before the spy
    ready = []
    real_start = strided.StridedDriver.start

    def spy(self, *args, **kwargs):
        ready.append(kwargs.get("ready"))
        return real_start(self, *args, **kwargs)

    monkeypatch.setattr(strided.StridedDriver, "start", spy)
    vm = m.linearize_batch((X, U), backend="vm")
    got = m.linearize_batch(trims, mode="thread")
    assert ready == [0]  # started before any row was in place
    for a, b in ((got.A, vm.A), (got.B, vm.B), (got.X, X), (got.U, U)):
        np.testing.assert_array_equal(a, b)
    assert got.trims == trims and got.trims is not trims

    bad = replace(trims[1500], x=trims[1500].x.copy())
    bad.x[2] = np.nan
    with pytest.raises(SpecError, match=r"NaN or inf at index 1500 \(w\)"):
        m.linearize_batch(trims[:1500] + [bad] + trims[1501:], mode="thread")
    theta = m.states.index("theta")
    locked = replace(trims[1700], x=np.where(np.arange(12) == theta, np.pi / 2, X[1700]))
    with pytest.raises(GimbalLockError, match="at index 1700 of the batch"):
        m.linearize_batch(trims[:1700] + [locked] + trims[1701:], mode="thread")
    huge = replace(trims[2100], x=np.where(np.arange(12) == 0, 1e200, X[2100]))
    with pytest.raises(ModelError, match="not finite at index 2100 of the batch"):
        m.linearize_batch(trims[:2100] + [huge] + trims[2101:], mode="thread")
    assert len(ready) == 4
    serial = m.linearize_batch(trims, mode="serial")  # one thread, not pipelined
    np.testing.assert_array_equal(serial.A, vm.A)
    assert len(ready) == 5 and ready[-1] is None
