"""Bad input to the symbolic layer: strings are never parsed (sympify would run them)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from symform.errors import InputTypeError, ModelError
from symform.symbolic import (
    J1,
    J2,
    J1_numeric,
    SymbolicModel,
    check_gimbal_lock,
    cross_track_distance,
    is_trig_zero,
    jacobian,
    path_heading,
    restoring_forces,
    rigid_body_mass_matrix,
    rotation_z,
    skew,
)

x, u = sp.symbols("x u", real=True)


@pytest.fixture
def model() -> SymbolicModel:
    return SymbolicModel(name="toy", x=(x,), u=(u,), f=sp.Matrix([-x + u]))


@pytest.fixture
def payload(tmp_path):
    """A string that creates a marker file if anything ever evaluates it."""
    marker = tmp_path / "marker"
    return f"__import__('pathlib').Path({str(marker)!r}).touch()", marker


def test_evaluate_never_runs_a_string(model, payload):
    code, marker = payload
    with pytest.raises(InputTypeError, match="never parsed"):
        model.evaluate({"x": 1.0}, {"u": code})
    with pytest.raises(InputTypeError, match="never parsed"):
        model.evaluate([code], [0.0])
    assert not marker.exists()


def test_evaluate_accepts_numbers_and_expressions(model):
    assert float(model.evaluate([np.float64(1.0)], [np.int64(2)])[0]) == 1.0
    k = sp.Symbol("k")
    assert model.evaluate({"x": sp.Rational(1, 2)}, {"u": k})[0] == k - sp.Rational(1, 2)


@pytest.mark.parametrize("value", [1 + 2j, np.complex128(1j), sp.I])
def test_evaluate_refuses_complex(model, value):
    with pytest.raises(InputTypeError, match="real"):
        model.evaluate([value], [0.0])


def test_evaluate_refuses_a_non_sequence(model):
    with pytest.raises(InputTypeError, match="mapping name -> number or a sequence"):
        model.evaluate(5, [0.0])


@pytest.mark.parametrize(
    "call",
    [
        lambda c: J1(c, 0, 0),
        lambda c: J2(0, c, 0),
        lambda c: rotation_z(c),
        lambda c: skew([c, 0, 0]),
        lambda c: jacobian([c], [x]),
        lambda c: is_trig_zero(c),
        lambda c: path_heading(c),
        lambda c: cross_track_distance(c, 0),
        lambda c: rigid_body_mass_matrix(c, sp.eye(3), [0, 0, 0]),
        lambda c: rigid_body_mass_matrix(1, [[c, 0, 0], [0, 1, 0], [0, 0, 1]], [0, 0, 0]),
        lambda c: restoring_forces(c, 1, [0, 0, 0], [0, 0, 0]),
    ],
)
def test_public_entries_never_parse_strings(call, payload):
    code, marker = payload
    with pytest.raises(InputTypeError, match="never parsed"):
        call(code)
    assert not marker.exists()


@pytest.mark.parametrize("call", [lambda: check_gimbal_lock("1.0"),
                                  lambda: J1_numeric("0", 0.0, 0.0)])
def test_numeric_helpers_refuse_strings(call):
    with pytest.raises(InputTypeError, match="real number"):
        call()


def test_gimbal_lock_still_raised():
    from symform.errors import GimbalLockError

    with pytest.raises(GimbalLockError):
        J2(0, sp.pi / 2, 0)
    with pytest.raises(ModelError):  # GimbalLockError is a ModelError
        check_gimbal_lock(np.float64(np.pi / 2))
