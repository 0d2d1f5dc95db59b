"""Nonlinear 6DOF fleet simulation: Prestero's REMUS 100 under the 3D hybrid guidance."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from symform.fleet.spec import FleetSpec
from symform.sim import guidance_for_spec, simulate_spec
from symform.sim.guidance import wrap_angle

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
REMUS_FLEET = EXAMPLES / "remus100-fleet.toml"
MIXED_FLEET = EXAMPLES / "remus100-mixed-fleet.toml"


@pytest.fixture(scope="module")
def remus_spec():
    return FleetSpec.from_toml(REMUS_FLEET)


@pytest.fixture(scope="module")
def remus_guidance(remus_spec):
    return guidance_for_spec(remus_spec)[0]


def _assert_converged_3d(r):
    d = r.to_dict()
    assert d["converged"], d["message"]
    for key in ("final_formation_error", "final_cross_track_error", "final_depth_error"):
        assert np.all(np.abs(d[key]) < 0.1), (key, d[key])
    i_phi, i_theta = r.state_names.index("phi"), r.state_names.index("theta")
    assert np.abs(r.X[:, i_phi]).max() < np.radians(45)  # roll bounded
    assert np.abs(r.X[:, i_theta]).max() < np.radians(45)  # pitch bounded
    return d


def _formula(g, X, comm):
    """mu = mu_trim + K zeta of every vehicle, written out independently of CasADi."""
    p = g.plant
    col = {n: X[p.index(n)] for n in p.states}
    out = []
    for i in range(g.n_vehicles):
        ref = g.reference[i]
        trim = g.path_trim[i]
        body = [col[n][i] - trim[j] for j, n in enumerate(("u", "v", "w", "p", "q", "r",
                                                             "phi", "theta"))]
        if g.leader_speed_feedforward and ref != i:
            body[0] -= comm * (col["u"][ref] - g.path_trim[ref, 0])
        e = 0.0 if ref == i else col["x"][ref] - g.desired_distance - col["x"][i]
        d = col["y"][i] - g.path_offset[i]
        z = col["z"][i] - g.path_depth[i]
        zeta = body + [wrap_angle(col["psi"][i] - trim[8]),
                       np.clip(d, -g.cross_track_limit[i], g.cross_track_limit[i]),
                       np.clip(z, -g.depth_limit[i], g.depth_limit[i]),
                       comm * np.clip(e, -g.along_track_limit[i], g.along_track_limit[i])]
        out.append(g.input_trim[i] + g.gains[i] @ np.array(zeta))
    return np.array(out).T


def test_6dof_law_is_the_explicit_formula(remus_guidance):
    g = remus_guidance
    rng = np.random.default_rng(5)
    for _ in range(3):
        n = g.n_vehicles
        X = g.initial_state(rng.uniform(-30, 30, n), rng.uniform(-30, 30, n),
                            rng.uniform(-8, 8, n), rng.uniform(-4, 4, n),
                            pitch=rng.uniform(-0.3, 0.3, n))
        X[:6] += rng.uniform(-0.2, 0.2, (6, n))
        for comm in (1.0, 0.0):
            np.testing.assert_allclose(g.control(X, comm), _formula(g, X, comm), rtol=1e-12,
                                       atol=1e-12)


def test_guidance_limits_are_derived_from_the_linear_loop(remus_guidance):
    g = remus_guidance
    assert np.all(np.isfinite(g.cross_track_limit)) and np.all(g.cross_track_limit > 0)
    assert np.all(np.isfinite(g.depth_limit)) and np.all(g.depth_limit > 0)
    assert np.isinf(g.along_track_limit[0]) and np.isfinite(g.along_track_limit[1])


def test_equilibrium_is_a_fixed_point_of_the_nonlinear_loop(remus_guidance):
    g = remus_guidance
    X = g.equilibrium()
    Xdot = g.closed_loop(X, 1.0)
    rates = [g.plant.index(n) for n in g.plant.states if n not in ("x",)]
    assert np.abs(Xdot[rates]).max() < 1e-12
    np.testing.assert_allclose(Xdot[g.plant.index("x")], Xdot[g.plant.index("x"), 0])


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_random_initial_conditions_converge(remus_spec, seed):
    r = simulate_spec(remus_spec, seed=seed)
    d = _assert_converged_3d(r)
    init = np.abs(d["initial_cross_track_error"]).max(), np.abs(d["initial_depth_error"]).max()
    assert init[0] <= 20.0 and init[1] <= 5.0
    assert r.X.shape[1] == 12 and r.depth_error.shape == r.cross_track_error.shape


def test_comm_loss_keeps_paths_and_depths(remus_spec):
    on = simulate_spec(remus_spec, seed=4, duration=400.0)
    lost = simulate_spec(remus_spec, seed=4, duration=400.0, comm_loss_at=20.0)
    assert lost.comm_loss_at == 20.0
    assert np.all(np.abs(lost.final_cross_track_error) < 0.1)
    assert np.all(np.abs(lost.final_depth_error) < 0.1)
    # without the broadcast the followers no longer close their formation error
    assert np.abs(lost.final_formation_error).max() > 1.0
    assert np.abs(on.final_formation_error).max() < 0.1


def test_heterogeneous_fleet_simulates_each_follower_with_its_own_model():
    spec = FleetSpec.from_toml(MIXED_FLEET)
    g, _ = guidance_for_spec(spec)
    assert [p.name for p in g.plants] == ["remus100", "remus100-ballasted"]
    assert list(g.model_index) == [0, 0, 1, 1]
    assert not np.allclose(g.input_trim[1], g.input_trim[2])
    X = g.equilibrium()
    # each vehicle at its own trim: no acceleration (its own model and trim input)
    body = [g.plant.index(n) for n in ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi")]
    assert np.abs(g.closed_loop(X, 1.0)[body]).max() < 1e-12
    r = simulate_spec(spec, seed=1)
    _assert_converged_3d(r)


def test_cli_simulates_the_6dof_fleet_with_depth_errors():
    out = subprocess.run([sys.executable, "-m", "symform", "simulate", "--spec",
                          str(REMUS_FLEET), "--json", "--duration", "600", "--seed", "2"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["converged"] and len(d["final_depth_error"]) == 3
    assert len(d["final_cross_track_error"]) == 3 and len(d["final_formation_error"]) == 2


def test_6dof_figures_are_written(remus_spec, tmp_path):
    r = simulate_spec(remus_spec, seed=0, duration=100.0, comm_loss_at=50.0)
    files = r.plot(tmp_path / "run")
    assert sorted(f.name for f in files) == ["run-errors.png", "run-errors.svg",
                                             "run-trajectories.png", "run-trajectories.svg"]
    assert all(f.stat().st_size > 1000 for f in files)


def test_region_of_attraction_6dof_small_grid(remus_spec, tmp_path):
    from symform.sim.six_dof import region_of_attraction_6dof

    roa = region_of_attraction_6dof(remus_spec, lateral=(0, 30), heading_deg=(60,),
                                    depth=(5,), pitch_deg=(-20, 20), duration=600.0)
    d = roa.to_dict()
    assert d["planes"]["lateral x heading"]["converged"] == [[1], [1]]
    assert d["planes"]["depth x pitch"]["converged"] == [[1, 1]]
    raw = region_of_attraction_6dof(remus_spec, lateral=(40,), heading_deg=(0,), depth=(0,),
                                    pitch_deg=(0,), duration=600.0, saturate=False)
    assert raw.saturate is False and "fraction converged" in raw.to_markdown()
    files = roa.plot(tmp_path / "roa")
    assert [f.suffix for f in files] == [".png", ".svg"]


def test_six_dof_example_for_the_report(tmp_path):
    from symform.sim.six_dof import six_dof_example

    ex = six_dof_example(tmp_path, seed=0, roa=False)
    assert ex["result"].converged and ex["comm_loss"].comm_loss_at == 300.0
    assert max(ex["linearization_error"].values()) < 1e-9
    assert len(ex["figures"]) == 8 and all(p.exists() for p in ex["figures"])


def test_6dof_region_of_attraction_refuses_a_planar_spec():
    from symform.errors import SimulationError
    from symform.sim.six_dof import region_of_attraction_6dof

    with pytest.raises(SimulationError, match="6DOF"):
        region_of_attraction_6dof(FleetSpec())


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(4, 40))
def test_more_seeds_converge(remus_spec, seed):
    _assert_converged_3d(simulate_spec(remus_spec, seed=seed))


@pytest.mark.slow
def test_envelope_corners_converge(remus_guidance):
    import itertools

    from symform.sim import simulate

    g = remus_guidance
    zero = np.zeros(g.n_vehicles)
    for c, a, d, h in itertools.product((-20, 20), (-20, 20), (-5, 5), (-60, 60)):
        X0 = g.initial_state(zero + c, np.array([a, -a, a]), zero + d, zero + np.radians(h))
        r = simulate(g, X0, duration=600.0)
        assert r.converged, (c, a, d, h, r.message)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(5))
def test_chain_and_mixed_fleets_converge(remus_spec, seed):
    _assert_converged_3d(simulate_spec(remus_spec.with_overrides(topology="chain"), seed=seed))
    _assert_converged_3d(simulate_spec(FleetSpec.from_toml(MIXED_FLEET), seed=seed))


def test_6dof_table_shows_the_depth_errors(remus_spec):
    text = simulate_spec(remus_spec, seed=0, duration=50.0).format_table()
    assert "depth (m)" in text.splitlines()[3]
    planar = simulate_spec(FleetSpec(), seed=0, duration=50.0).format_table()
    assert "depth" not in planar
