"""symform.numeric.codegen: the generated C, compiled and loaded, equals the model."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import symform
from symform.errors import CompilerError, InputTypeError
from symform.fleet.spec import FleetSpec
from symform.numeric.codegen import c_prefix, generate_c
from symform.numeric.compiled import find_compiler

needs_cc = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")


def _dense(value) -> np.ndarray:
    return np.asarray(ca.densify(value), dtype=float)


def _check_model(name: str, out, design=None, speed=None) -> tuple[str, object]:
    model = symform.vehicle(name)
    files = generate_c(name, out, speed=speed, design=design, compile=True)
    prefix = c_prefix(name)
    assert {f.name for f in files} == {f"{prefix}.c", f"{prefix}.h", "README.md",
                                       f"lib{prefix}.so"}
    lib = str(out / f"lib{prefix}.so")
    rhs = ca.external(f"{prefix}_rhs", lib)
    jac = ca.external(f"{prefix}_jacobians", lib)
    x, u = ca.SX.sym("x", len(model.states)), ca.SX.sym("u", len(model.inputs))
    reference = ca.Function("ref", [x, u], [ca.jacobian(model.rhs(x, u), x),
                                            ca.jacobian(model.rhs(x, u), u)])
    rng = np.random.default_rng(3)
    for _ in range(5):
        xs = rng.uniform(-0.5, 0.5, len(model.states))
        xs[model.states.index("u")] += 1.5
        us = rng.uniform(-0.2, 0.2, len(model.inputs))
        np.testing.assert_allclose(_dense(rhs(xs, us)), _dense(model.rhs(xs, us)),
                                   rtol=1e-10, atol=1e-12)
        A, B = jac(xs, us)
        A_ref, B_ref = reference(xs, us)
        np.testing.assert_allclose(_dense(A), _dense(A_ref), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(_dense(B), _dense(B_ref), rtol=1e-10, atol=1e-12)
    trim = model.trim(speed=speed)
    x_trim, u_trim = ca.external(f"{prefix}_trim", lib).call([])
    np.testing.assert_allclose(_dense(x_trim).ravel(), trim.x, atol=1e-12)
    np.testing.assert_allclose(_dense(u_trim).ravel(), trim.u, atol=1e-12)
    return lib, model


@needs_cc
def test_remus100_c_matches_the_model(tmp_path):
    _check_model("remus100", tmp_path)


@needs_cc
def test_paper_model_and_control_law_match(tmp_path):
    spec = FleetSpec()
    design = spec.design()
    lib, _ = _check_model("paper-remus-3dof", tmp_path, design=design, speed=spec.speed)
    rng = np.random.default_rng(5)
    leader = ca.external("paper_remus_3dof_leader_law", lib)
    follower = ca.external("paper_remus_3dof_follower_law", lib)
    zeta = rng.normal(size=design.leader_gain.shape[1])
    np.testing.assert_allclose(_dense(leader(zeta)).ravel(), design.leader_gain @ zeta,
                               rtol=1e-12, atol=1e-12)
    K = design.follower_gains[0]
    y = rng.normal(size=K.shape[1])
    np.testing.assert_allclose(_dense(follower(y)).ravel(), K @ y, rtol=1e-12, atol=1e-12)
    readme = (tmp_path / "README.md").read_text()
    assert "mu = K zeta" in readme and "u = -K x" in readme and "-shared -fPIC" in readme


def test_no_compiler_is_one_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent")
    monkeypatch.setenv("PATH", "")
    with pytest.raises(CompilerError, match="no C compiler found.*CC"):
        generate_c("paper-remus-3dof", tmp_path / "out", compile=True)
    assert not (tmp_path / "out").exists()  # refused before any file was written


def test_without_compile_no_compiler_is_needed(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent")
    monkeypatch.setenv("PATH", "")
    files = generate_c("paper-remus-3dof", tmp_path)
    assert [f.name for f in files] == ["paper_remus_3dof.c", "paper_remus_3dof.h", "README.md"]
    assert "paper_remus_3dof_jacobians" in files[1].read_text()


def test_bad_arguments(tmp_path):
    with pytest.raises(InputTypeError, match="model must be"):
        generate_c(3.0, tmp_path)
    with pytest.raises(InputTypeError, match="design must be"):
        generate_c("paper-remus-3dof", tmp_path, design="lqr")


def test_prefix_is_a_c_identifier():
    assert c_prefix("paper-remus-3dof") == "paper_remus_3dof"
    assert c_prefix("100-x") == "v_100_x"
