"""The TOML fleet spec: defaults, files, overrides and one-line errors."""

from __future__ import annotations

import numpy as np
import pytest

from symform.errors import SpecError
from symform.fleet import FleetSpec, fixed_modes
from tests.fleet.conftest import A24, B24


def write(tmp_path, text, name="fleet.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_defaults_reproduce_the_paper():
    spec = FleetSpec.from_cli()
    assert (spec.followers, spec.topology, spec.measure_distance) == (2, "star", True)
    assert (spec.desired_distance, spec.path_spacing, spec.speed) == (10.0, 40.0, 1.5)
    assert spec.model == "paper-remus-3dof" and spec.Q == spec.R == "identity"
    lead, fol = spec.leader_model, spec.follower_model
    np.testing.assert_allclose(lead.A, A24, atol=5e-3)   # Eq 24, derived
    np.testing.assert_allclose(lead.B, B24, atol=5e-3)
    np.testing.assert_allclose(fol.D, [[-1, 0, 0, 0, 0]])
    fleet = spec.fleet()
    assert fleet.n_states == 17 and fleet is spec.fleet()
    d = spec.design()
    assert d.closed_loop.is_stable()


def test_file_and_overrides(tmp_path):
    path = write(tmp_path, """
[fleet]
followers = 4
topology = "chain"
measure_distance = false
desired_distance = 12.5
path_spacing = 30

[vehicle]
speed = 1.5

[design]
Q = { leader = [1, 1, 1, 1, 1], follower = [1, 1, 1, 1, 1, 5] }
R = [2, 2]
""")
    spec = FleetSpec.from_cli(spec_path=path)
    assert (spec.followers, spec.topology, spec.measure_distance) == (4, "chain", False)
    assert spec.path_spacing == 30.0 and spec.desired_distance == 12.5
    assert fixed_modes(spec.fleet()).modes.size == 4
    over = FleetSpec.from_cli(spec_path=path, followers=2, measure_distance=True, topology="star")
    assert (over.followers, over.topology, over.measure_distance) == (2, "star", True)
    assert over.design().care_solves == 2


def test_explicit_gains_in_spec(tmp_path):
    base = FleetSpec.from_cli().design()
    rows = lambda M: "[" + ", ".join("[" + ", ".join(repr(float(v)) for v in r) + "]"  # noqa: E731
                                     for r in M) + "]"
    path = write(tmp_path, f"""
[design]
leader_gain = {rows(base.leader_gain)}
follower_gain = {rows(base.follower_gains[0])}
""")
    d = FleetSpec.from_cli(spec_path=path).design()
    assert d.care_solves == 0
    np.testing.assert_allclose(d.eigenvalues(), base.eigenvalues(), atol=1e-12)


@pytest.mark.parametrize("text, pattern", [
    ("[fleet]\nfollowers = 0\n", r"\[fleet\] followers = 0: a fleet needs at least one"),
    ("[fleet]\nfollowers = -3\n", r"followers = -3"),
    ("[fleet]\nfollowers = \"two\"\n", r"followers = 'two': must be an integer"),
    ("[fleet]\nfollowers = 2.0\n", r"followers = 2.0: must be an integer"),
    ("[fleet]\ntopology = \"ring\"\n", r"topology = 'ring': unknown topology"),
    ("[fleet]\nmeasure_distance = \"yes\"\n", r"measure_distance = 'yes': must be true or false"),
    ("[fleet]\nleaders = 2\n", r"unknown key 'leaders' in \[fleet\]"),
    ("[fleets]\nfollowers = 2\n", r"unknown table \[fleets\]"),
    ("[vehicle]\nspeed = -1.0\n", r"speed = -1.0: must be positive"),
    ("[fleet]\npath_spacing = nan\n", r"path_spacing = nan: must be a finite number"),
    ("[design]\nQ = true\n", r"\[design\] Q = True"),
    ("[design]\nQ = { leader = 1, boss = 2 }\n", r"unknown sub-key 'boss'"),
    ("[design]\nleader_gain = 3\n", r"leader_gain = 3: must be a matrix"),
    ("fleet = 3\n", r"fleet must be a table"),
    ("[fleet\nfollowers = 2\n", r"malformed TOML"),
])
def test_bad_spec_is_one_line_naming_key_and_file(tmp_path, text, pattern):
    path = write(tmp_path, text)
    with pytest.raises(SpecError, match=pattern) as exc:
        FleetSpec.from_cli(spec_path=path)
    message = str(exc.value)
    assert str(path) in message and "\n" not in message


def test_missing_file(tmp_path):
    with pytest.raises(SpecError, match="does not exist"):
        FleetSpec.from_cli(spec_path=tmp_path / "nope.toml")


@pytest.mark.parametrize("kwargs, pattern", [
    ({"followers": 0}, r"command line: \[fleet\] followers = 0"),
    ({"followers": -2}, "followers = -2"),
    ({"topology": "mesh"}, "unknown topology"),
])
def test_bad_overrides(kwargs, pattern):
    with pytest.raises(SpecError, match=pattern):
        FleetSpec.from_cli(**kwargs)


def test_bad_weights_reach_design_as_spec_errors(tmp_path):
    path = write(tmp_path, "[design]\nQ = [[1, 0], [0, -1]]\n")
    with pytest.raises(SpecError, match=r"fleet.toml: \[design\] Q for the leader is 2x2"):
        FleetSpec.from_cli(spec_path=path).design()
    path = write(tmp_path, "[design]\nQ = [1, 1, 1, 1, 1, 1]\n")
    with pytest.raises(SpecError, match=r"needs 5; one weight is shared .* \{leader = \.\.\."):
        FleetSpec.from_cli(spec_path=path).design()
    path = write(tmp_path, "[design]\nR = [[1, 0], [0, -1]]\n")
    with pytest.raises(SpecError, match="R for the leader is not positive definite"):
        FleetSpec.from_cli(spec_path=path).design()


def test_user_vehicle_toml_relative_to_spec(tmp_path):
    """``[vehicle] model`` may be a vehicle TOML path, relative to the spec file."""
    from importlib.resources import files

    source = files("symform.vehicles") / "data" / "paper-remus-3dof.toml"
    (tmp_path / "boats").mkdir()
    (tmp_path / "boats" / "mine.toml").write_text(source.read_text())
    path = write(tmp_path, '[vehicle]\nmodel = "boats/mine.toml"\nspeed = 1.5\n')
    spec = FleetSpec.from_cli(spec_path=path)
    assert spec.model == str(tmp_path / "boats" / "mine.toml")
    np.testing.assert_allclose(spec.leader_model.A, FleetSpec().leader_model.A)


def test_other_speed_changes_the_derived_model():
    """The models are derived at the spec's speed (Eq 23: d_perp_dot = v + U theta)."""
    spec = FleetSpec().with_overrides(speed=2.0)
    lead = spec.leader_model
    k_dperp, k_theta = lead.states.index("d_perp"), lead.states.index("theta_p")
    assert lead.A[k_dperp, k_theta] == pytest.approx(2.0)


def test_6dof_model_follows_3d_paths_with_along_track_error():
    """remus100 (6DOF): x y z psi -> theta_p d_perp d_z (3D path following), e = e_x."""
    spec = FleetSpec().with_overrides(model="remus100")
    lin = spec.leader_model
    assert set(spec.vehicle_model.states) - set(lin.states) == {"x", "y", "z", "psi"}
    assert list(lin.states) == ["u", "v", "w", "p", "q", "r", "phi", "theta", "theta_p",
                                "d_perp", "d_z"]
    assert list(lin.outputs) == list(lin.states) + ["s_dot"] and lin.C.shape == (12, 11)
    assert lin.D.shape == (12, 3) and lin.trim.u.shape == (3,)
    assert spec.is_6dof and not FleetSpec().is_6dof
    fleet = spec.fleet()
    assert fleet.followers[0].error_names == ("e_x",)
    assert fleet.n_states == 11 + 2 * 12
    F = fleet.F.toarray()
    np.testing.assert_allclose(F[11:22, 11:22], lin.A)   # follower 1's own block is the model
    assert fixed_modes(fleet).modes.size == 0
    assert fixed_modes(fleet, method="rank").modes.size == 0
    # No stable fixed roll mode either, and not by a tolerance accident: every mode of the
    # REMUS 100 (roll included: propeller torque Kprop and, through the CG offset zg in M,
    # the rudder) passes the PBH test by a wide margin (smallest singular value >> 1e-8).
    for lam in np.linalg.eigvals(lin.A):
        pbh = np.hstack([lin.A - lam * np.eye(11), lin.B])
        assert np.linalg.svd(pbh, compute_uv=False)[-1] > 0.05
    d = spec.design()
    assert d.closed_loop.is_stable()
    assert fixed_modes(spec.with_overrides(measure_distance=False).fleet()).modes.size == 2


def test_unknown_vehicle_names_spec_and_key(tmp_path):
    path = write(tmp_path, '[vehicle]\nmodel = "nosuch"\n')
    with pytest.raises(SpecError, match=r"\[vehicle\] model = 'nosuch': unknown vehicle") as exc:
        FleetSpec.from_cli(spec_path=path).fleet()
    assert str(path) in str(exc.value)


# --------------------------------------------------------------------------- [[followers]]
HETEROGENEOUS = """
[fleet]
topology = "chain"

[[followers]]
speed = 1.3

[[followers]]
model = "remus100-3dof"
count = 2
Q = [1, 1, 1, 1, 1, 10]

[[followers]]
speed = 1.7
R = [2, 2]
"""


def test_heterogeneous_followers_table(tmp_path):
    """[[followers]]: each entry its own model/speed/weights; count repeats it."""
    import control

    from symform import vehicles
    from symform.fleet.vehicle import augment_formation_error, augment_path_following

    spec = FleetSpec.from_cli(spec_path=write(tmp_path, HETEROGENEOUS))
    assert spec.followers == 4 and spec.heterogeneous
    fleet = spec.fleet()
    assert len(fleet.distinct_followers) == 3
    assert fleet.followers[1] is fleet.followers[2]
    F = fleet.F.toarray()
    names = fleet.state_names
    for i, u in ((1, 1.3), (2, 1.5), (3, 1.5), (4, 1.7)):   # Eq 23: d_perp' = v + U theta
        assert F[names.index(f"d_perp_{i}"), names.index(f"theta_p_{i}")] == pytest.approx(u)
    remus = augment_formation_error(
        augment_path_following(vehicles.load("remus100-3dof"), 1.5))
    np.testing.assert_allclose(F[11:16, 11:16], remus.A[:5, :5])
    d = spec.design()
    assert d.care_solves == 1 + 3 and d.closed_loop.is_stable()
    # each follower's gain is the LQR of its own model with its own weights
    for k, (Q, R) in enumerate([(np.eye(6), np.eye(2)), (np.diag([1, 1, 1, 1, 1, 10.0]),
                                np.eye(2)), (None, None), (np.eye(6), 2 * np.eye(2))]):
        if Q is None:
            continue
        block = fleet.followers[k]
        K, _, _ = control.lqr(block.A_aug, block.B_aug, Q, R)
        np.testing.assert_allclose(d.follower_gains[k], -np.asarray(K), atol=1e-8)
    assert d.follower_gains[1] is d.follower_gains[2]
    assert spec.to_dict()["followers"][1]["count"] == 2
    assert "[[followers]] model = remus100-3dof" in spec.format_table()


def test_heterogeneous_follower_count_and_overrides(tmp_path):
    path = write(tmp_path, "[fleet]\nfollowers = 2\n[[followers]]\ncount = 2\nspeed = 1.4\n")
    spec = FleetSpec.from_cli(spec_path=path)
    assert spec.followers == 2 and len(spec.fleet().distinct_followers) == 1
    assert FleetSpec.from_cli(spec_path=path, followers=2, topology="chain").heterogeneous
    with pytest.raises(SpecError, match=r"followers = 3: does not match the 2 follower\(s\)"):
        FleetSpec.from_cli(spec_path=path, followers=3)


@pytest.mark.parametrize("text, pattern", [
    ("[fleet]\nfollowers = 3\n[[followers]]\ncount = 2\n", "does not match the 2 follower"),
    ("[[followers]]\ncount = 0\n", r"entry 1: count = 0: give a positive integer"),
    ("[[followers]]\n[[followers]]\nspeed = -1\n",
     r"entry 2: speed = -1: must be a positive finite number"),
    ("[[followers]]\nmass = 3\n", r"entry 1: unknown key 'mass'"),
    ("[[followers]]\nQ = true\n", r"entry 1: Q = True"),
    ("followers = 3\n", r"followers must be an array of tables"),
])
def test_bad_followers_table(tmp_path, text, pattern):
    path = write(tmp_path, text)
    with pytest.raises(SpecError, match=pattern) as exc:
        FleetSpec.from_cli(spec_path=path)
    assert str(path) in str(exc.value) and "\n" not in str(exc.value)


def test_followers_table_errors_at_use(tmp_path):
    path = write(tmp_path, '[[followers]]\nmodel = "nosuch"\n')
    with pytest.raises(SpecError, match=r"entry 1: model = 'nosuch'"):
        FleetSpec.from_cli(spec_path=path).fleet()
    path = write(tmp_path, '[[followers]]\nmodel = "remus100"\n')
    with pytest.raises(SpecError, match=r"entry 1: model 'remus100' is 6DOF but the leader"):
        FleetSpec.from_cli(spec_path=path).fleet()
    path = write(tmp_path, '[[followers]]\nQ = [1, 1, 1, 1, -1, 1]\n[[followers]]\nspeed = 1.6\n')
    with pytest.raises(SpecError, match=r"fleet.toml: Q for follower 1 is not positive semi"):
        FleetSpec.from_cli(spec_path=path).design()


# --------------------------------------------------------------------------- feedforward
def test_leader_speed_feedforward_key(tmp_path):
    """[design] leader_speed_feedforward: default false, from TOML, dicts, the command line
    and overrides, kept by to_dict (and read back by from_dict)."""
    assert FleetSpec().leader_speed_feedforward is False
    assert FleetSpec().to_dict()["design"]["leader_speed_feedforward"] is False
    spec = FleetSpec.from_cli(spec_path=write(tmp_path, "[design]\nleader_speed_feedforward = "
                                                        "true\n"))
    assert spec.leader_speed_feedforward is True
    assert spec.to_dict()["design"]["leader_speed_feedforward"] is True
    assert FleetSpec.from_dict(spec.to_dict()) == spec.with_overrides()
    assert FleetSpec.from_cli(spec_path=spec.path, leader_speed_feedforward=False) \
        .leader_speed_feedforward is False
    assert FleetSpec.from_cli(leader_speed_feedforward=True).leader_speed_feedforward is True
    assert spec.with_overrides(leader_speed_feedforward=False) == FleetSpec().with_overrides(
        path=spec.path)
    assert "leader_speed_feedforward = True" in spec.format_table()


@pytest.mark.parametrize("value", [False, True])
def test_leader_speed_feedforward_reaches_the_design(monkeypatch, value):
    import symform.fleet.lqr as lqr

    seen = {}
    real = lqr.design

    def spy(fleet, **kwargs):
        seen.update(kwargs)
        kwargs.pop("leader_speed_feedforward", None)
        return real(fleet, **kwargs)

    monkeypatch.setattr(lqr, "design", spy)
    FleetSpec().with_overrides(leader_speed_feedforward=value).design()
    assert seen.get("leader_speed_feedforward", False) is value


def test_vehicle_kind_comes_from_the_model_not_its_name(tmp_path):
    """A renamed copy of paper-remus-3dof is the same fleet; a renamed remus100 is 6DOF."""
    from symform.vehicles.loader import DATA_DIR

    for name in ("paper-remus-3dof", "remus100"):
        text = (DATA_DIR / f"{name}.toml").read_text()
        (tmp_path / f"copy-{name}.toml").write_text(text.replace(f'"{name}"', '"my-boat"'))
    planar = FleetSpec().with_overrides(model=str(tmp_path / "copy-paper-remus-3dof.toml"))
    assert not planar.is_6dof
    np.testing.assert_allclose(planar.fleet().F.toarray(), FleetSpec().fleet().F.toarray(),
                               atol=1e-12)
    assert FleetSpec().with_overrides(model=str(tmp_path / "copy-remus100.toml")).is_6dof
