"""Fleet.to_control(): python-control's view of the open-loop fleet (Eq 14)."""

from __future__ import annotations

import numpy as np
import pytest

control = pytest.importorskip("control")

from symform.errors import InputTypeError, ResourceLimitError, SpecError  # noqa: E402
from symform.fleet.spec import FleetSpec  # noqa: E402
from symform.limits import memory_limit  # noqa: E402


@pytest.fixture(scope="module")
def spec():
    return FleetSpec.from_cli(followers=2)


def test_named_signals_and_matrices(spec):
    fleet = spec.fleet()
    sys = fleet.to_control()
    assert sys.state_labels == fleet.state_names
    assert sys.input_labels == fleet.input_names
    assert sys.output_labels == fleet.output_names
    np.testing.assert_array_equal(sys.A, fleet.F.toarray())
    np.testing.assert_array_equal(sys.B, fleet.G.toarray())
    np.testing.assert_array_equal(sys.C, fleet.H.toarray())
    assert not sys.D.any()


def test_poles_are_the_eigenvalues_of_F(spec):
    fleet = spec.fleet()
    poles = np.sort_complex(fleet.to_control().poles())
    np.testing.assert_allclose(poles, np.sort_complex(np.linalg.eigvals(fleet.F.toarray())),
                               atol=1e-9)


def test_control_lqr_gives_minus_symform_gains(spec):
    """symform: mu = K zeta (Eq 28); python-control: u = -K x. Same LQR, opposite sign."""
    design = spec.design()
    leader = design.fleet.leader
    K0, _, _ = control.lqr(leader.A, leader.B, np.eye(leader.A.shape[0]),
                           np.eye(leader.B.shape[1]))
    np.testing.assert_allclose(-K0, design.leader_gain, atol=1e-8)
    block = design.fleet.followers[0]
    assert np.array_equal(block.C, np.eye(block.C.shape[0]))  # K acts on the full state
    K1, _, _ = control.lqr(block.A_aug, block.B_aug, np.eye(block.A_aug.shape[0]),
                           np.eye(block.B_aug.shape[1]))
    np.testing.assert_allclose(-K1, design.follower_gains[0], atol=1e-8)


def test_state_cap_is_a_clear_error(spec):
    fleet = spec.fleet()
    with pytest.raises(ResourceLimitError, match="state count.*above the limit of 10.*sparse"):
        fleet.to_control(max_states=10)


def test_memory_limit_is_checked_before_densifying():
    fleet = FleetSpec.from_cli(followers=150).fleet()  # ~900 states: ~40 MB dense
    with memory_limit(1_000_000), pytest.raises(ResourceLimitError, match="memory limit"):
        fleet.to_control()


def test_bad_max_states(spec):
    with pytest.raises(InputTypeError):
        spec.fleet().to_control(max_states=10.5)
    with pytest.raises(SpecError):
        spec.fleet().to_control(max_states=0)
