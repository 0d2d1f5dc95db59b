"""Design interop: python-control's ``u = -K x`` convention, the closed loop as a
StateSpace, and the dict/JSON round trip."""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from symform.fleet import Design, Fleet, design, paper_leader_follower


def assert_same_spectrum(a, b, tol):
    """Equal multisets of eigenvalues (matched one to one; sorting splits near-ties)."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape
    rows, cols = linear_sum_assignment(np.abs(a[:, None] - b[None, :]))
    assert np.max(np.abs(a[rows] - b[cols])) <= tol * max(1.0, np.max(np.abs(b)))


@pytest.fixture(scope="module")
def paper():
    lead, fol = paper_leader_follower()
    fleet = Fleet.leader_follower(lead, fol, 2)
    return fleet, design(fleet)


def test_control_lqr_gives_the_control_gains(paper):
    fleet, d = paper
    gains = d.control_gains()
    block = fleet.followers[0]
    K, _, _ = control.lqr(block.A_aug, block.B_aug, np.eye(block.size), np.eye(block.m))
    np.testing.assert_allclose(gains["follower"]["K"], K, atol=1e-9)
    np.testing.assert_allclose(gains["follower"]["K"], -d.follower_gains[0], rtol=0, atol=0)
    assert gains["follower"]["states"] == ["u", "v", "r", "theta_p", "d_perp", "e_x"]
    assert gains["follower"]["inputs"] == ["thrust", "rudder"]
    L = fleet.leader
    K0, _, _ = control.lqr(L.A, L.B, np.eye(L.n), np.eye(L.m))
    np.testing.assert_allclose(gains["leader"]["K"], K0, atol=1e-9)
    assert gains["followers"][0]["members"] == [0, 1]
    assert "K_ctrl = -K" in gains["convention"]


def test_to_control_poles_are_the_closed_loop_eigenvalues(paper):
    _, d = paper
    sys = d.to_control()
    assert sys.nstates == 17 and sys.state_labels[0] == "u_0" and sys.state_labels[-1] == "e_x_2"
    assert_same_spectrum(sys.poles(), d.eigenvalues(), 1e-8)


def test_dict_round_trip_keeps_the_gains_and_eigenvalues(paper):
    fleet, d = paper
    saved = d.to_dict()
    again = Design.from_dict(saved, fleet)
    # the gains are saved to 12 significant digits and come back as saved
    assert again.to_dict()["leader"]["K"] == saved["leader"]["K"]
    assert again.to_dict()["followers"] == [
        {**f, "closed_loop_eigenvalues": again.to_dict()["followers"][0][
            "closed_loop_eigenvalues"]} for f in saved["followers"]]
    np.testing.assert_allclose(again.leader_gain, d.leader_gain, rtol=1e-11, atol=1e-15)
    assert_same_spectrum(again.eigenvalues(), d.eigenvalues(), 1e-9)
    assert again.source == d.source and again.care_solves == d.care_solves
    # and from then on the round trip is exact
    assert Design.from_dict(again.to_dict(), fleet).to_dict() == again.to_dict()


def test_json_round_trip_and_file(paper, tmp_path):
    fleet, d = paper
    text = d.to_json()
    again = Design.from_json(text, fleet)
    path = tmp_path / "design.json"
    path.write_text(text)
    from_file = Design.from_json(path, fleet)
    assert from_file.to_dict() == again.to_dict()
    assert again.to_dict()["stable"] is True


def test_a_heterogeneous_design_keeps_each_followers_gain():
    lead, fol = paper_leader_follower()
    lead2, fol2 = paper_leader_follower(speed=1.0)
    fleet = Fleet.leader_follower(lead, [fol, fol2, fol], topology="chain")
    d = design(fleet)
    again = Design.from_dict(d.to_dict(), fleet)
    for a, b in zip(again.follower_gains, d.follower_gains):
        np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-14)
    assert again.follower_gains[0] is again.follower_gains[2]


def test_leader_speed_feedforward_survives_the_round_trip(paper):
    fleet, _ = paper
    d = design(fleet, leader_speed_feedforward=True)
    again = Design.from_dict(d.to_dict(), fleet)
    assert again.leader_speed_feedforward
    np.testing.assert_allclose(again.closed_loop.dense(), d.closed_loop.dense(), atol=1e-10)
