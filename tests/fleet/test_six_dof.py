"""The 6DOF fleet on 3D straight level paths (issue 12 point 2): Prestero's REMUS 100."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from symform.fleet import FleetSpec, fixed_modes
from symform.fleet.vehicle import (
    ALONG_TRACK_OUTPUT,
    StraightPath,
    augment_formation_error,
    augment_path_following_3d,
    path_coordinates,
    path_following_model_3d,
)
from symform.symbolic.path_following import PATH_STATES_3D, linearized_path_rates_3d
from symform.vehicles import load

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
PLANT = ["u", "v", "w", "p", "q", "r", "x", "y", "z", "phi", "theta", "psi"]


@pytest.fixture(scope="module")
def remus():
    return load("remus100")


@pytest.fixture(scope="module")
def lin(remus):
    return augment_path_following_3d(remus, 1.5)


@pytest.fixture(scope="module")
def spec():
    return FleetSpec.from_toml(EXAMPLES / "remus100-fleet.toml")


def test_path_model_states_and_trim(lin):
    assert list(lin.states) == list(PATH_STATES_3D)
    assert list(lin.outputs) == list(PATH_STATES_3D) + [ALONG_TRACK_OUTPUT]
    trim = dict(zip(lin.trim.states, lin.trim.x))
    # on the path, at depth, steady: every rate of the path model vanishes
    np.testing.assert_allclose(lin.trim.x_dot, 0, atol=1e-10)
    assert trim["u"] == 1.5 and trim["d_perp"] == 0 and trim["d_z"] == 0
    # not level in body axes: pitch, angle of attack, roll from the propeller torque,
    # and the crab angle that cancels the sideslip's drift off the path
    assert trim["theta"] == pytest.approx(-0.0455, abs=5e-4)
    assert trim["phi"] == pytest.approx(-0.0954, abs=5e-4)
    assert abs(trim["theta_p"]) > 1e-5
    vz = -trim["u"] * math.sin(trim["theta"]) + math.cos(trim["theta"]) * (
        trim["v"] * math.sin(trim["phi"]) + trim["w"] * math.cos(trim["phi"]))
    assert abs(vz) < 1e-12


def test_path_rows_match_the_symbolic_linearization(lin):
    """The AD rows of d_perp, d_z, theta_p (and the s_dot output) equal the symbolic
    Jacobian of the 3D path rates evaluated at the trim."""
    trim = dict(zip(lin.trim.states, lin.trim.x))
    rows, columns, J = linearized_path_rates_3d(
        {k: trim[k] for k in ("u", "v", "w", "phi", "theta", "theta_p")})
    J = np.array(J, dtype=float)
    cols = [list(lin.states).index(c) for c in columns]
    A, C = np.asarray(lin.A), np.asarray(lin.C)
    for k, name in enumerate(rows):
        got = C[-1] if name == "s" else A[list(lin.states).index(name)]
        np.testing.assert_allclose(got[cols], J[k], atol=1e-12)
        assert not np.any(np.delete(got, cols))  # nothing on d_perp, d_z


def _plant_state(z, path):
    """Plant state of a path state vector ``z`` (PATH_STATES_3D order), along-track s = 0."""
    d = dict(zip(PATH_STATES_3D, z))
    cb, sb = math.cos(path.beta), math.sin(path.beta)
    lateral = path.offset + d["d_perp"]
    x, y = -sb * lateral, cb * lateral
    values = {**d, "x": x, "y": y, "z": path.depth + d["d_z"], "psi": d["theta_p"] + path.beta}
    return np.array([values[n] for n in PLANT])


def test_linearization_matches_finite_differences_of_the_12_state_plant(remus, lin):
    """Independent: central differences of the *12-state* plant's rates, mapped into
    path coordinates by hand, on a path at 0.7 rad and 20 m depth."""
    from symform.numeric import NumericModel

    plant = NumericModel(remus)
    path = StraightPath(beta=0.7, offset=40.0, depth=20.0)
    z0, u0 = np.asarray(lin.trim.x), np.asarray(lin.trim.u)
    cb, sb = math.cos(path.beta), math.sin(path.beta)

    def path_rates(z, u):
        f = dict(zip(PLANT, np.asarray(plant.evaluate(_plant_state(z, path), u)).ravel()))
        rates = {n: f[n] for n in PATH_STATES_3D[:8]}
        rates.update(theta_p=f["psi"], d_perp=-sb * f["x"] + cb * f["y"], d_z=f["z"])
        return np.array([rates[n] for n in PATH_STATES_3D]), cb * f["x"] + sb * f["y"]

    h = 1e-8  # q|q|, r|r| drag: smooth at 0 only within a small band
    A_fd, s_fd = np.zeros((11, 11)), np.zeros(11)
    for k in range(11):
        e = np.zeros(11)
        e[k] = h
        (fp, sp_), (fm, sm) = path_rates(z0 + e, u0), path_rates(z0 - e, u0)
        A_fd[:, k], s_fd[k] = (fp - fm) / (2 * h), (sp_ - sm) / (2 * h)
    B_fd = np.zeros((11, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        B_fd[:, j] = (path_rates(z0, u0 + e)[0] - path_rates(z0, u0 - e)[0]) / (2 * h)
    np.testing.assert_allclose(lin.A, A_fd, atol=1e-6)
    np.testing.assert_allclose(lin.B, B_fd, atol=1e-6)
    np.testing.assert_allclose(np.asarray(lin.C)[-1], s_fd, atol=1e-6)


def test_path_coordinates_invert_the_plant_state(lin):
    path = StraightPath(beta=-2.0, offset=-12.0, depth=7.5)
    z = np.array(lin.trim.x) + np.linspace(-0.3, 0.4, 11)
    got = path_coordinates(PLANT, _plant_state(z, path), path)
    np.testing.assert_allclose([got[n] for n in PATH_STATES_3D], z, atol=1e-12)
    assert got["s"] == pytest.approx(0.0, abs=1e-12)
    # heading wraps into [-pi, pi); a batch gives one row per vehicle and path
    x = _plant_state(z, path)
    x[PLANT.index("psi")] += 4 * math.pi
    batch = path_coordinates(PLANT, np.vstack([x, x]), [path, {"beta": -2.0, "offset": 0,
                                                              "depth": 7.5}])
    assert batch["theta_p"] == pytest.approx([z[8]] * 2)
    assert batch["d_perp"] == pytest.approx([z[9], z[9] - 12.0])


def test_six_dof_fleet_structure(spec, lin):
    fleet = spec.fleet()
    n = 11
    assert fleet.n_states == n + 2 * (n + 1)
    assert fleet.F.shape == (35, 35) and fleet.G.shape == (35, 9) and fleet.H.shape == (35, 35)
    assert fleet.lower_block_triangular
    names = fleet.state_names
    assert names[:n] == [f"{s}_0" for s in PATH_STATES_3D]
    assert fleet.followers[0].error_names == ("e_x",)
    # e_x_dot = s_dot_0 - s_dot_i: the along-track speed row (u_0 - u_i to 0.1 %)
    F = fleet.F.toarray()
    row = F[names.index("e_x_1")]
    s = np.asarray(lin.C)[-1]
    np.testing.assert_allclose(row[:n], s)
    np.testing.assert_allclose(row[n:2 * n], -s)
    assert row[names.index("u_1")] == pytest.approx(-1.0, abs=2e-3)
    assert not np.any(row[2 * n:])
    np.testing.assert_allclose(F[n:2 * n, n:2 * n], lin.A)


def test_fixed_modes_with_and_without_distance(spec):
    assert fixed_modes(spec.fleet()).modes.size == 0
    assert fixed_modes(spec.fleet(), method="rank").modes.size == 0
    blind = fixed_modes(spec.with_overrides(measure_distance=False).fleet())
    np.testing.assert_allclose(blind.modes, np.zeros(2), atol=1e-8)  # one zero per follower


def test_design_stabilizes_the_open_loop_unstable_remus(spec, lin):
    assert max(np.linalg.eigvals(lin.A).real) > 0.9      # yaw (+1.01 1/s in 6DOF)
    d = spec.design()
    assert d.closed_loop.is_stable()
    assert d.to_dict()["fleet_max_real_eigenvalue"] < -0.1


def test_composite_certificate_certifies(spec):
    from symform.certify.api import certify_spec

    cert = certify_spec(spec, method="composite")
    assert cert.certified and cert.decay_rate > 0.1


def test_paths_from_the_spec(spec):
    paths = spec.paths
    assert [(p.offset, p.depth) for p in paths] == [(0.0, 10.0), (40.0, 12.0), (80.0, 14.0)]
    assert all(p.depth == 0 for p in FleetSpec().paths)


def test_heterogeneous_6dof_fleet(remus):
    spec = FleetSpec.from_toml(EXAMPLES / "remus100-mixed-fleet.toml")
    models = spec.follower_models
    assert models[0] is spec.follower_model and models[1] is models[2]
    assert models[1].vehicle.name == "remus100-ballasted+path3d"
    assert not np.allclose(models[1].A, models[0].A)
    # each follower's own along-track row, the leader's row on the leader's states
    np.testing.assert_allclose(models[1].E, spec.follower_model.E)
    assert not np.allclose(models[1].D, models[0].D)
    d = spec.design()
    assert d.closed_loop.is_stable()
    gains = d.follower_gains
    assert not np.allclose(gains[0], gains[1])


def test_heterogeneous_chain_uses_each_source_s_own_along_track_row():
    ballasted = str(EXAMPLES / "remus100-ballasted.toml")
    spec = FleetSpec.from_dict({"fleet": {"topology": "chain"},
                                "vehicle": {"model": "remus100"},
                                "followers": [{"model": ballasted}, {"count": 1}]})
    fleet = spec.fleet()
    F, names = fleet.F.toarray(), fleet.state_names
    heavy, plain = spec.follower_models
    assert not np.allclose(heavy.D, plain.D)
    row = F[names.index("e_x_2")]   # follower 2 (remus100) regulates to follower 1 (ballasted)
    np.testing.assert_allclose(row[[names.index(f"{s}_1") for s in PATH_STATES_3D]],
                               -heavy.D[0])
    np.testing.assert_allclose(row[[names.index(f"{s}_2") for s in PATH_STATES_3D]],
                               plain.D[0])
    row = F[names.index("e_x_1")]   # follower 1 regulates to the leader
    np.testing.assert_allclose(row[:11], plain.E[0])


def test_path_model_for_a_planar_vehicle_is_refused():
    from symform.errors import ModelError

    with pytest.raises(ModelError, match="not a 6DOF model"):
        path_following_model_3d(load("remus100-3dof"))
    with pytest.raises(ModelError, match="only the along-track"):
        augment_formation_error(augment_path_following_3d(load("remus100"), 1.5), axis="y")
