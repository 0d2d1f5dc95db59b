"""Bounded-real-lemma gains and string stability."""

import numpy as np
import pytest

from symform.certify import ClosedLoopFleet, brl_gain, hinf_norm, l2_gain, string_stability
from symform.errors import CertificateError

from .conftest import spec


def sweep_peak(A, b, c):
    """Peak of |c (jw I - A)^-1 b| on a dense frequency grid (a lower bound of the norm)."""
    eye = np.eye(A.shape[0])
    w = np.concatenate([[0.0], np.logspace(-4, 3, 20000)])
    return max(abs(c @ np.linalg.solve(1j * x * eye - A, b)) for x in w)


def test_brl_gain_matches_frequency_sweep_and_hamiltonian():
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])  # lightly damped: resonant peak
    b = np.array([0.0, 1.0])
    c = np.array([1.0, 0.0])
    res = brl_gain(A, b, c)
    assert res["verified"]
    assert res["gamma"] == pytest.approx(sweep_peak(A, b, c), rel=1e-3)
    assert res["gamma"] == pytest.approx(hinf_norm(A, b, c), rel=1e-5)


def test_unstable_system_gain_not_verified():
    res = brl_gain(np.array([[0.2]]), np.array([1.0]), np.array([1.0]))
    assert not res["verified"] and res["gamma"] is None


def test_paper_follower_gain_from_leader_speed_to_error():
    cl = spec(2).design().closed_loop
    res = l2_gain(cl)
    assert res.verified and res.topology == "star"
    F = cl.follower_blocks[0]
    b = np.eye(6)[5]
    assert res.error_gain == pytest.approx(sweep_peak(F, b, b), rel=1e-3)
    assert res.per_follower == [res.error_gain] * 2


def test_paper_chain_errors_do_not_grow():
    res = l2_gain(spec(4, "chain").design().closed_loop)
    assert res.verified and res.string_stable
    assert res.propagation_gain == pytest.approx(1.0, abs=1e-6)
    assert res.details["dc_propagation_gain"] == pytest.approx(1.0)
    assert np.all(np.diff(res.per_follower) <= 1e-6 * res.per_follower[0])


def test_resonant_follower_chain_is_string_unstable_and_errors_grow():
    # Follower [u, e]: e' = w - u, u' = -c u + k e, so H = k / (s^2 + c s + k) peaks above 1.
    F = np.array([[-0.3, 1.0], [-1.0, 0.0]])
    assert np.max(np.linalg.eigvals(F).real) < 0
    L = np.array([[-1.0]])
    E0 = np.zeros((2, 1))
    E0[1, 0] = 1.0
    Ef = np.zeros((2, 2))
    Ef[1, 0] = 1.0
    blocks = ClosedLoopFleet.from_blocks(L, [F] * 5, [(-1, E0)] + [(i, Ef) for i in range(4)],
                                         leader_states=("u",), follower_states=("u", "e_x"))
    res = string_stability(blocks)
    assert res.verified
    b, c = np.eye(2)[1], np.eye(2)[0]
    assert res.propagation_gain == pytest.approx(sweep_peak(F, b, c), rel=1e-3)
    assert res.propagation_gain > 1 and res.string_stable is False
    assert all(np.diff(res.per_follower) > 0)


def test_multi_axis_coupling_refused():
    E = np.eye(2)
    blocks = ClosedLoopFleet.from_blocks(-np.eye(2), [-np.eye(2)], [(-1, E)])
    with pytest.raises(CertificateError, match="rank-one"):
        l2_gain(blocks)
