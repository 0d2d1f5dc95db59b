"""The sampled, delayed, lossy broadcast link and the rate x loss sweep."""

import numpy as np
import pytest

from symform.fleet.spec import FleetSpec
from symform.sim.broadcast import BroadcastLink, DenseTrajectory
from symform.sim.structured import broadcast_sweep, simulate_spec_structured

SPEC = FleetSpec(followers=3)


def _final(link, duration=200.0, **options):
    r = simulate_spec_structured(SPEC, seed=0, duration=duration, link=link, **options)
    return np.abs(r.final_formation_error).max(), r


def test_a_fast_link_is_the_continuous_one_up_to_the_hold_lag():
    cont, _ = _final(None)
    assert cont < 1e-3
    # a held value is on average half a period old: the steady lag is speed / (2 rate)
    for rate in (20.0, 5.0):
        lag, r = _final(BroadcastLink(rate=rate))
        assert lag == pytest.approx(1.5 / (2 * rate), rel=0.02)
        assert r.to_dict()["link"]["rate"] == rate


def test_delay_adds_speed_times_delay_to_the_lag():
    base, _ = _final(BroadcastLink(rate=1.0))
    delayed, _ = _final(BroadcastLink(rate=1.0, delay=4.0))
    assert delayed - base == pytest.approx(1.5 * 4.0, rel=0.01)


def test_packet_loss_is_seeded_and_independent_of_the_chunks():
    link = BroadcastLink(rate=2.0, packet_loss=0.5, seed=7)
    a, ra = _final(link, chunk_size=1)
    b, rb = _final(link, chunk_size=3)
    # the same losses whatever the chunks: equal to the integrators' tolerance
    np.testing.assert_allclose(ra.final_formation_error, rb.final_formation_error, atol=1e-4)
    c, _ = _final(BroadcastLink(rate=2.0, packet_loss=0.5, seed=8))
    assert c != pytest.approx(a, abs=1e-2)
    lossless, _ = _final(BroadcastLink(rate=2.0))
    assert a > lossless


def test_received_packets_follow_the_loss_probability():
    link = BroadcastLink(rate=1.0, packet_loss=0.3, seed=1)
    got = link.received(np.arange(1, 201), 500)
    assert got.shape == (200, 500)
    assert got.mean() == pytest.approx(0.7, abs=0.01)
    np.testing.assert_array_equal(link.received(np.array([5, 6]), 500), got[4:6])
    assert link.send_times(10.0).tolist() == list(np.arange(11.0))
    assert BroadcastLink(rate=1.0, delay=2.5).send_times(10.0).tolist() == list(range(8))


def test_until_the_first_packet_the_follower_only_follows_its_path():
    # the first packet arrives 1 s before the end: the run is nearly one without broadcast
    late, r_late = _final(BroadcastLink(rate=1.0, delay=99.0), duration=100.0)
    lost, r_lost = _final(None, duration=100.0, comm_loss_at=0.0)
    prompt, _ = _final(BroadcastLink(rate=1.0, delay=1.0), duration=100.0)
    assert late == pytest.approx(lost, abs=0.5)
    assert late > 3 * prompt


def test_dense_trajectory_is_the_rk45_interpolant():
    traj = DenseTrajectory(1)
    traj.add(0.0, 2.0, np.array([1.0]), np.array([[0.5, 0.0, 0.0, 0.0]]))
    traj.add(2.0, 1.0, np.array([2.0]), np.array([[0.0, 1.0, 0.0, 0.0]]))
    assert traj(1.0)[0] == pytest.approx(1.0 + 2.0 * 0.5 * 0.5)
    assert traj(2.5)[0] == pytest.approx(2.0 + 0.25)
    assert traj.end == 3.0


def test_broadcast_sweep_reports_each_cell():
    rows = broadcast_sweep(SPEC, [10.0, 0.2], [0.0, 0.9], duration=200.0)
    assert [(r["rate"], r["packet_loss"]) for r in rows] == [(10.0, 0.0), (10.0, 0.9),
                                                           (0.2, 0.0), (0.2, 0.9)]
    fast, _, _, slow_lossy = rows
    assert fast["final_formation_error"] < slow_lossy["final_formation_error"]
    assert {"converged", "diverged", "status", "peak_formation_error",
            "max_abs_formation_error_last_60s"} <= set(fast)
