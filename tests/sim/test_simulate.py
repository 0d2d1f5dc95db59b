"""Paper reproduction (Section IV), integrators, communication loss, results, bad input."""

import json
from dataclasses import replace

import numpy as np
import pytest

from symform._jsonutil import dumps
from symform.errors import SimulationError, SymformError
from symform.fleet.spec import FleetSpec
from symform.sim import (
    HybridGuidance,
    InitialEnvelope,
    VehiclePlant,
    sample_initial_state,
    simulate,
    simulate_spec,
)
from symform.vehicles import load

CONTRACT = {"final_formation_error", "final_cross_track_error",
            "max_abs_formation_error_last_60s"}


def _assert_converged(result, tol=0.1):
    d = result.to_dict()
    assert result.converged, d["message"]
    assert max(abs(v) for v in d["final_formation_error"]) < tol
    assert max(abs(v) for v in d["final_cross_track_error"]) < tol


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_paper_setup_converges_from_random_start(paper_spec, seed):
    result = simulate_spec(paper_spec, seed=seed)
    _assert_converged(result)
    d = result.to_dict()
    assert CONTRACT <= set(d)
    assert len(d["final_formation_error"]) == 2 and len(d["final_cross_track_error"]) == 3
    # The start really was inside the documented envelope, and far from the formation.
    assert max(abs(v) for v in d["initial_cross_track_error"]) <= 20.0 + 1e-9
    assert max(abs(v) for v in d["initial_heading_error_deg"]) <= 60.0 + 1e-9
    assert max(abs(v) for v in d["initial_formation_error"]) > 1.0


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3, 40))
def test_paper_setup_converges_many_seeds(paper_spec, seed):
    _assert_converged(simulate_spec(paper_spec, seed=seed))


def test_envelope_corners_converge(paper_guidance):
    """The worst corners of the +-20 m / +-60 deg envelope, every vehicle at once."""
    g = paper_guidance
    for c, a, h in [(20, 20, 60), (-20, -20, -60), (20, -20, -60), (-20, 20, 60)]:
        from symform.sim import initial_state

        X0 = initial_state(g, cross=np.full(3, float(c)), along=np.array([0.0, a, -a]),
                           heading=np.full(3, np.radians(h)))
        _assert_converged(simulate(g, X0))


def test_raw_linear_law_has_a_small_region_of_attraction(paper_spec):
    """Without the guidance saturation most starts in the envelope fail (the issue's finding)."""
    statuses = [simulate_spec(paper_spec, seed=s, saturate=False).status for s in range(4)]
    assert statuses.count("converged") <= 1, statuses
    # ... while near the formation the raw law is the same linear design and converges.
    small = InitialEnvelope(cross_track=1.0, along_track=1.0, heading_deg=3.0)
    _assert_converged(simulate_spec(paper_spec, seed=0, saturate=False, envelope=small))


def test_rk4_variants_agree_and_match_solve_ivp(paper_guidance):
    g = paper_guidance
    X0 = sample_initial_state(g, InitialEnvelope(), 4)
    a = simulate(g, X0, duration=40.0, dt=0.05, method="rk4", record_dt=1.0)
    b = simulate(g, X0, duration=40.0, dt=0.05, method="rk4-numpy", record_dt=1.0)
    np.testing.assert_allclose(a.X, b.X, rtol=1e-9, atol=1e-9)
    c = simulate(g, X0, duration=40.0, method="scipy", rtol=1e-9, atol=1e-9, record_dt=1.0)
    np.testing.assert_allclose(a.X, c.X, atol=2e-3)
    d = simulate(g, X0, duration=40.0, method="cvodes", rtol=1e-9, atol=1e-9, record_dt=1.0)
    np.testing.assert_allclose(d.X, c.X, atol=2e-3)


def test_compiled_dopri5_matches_solve_ivp_and_a_fine_rk4(paper_guidance):
    """The compiled adaptive step against SciPy's RK45 (same pair) and against RK4."""
    g = paper_guidance
    X0 = sample_initial_state(g, InitialEnvelope(), 4)
    a = simulate(g, X0, duration=60.0, method="dopri5", rtol=1e-9, atol=1e-9, record_dt=1.0)
    assert a.method == "dopri5"
    b = simulate(g, X0, duration=60.0, method="scipy", rtol=1e-9, atol=1e-9, record_dt=1.0)
    np.testing.assert_allclose(a.X, b.X, atol=1e-4)
    c = simulate(g, X0, duration=60.0, dt=0.01, method="rk4-numpy", record_dt=1.0)
    np.testing.assert_allclose(a.X, c.X, atol=1e-4)
    loose = simulate(g, X0, duration=60.0, method="dopri5", rtol=1e-3, atol=1e-3,
                     record_dt=1.0)
    err = np.abs(loose.X - c.X).max()
    assert 1e-5 < err < 1.0  # the tolerance is really used


def test_dopri5_comm_loss_switches_at_the_loss_time(paper_guidance):
    g = paper_guidance
    X0 = sample_initial_state(g, InitialEnvelope(), 2)
    a = simulate(g, X0, duration=80.0, method="dopri5", record_dt=1.0)
    b = simulate(g, X0, duration=80.0, method="dopri5", record_dt=1.0, comm_loss_at=30.5)
    before = a.t <= 30.0 + 1e-9
    np.testing.assert_array_equal(a.X[before], b.X[before])
    c = simulate(g, X0, duration=80.0, method="rk4-numpy", dt=0.01, record_dt=1.0,
                 comm_loss_at=30.5)
    np.testing.assert_allclose(b.X, c.X, atol=1e-3)
    assert not np.allclose(a.X[-1], b.X[-1])


def test_auto_integrates_large_fleets_adaptively():
    from symform.sim import guidance_for_spec
    from symform.sim.simulate import AUTO_ADAPTIVE_FROM

    g, _ = guidance_for_spec(FleetSpec().with_overrides(followers=AUTO_ADAPTIVE_FROM))
    X0 = sample_initial_state(g, InitialEnvelope(), 0)
    a = simulate(g, X0, duration=20.0, record_dt=1.0)
    assert a.method == "scipy"
    assert simulate_spec(FleetSpec(), seed=0, duration=10.0).method == "rk4"  # 3 vehicles
    b = simulate(g, X0, duration=20.0, dt=0.02, method="rk4-numpy", record_dt=1.0)
    np.testing.assert_allclose(a.X, b.X, atol=2e-3)


def test_step_halving_converges_at_fourth_order(paper_guidance):
    g = paper_guidance
    tiny = InitialEnvelope(cross_track=0.05, along_track=0.5, heading_deg=0.2)
    X0 = sample_initial_state(g, tiny, 1)  # small enough that the rudder never saturates
    ref = simulate(g, X0, duration=20.0, dt=0.0125, record_dt=20.0).X[-1]
    e1 = np.abs(simulate(g, X0, duration=20.0, dt=0.1, record_dt=20.0).X[-1] - ref).max()
    e2 = np.abs(simulate(g, X0, duration=20.0, dt=0.05, record_dt=20.0).X[-1] - ref).max()
    assert e1 / e2 > 12.0  # ~16 for a 4th-order method (no saturation hit here)


def test_comm_loss_after_convergence_keeps_formation(paper_spec):
    result = simulate_spec(paper_spec, seed=1, comm_loss_at=300.0)
    _assert_converged(result)
    assert result.to_dict()["comm_loss_at"] == 300.0


def test_comm_loss_from_start_followers_still_follow_paths(paper_spec):
    result = simulate_spec(paper_spec, seed=1, comm_loss_at=0.0)
    d = result.to_dict()
    assert max(abs(v) for v in d["final_cross_track_error"]) < 0.1
    # No formation-error feedback: the along-track offsets are never corrected.
    assert max(abs(v) for v in d["final_formation_error"]) > 1.0
    assert not result.converged
    # Every vehicle ends at the trim speed (the leader-speed feed is gone too).
    np.testing.assert_allclose(result.X[-1, 0, :], 1.5, atol=1e-6)


def test_comm_loss_mid_transient_changes_only_after_the_loss(paper_spec):
    a = simulate_spec(paper_spec, seed=2, duration=100.0)
    b = simulate_spec(paper_spec, seed=2, duration=100.0, comm_loss_at=30.0)
    before = a.t <= 30.0 - 1e-9
    np.testing.assert_array_equal(a.X[before], b.X[before])
    assert not np.allclose(a.X[-1], b.X[-1])


def test_result_is_deterministic_and_tidy(paper_spec, tmp_path):
    a = simulate_spec(paper_spec, seed=3, duration=30.0)
    b = simulate_spec(paper_spec, seed=3, duration=30.0)
    assert dumps(a) == dumps(b)
    json.loads(dumps(a))
    rows = a.table()
    assert len(rows) == len(a.t) * 3
    assert {"time", "vehicle", "x", "y", "psi", "u", "cross_track_error",
            "formation_error", "thrust", "rudder"} <= set(rows[0])
    assert rows[0]["formation_error"] is None and rows[1]["formation_error"] is not None
    assert "status" in a.format_table()
    f1 = a.plot(tmp_path / "one" / "fig")
    f2 = b.plot(tmp_path / "two" / "fig")
    assert sorted(p.name for p in f1) == ["fig-formation-errors.png", "fig-formation-errors.svg",
                                          "fig-trajectories.png", "fig-trajectories.svg"]
    for p, q in zip(f1, f2):
        assert p.read_bytes() == q.read_bytes()


def test_inputs_respect_saturation(paper_spec):
    r = simulate_spec(paper_spec, seed=0, duration=60.0)
    plant = VehiclePlant(load("paper-remus-3dof"))
    assert np.all(r.U[:, 1, :] <= plant.upper[1] + 1e-12)
    assert np.all(r.U[:, 1, :] >= plant.lower[1] - 1e-12)
    assert np.isclose(np.abs(r.U[:, 1, :]).max(), plant.upper[1])  # the rudder saturated


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("kwargs, match", [
    ({"duration": -1.0}, "duration"),
    ({"duration": 0.0}, "duration"),
    ({"dt": -0.1}, "time step"),
    ({"dt": float("nan")}, "time step"),
    ({"dt": 1000.0}, "exceeds the duration"),
    ({"seed": 1.5}, "seed"),
    ({"seed": "3"}, "seed"),
    ({"seed": True}, "seed"),
    ({"seed": -1}, "seed"),
    ({"comm_loss_at": -5.0}, "communication-loss"),
])
def test_bad_input_is_a_simulation_error(paper_spec, kwargs, match):
    with pytest.raises(SimulationError, match=match) as exc:
        simulate_spec(paper_spec, **kwargs)
    assert "\n" not in str(exc.value)
    assert isinstance(exc.value, SymformError)


def test_unknown_method(paper_guidance):
    X0 = sample_initial_state(paper_guidance, InitialEnvelope(), 0)
    with pytest.raises(SimulationError, match="method"):
        simulate(paper_guidance, X0, method="euler")
    with pytest.raises(SimulationError, match="shape"):
        simulate(paper_guidance, X0[:, :2])


@pytest.mark.parametrize("followers, method", [(2, "rk4"), (12, "scipy")])
def test_unstable_spec_is_simulated_and_reported(followers, method):
    spec = FleetSpec().with_overrides(
        followers=followers,
        follower_gain=[[30.0, 0, 0, 0, 0, 1.0], [0, -1.27, 1.46, 3.04, 1.0, 0]])
    r = simulate_spec(spec, seed=0, duration=300.0)
    assert r.method == method  # both branches of method="auto"
    d = r.to_dict()
    assert d["diverged"] and not d["converged"] and d["status"] == "diverged"
    assert "unstable" in d["message"]
    assert d["design"]["stable"] is False and d["design"]["fleet_max_real_eigenvalue"] > 0
    json.loads(dumps(r))


def test_overflow_is_detected_not_raised(paper_guidance):
    """Without input bounds an unstable loop grows without limit: stopped and reported."""
    g = paper_guidance
    model = replace(load("paper-remus-3dof"), input_bounds={})
    plant = VehiclePlant(model)
    K = g.gains[1].copy()
    K[0, 0] = 30.0  # positive speed feedback: u grows exponentially
    bad = HybridGuidance.build(plant, 1.5, g.gains[0, :, :5], [K, K])
    X0 = sample_initial_state(bad, InitialEnvelope(), 0)
    for method in ("rk4", "rk4-numpy", "dopri5"):
        r = simulate(bad, X0, duration=600.0, method=method)
        d = r.to_dict()
        assert d["diverged"] and d["diverged_at"] is not None and d["diverged_at"] < 600
        assert "overflowed" in d["message"]
        json.loads(dumps(r))


def test_remus100_3dof_also_converges():
    r = simulate_spec(FleetSpec().with_overrides(model="remus100-3dof"), seed=0)
    _assert_converged(r)


def test_6dof_model_simulates_with_depth_errors():
    r = simulate_spec(FleetSpec().with_overrides(model="remus100", path_depth=10.0), seed=0)
    d = r.to_dict()
    assert d["converged"], d["message"]
    assert len(d["final_depth_error"]) == r.n_vehicles
    assert r.X.shape[1] == 12


def test_recorded_errors_and_inputs_are_the_law_at_each_sample(paper_guidance, paper_spec):
    """The vectorized post-processing equals the per-sample guidance law."""
    g = paper_guidance
    r = simulate_spec(paper_spec, seed=1, comm_loss_at=100.0, duration=200.0)
    for k in range(0, len(r.t), 37):
        comm = 1.0 if r.t[k] < 100.0 else 0.0
        np.testing.assert_array_equal(r.U[k], g.plant.saturate(np.asarray(g.control(r.X[k],
                                                                                     comm))))
        along, cross, theta = g.path_errors(r.X[k])
        np.testing.assert_array_equal(r.cross_track_error[k], cross)
        np.testing.assert_array_equal(r.heading_error[k], theta)
        np.testing.assert_array_equal(r.formation_error[k], g.formation_error(along)[1:])


@pytest.mark.parametrize("option", ["rtol", "atol"])
def test_non_positive_tolerance_is_a_clear_error(option):
    from symform.errors import SimulationError
    from symform.fleet import FleetSpec
    from symform.sim import simulate_spec

    with pytest.raises(SimulationError, match=option):
        simulate_spec(FleetSpec.from_cli(), duration=10.0, method="scipy", **{option: -1.0})


def test_jit_artefacts_stay_out_of_the_working_directory(tmp_path, monkeypatch):
    import casadi as ca

    from symform.numeric.compiled import jit_options

    monkeypatch.chdir(tmp_path)
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [x * x], jit_options())
    assert float(f(3.0)) == 9.0
    assert list(tmp_path.iterdir()) == []
