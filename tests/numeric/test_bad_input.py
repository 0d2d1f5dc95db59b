"""Bad input to the numeric layer: planted libraries, untrusted cache directories,
out-of-range and mistyped trim/linearize arguments, and CasADi's own printing."""

from __future__ import annotations

import hashlib
import json
import os
import stat
import subprocess

import numpy as np
import pytest
import sympy as sp

import symform
from symform.errors import InputTypeError, SpecError, TrimError
from symform.numeric import NumericModel
from symform.numeric import cache as cache_mod
from symform.numeric import compiled as compiled_mod

COMPILER = compiled_mod.find_compiler()
needs_cc = pytest.mark.skipif(COMPILER is None, reason="no C compiler on this machine")
X0 = np.array([1.5, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0], float)
U0 = np.array([5.0, 0.0, 0.0])


def _plant(lib, marker):
    """Compile a library whose constructor creates ``marker`` when it is dlopen'ed."""
    src = lib.parent / "planted.c"
    src.write_text(
        "#include <stdio.h>\n"
        "__attribute__((constructor)) static void planted(void) {\n"
        f'  FILE *f = fopen("{marker}", "w"); if (f) fclose(f);\n'
        "}\n"
    )
    tmp = lib.parent / "planted.tmp"
    subprocess.run([COMPILER, "-shared", "-fPIC", "-o", str(tmp), str(src)], check=True,
                   capture_output=True, timeout=60)
    src.unlink()
    os.replace(tmp, lib)


def _index(lib):
    return lib.with_name(lib.name + ".json")


def _recorded_matches(lib):
    entry = json.loads(_index(lib).read_text())
    return entry["sha256"] == hashlib.sha256(lib.read_bytes()).hexdigest()


# ------------------------------------------------------------------ the cache
@needs_cc
def test_planted_library_without_index_is_rebuilt_not_loaded(toy6_symbolic, _tmp_cache,
                                                            tmp_path):
    stem = NumericModel(toy6_symbolic, native=False)._native.stem("jacobian")
    lib, marker = _tmp_cache / f"{stem}.so", tmp_path / "marker"
    _plant(lib, marker)
    model = NumericModel(toy6_symbolic)
    assert model.native("jacobian") is not None
    assert not marker.exists()
    assert _recorded_matches(lib)  # rebuilt, with its hash recorded


@needs_cc
def test_planted_library_under_a_stale_index_is_rebuilt_not_loaded(toy6_symbolic, _tmp_cache,
                                                                  tmp_path):
    NumericModel(toy6_symbolic).native("jacobian")
    (lib,) = _tmp_cache.glob("*_jacobian.so")
    marker = tmp_path / "marker"
    _plant(lib, marker)  # the index still records the genuine library's hash
    assert not _recorded_matches(lib)
    assert NumericModel(toy6_symbolic).native("jacobian") is not None
    assert not marker.exists()
    assert _recorded_matches(lib)


@needs_cc
def test_index_of_an_older_format_means_rebuild(toy6_symbolic, _tmp_cache):
    NumericModel(toy6_symbolic).native("jacobian")
    (lib,) = _tmp_cache.glob("*_jacobian.so")
    entry = json.loads(_index(lib).read_text())
    _index(lib).write_text(json.dumps(entry | {"format": cache_mod.FORMAT_VERSION - 1}))
    inode = lib.stat().st_ino
    NumericModel(toy6_symbolic).native("jacobian")
    assert lib.stat().st_ino != inode
    assert json.loads(_index(lib).read_text())["format"] == cache_mod.FORMAT_VERSION


def test_cache_directory_is_created_private(toy6_symbolic, tmp_path):
    directory = tmp_path / "new" / "cache"
    model = NumericModel(toy6_symbolic, cache=directory)
    assert model.cache_status == "built"
    assert stat.S_IMODE(directory.stat().st_mode) == 0o700


@needs_cc
def test_group_writable_cache_directory_is_not_used(toy6_symbolic, tmp_path):
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    probe = NumericModel(toy6_symbolic, cache=False, native=False)
    lib, marker = shared / f"{probe._native.stem('jacobian')}.so", tmp_path / "marker"
    _plant(lib, marker)
    forged = {"format": cache_mod.FORMAT_VERSION, "casadi": __import__("casadi").__version__,
              "stem": lib.stem, "sha256": hashlib.sha256(lib.read_bytes()).hexdigest()}
    _index(lib).write_text(json.dumps(forged))  # even a matching hash is not trusted here
    before = sorted(p.name for p in shared.iterdir())
    model = NumericModel(toy6_symbolic, cache=shared)
    assert model.cache_status.startswith("disabled (")
    assert "writable by group or others" in model.cache_status
    assert model.native("jacobian") is not None  # compiled in a private directory
    assert not marker.exists()
    assert sorted(p.name for p in shared.iterdir()) == before  # nothing read or written
    np.testing.assert_allclose(model.evaluate(X0, U0), np.asarray(model.rhs(X0, U0)).ravel())


def test_cache_directory_of_another_user_is_not_used(toy6_symbolic, tmp_path, monkeypatch):
    directory = tmp_path / "theirs"
    directory.mkdir(mode=0o700)
    uid = os.getuid()
    monkeypatch.setattr(cache_mod.os, "getuid", lambda: uid + 1)
    model = NumericModel(toy6_symbolic, cache=directory, native=False)
    assert "not owned by the current user" in model.cache_status
    assert list(directory.iterdir()) == []


# ------------------------------------------------------------------- trim
@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(speed=1.5, psi=1e300), SpecError, r"psi.*\[-2 pi, 2 pi\]"),
        (dict(speed=1e300), SpecError, r"speed = 1e\+300 must lie in \[-100, 100\]"),
        (dict(speed=1.5, yaw_rate=1e3), SpecError, "yaw_rate"),
        (dict(speed=1.5, dive_angle=-1e300), SpecError, "strictly between"),
        (dict(speed=1.5, thrust=1e300), SpecError, "thrust"),
        (dict(speed=1.5, tol=-1), SpecError, r"tol = -1 must lie in \(0, 1\]"),
        (dict(speed=1.5, tol=float("nan")), SpecError, "tol must be a finite number"),
        (dict(speed="1.5"), InputTypeError, "speed must be a finite number"),
        (dict(speed=True), InputTypeError, "speed"),
        (dict(speed=1.5 + 0j), InputTypeError, "speed"),
        (dict(speed=1.5, bogus=1), InputTypeError, "known options are speed, yaw_rate"),
        (dict(speed=1.5, guess=(X0 * 1j, U0)), InputTypeError, "complex"),
        (dict(speed=1.5, guess="x"), InputTypeError, "guess"),
    ],
)
def test_bad_trim_arguments(toy6, kwargs, error, match):
    with pytest.raises(error, match=match) as info:
        toy6.trim(**kwargs)
    assert "\n" not in str(info.value)


def test_numpy_scalars_are_accepted(toy6):
    trim = toy6.trim(speed=np.float32(1.5), yaw_rate=np.int64(0), dive_angle=np.float64(0))
    assert trim.residual <= 1e-9


def test_infeasible_trim_still_a_trim_error(toy3):
    with pytest.raises(TrimError, match="outside its bounds"):
        toy3.trim(speed=1.5, rudder=1.0)


@pytest.fixture(scope="module")
def remus(tmp_path_factory):
    from symform.vehicles.loader import builtin_names

    if "remus100" not in builtin_names():
        pytest.skip("no remus100")
    return symform.vehicle("remus100", cache=tmp_path_factory.mktemp("remus-cache"))


@pytest.mark.parametrize("speed", [0.0, 1e300, 1e-300])
def test_casadi_prints_nothing_and_the_error_is_one_line(remus, capfd, speed):
    capfd.readouterr()
    with pytest.raises((TrimError, SpecError)) as info:  # infeasible, or out of range
        remus.trim(speed=speed)
    out, err = capfd.readouterr()
    assert err == "" and out == ""
    assert "\n" not in str(info.value)
    if speed < 1:
        assert isinstance(info.value, TrimError)
        assert "NaN or inf" in str(info.value)


def test_captured_c_output_collects_fd_2(capfd):
    from symform.numeric.trim import captured_c_output

    sink: list[str] = []
    with captured_c_output(sink):
        os.write(2, b'CasADi - WARNING("trim_newton:jac_g_x failed: NaN detected")\n')
    assert capfd.readouterr().err == ""
    assert "NaN detected" in sink[0]


# ------------------------------------------------------- points and batches
@pytest.mark.parametrize("bad", [None, 3.0, "trims", {"x": 1}])
def test_linearize_batch_wrong_types(toy6, bad):
    with pytest.raises(InputTypeError, match="linearize_batch"):
        toy6.linearize_batch(bad)


def test_complex_batches_are_refused(toy6):
    X = np.tile(X0, (3, 1)).astype(complex)
    U = np.tile(U0, (3, 1))
    X[1, 2] += 1e-3j
    with pytest.raises(InputTypeError, match="complex"):
        toy6.linearize_batch((X, U))
    with pytest.raises(InputTypeError, match="complex"):
        toy6.evaluate_batch(X, U)
    with pytest.raises(InputTypeError, match="complex"):
        toy6.evaluate(X[1], U0)
    with pytest.raises(InputTypeError, match="complex"):
        toy6.linearize((X[1], U0))


def test_string_arrays_are_never_parsed(toy6):
    with pytest.raises(InputTypeError, match="never parsed"):
        toy6.evaluate([str(v) for v in X0], U0)
    with pytest.raises(InputTypeError, match="never parsed"):
        toy6.linearize_batch(([[str(v) for v in X0]], [U0]))
    with pytest.raises(InputTypeError, match="must be a number"):
        toy6.trim_batch([{"speed": "1.5"}])


def test_linearize_wrong_type_and_unknown_option(toy6):
    trim = toy6.trim(speed=1.5)
    with pytest.raises(InputTypeError, match="Trim or an"):
        toy6.linearize(None)
    with pytest.raises(InputTypeError, match="known options: outputs, trim"):
        toy6.linearize(trim, bogus=1)


def test_output_expressions_are_never_parsed(toy6, tmp_path):
    marker = tmp_path / "marker"
    code = f"__import__('pathlib').Path({str(marker)!r}).touch()"
    trim = toy6.trim(speed=1.5)
    with pytest.raises(InputTypeError, match="never parsed"):
        toy6.linearize(trim, outputs={"y": code})
    assert not marker.exists()
    lin = toy6.linearize(trim, outputs={"y": 2 * sp.Symbol("u", real=True)})
    assert lin.C[0, 0] == 2.0


def test_gimbal_lock_still_raised(toy6):
    from symform.errors import GimbalLockError

    x = X0.copy()
    x[10] = np.pi / 2
    with pytest.raises(GimbalLockError):
        toy6.linearize((x, U0))
