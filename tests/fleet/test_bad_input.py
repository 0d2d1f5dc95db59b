"""Bad input to the fleet layer: every door refuses it with one clear line.

The doors are ``FleetSpec.from_cli`` / ``from_toml`` / ``from_dict`` / ``with_overrides``,
``spec.fleet()`` / ``spec.design()``, :func:`symform.fleet.design`,
:func:`symform.fleet.fixed_modes` and :meth:`Fleet.leader_follower`.
"""

from __future__ import annotations

import os
import signal
import warnings
from types import SimpleNamespace

import numpy as np
import pytest

from symform.errors import (
    InputTypeError,
    ModelError,
    ResourceLimitError,
    SolverError,
    SpecError,
)
from symform.fleet import Fleet, FleetSpec, design, fixed_modes, lqr_gain
from symform.fleet.assembly import MAX_FOLLOWERS
from symform.limits import memory_limit
from tests.fleet.conftest import A24, B24


def one_line(exc_info) -> str:
    """The error's message, asserted to be a single line."""
    message = str(exc_info.value)
    assert "\n" not in message and message.strip(), message
    return message


def write(tmp_path, text, name="fleet.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def paper_fleet():
    return FleetSpec().fleet()


# --------------------------------------------------------------------------- huge fleets
@pytest.mark.parametrize("followers", [99999999999999999999999, 10**9, MAX_FOLLOWERS + 1,
                                       np.int64(2**62)])
def test_too_many_followers_is_refused_before_any_allocation(followers):
    with pytest.raises(ResourceLimitError) as exc:
        FleetSpec.from_cli(followers=followers)
    message = one_line(exc)
    assert "command line: [fleet] followers" in message and "1,000,000" in message


@pytest.mark.parametrize("text, where", [
    ("[fleet]\nfollowers = 9223372036854775807\n", "line 2: [fleet] followers"),
    ("[[followers]]\ncount = 1000000000\n", "line 2: [[followers]] entry 1: count"),
    ("[[followers]]\ncount = 600000\n[[followers]]\ncount = 600000\n",
     "[[followers]] counts add up to 1,200,000"),
])
def test_too_many_followers_in_a_spec(tmp_path, text, where):
    with pytest.raises(ResourceLimitError) as exc:
        FleetSpec.from_cli(spec_path=write(tmp_path, text))
    assert where in one_line(exc)


def test_fleet_assembly_itself_caps_the_followers(paper_eq24, paper_eq26):
    with pytest.raises(ResourceLimitError) as exc:
        Fleet.leader_follower(paper_eq24, paper_eq26, 10**12)
    assert "1,000,000" in one_line(exc)


def test_fleet_memory_is_estimated_before_allocating():
    spec = FleetSpec.from_cli(followers=100_000)
    with memory_limit("1M"), pytest.raises(ResourceLimitError) as exc:
        spec.fleet()
    message = one_line(exc)
    assert "100,000 followers" in message and "memory limit of 1 MiB" in message
    assert "SYMFORM_MAX_MEMORY" in message


@pytest.mark.slow
def test_paper_size_fleet_fits_the_default_limit():
    d = FleetSpec.from_cli(followers=100_000).design()
    assert d.closed_loop.is_stable() and d.care_solves == 2


# --------------------------------------------------------------------------- spec files
def test_binary_spec(tmp_path):
    path = tmp_path / "bin.toml"
    path.write_bytes(b"\x00\xff\xfe\x80 binary")
    with pytest.raises(SpecError) as exc:
        FleetSpec.from_cli(spec_path=path)
    assert "not UTF-8" in one_line(exc) and str(path) in str(exc.value)


@pytest.mark.parametrize("text", ["x = " + "[" * 5000, "[" * 5000])
def test_deeply_nested_spec(tmp_path, text):
    path = write(tmp_path, text)
    with pytest.raises(SpecError) as exc:
        FleetSpec.from_cli(spec_path=path)
    assert str(path) in one_line(exc)


def test_fifo_spec_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "spec.toml"
    os.mkfifo(fifo)

    def blocked(signum, frame):
        raise AssertionError("reading the FIFO blocked")

    previous = signal.signal(signal.SIGALRM, blocked)
    signal.setitimer(signal.ITIMER_REAL, 5.0)
    try:
        with pytest.raises(SpecError) as exc:
            FleetSpec.from_toml(fifo)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    assert "is a FIFO" in one_line(exc)


@pytest.mark.parametrize("kind", ["directory", "device"])
def test_special_files_as_spec(tmp_path, kind):
    path = tmp_path if kind == "directory" else "/dev/zero"
    if kind == "device" and not os.path.exists(path):
        pytest.skip("no /dev/zero")
    with pytest.raises(SpecError) as exc:
        FleetSpec.from_cli(spec_path=path)
    assert f"is a {kind}" in one_line(exc)


# --------------------------------------------------------------------------- nonsense values
@pytest.mark.parametrize("text, error, pattern", [
    ("followers = []\n", SpecError, r"line 1: followers = \[\]: an empty list of followers"),
    ("[fleet]\nfollowers = []\n", InputTypeError,
     r"line 2: \[fleet\] followers = \[\]: must be an integer"),
    ("[fleet]\ndesired_distance = 1e308\n", SpecError,
     r"line 2: \[fleet\] desired_distance = 1e\+308: must be at most 10000 m"),
    ("[fleet]\npath_spacing = -5\n", SpecError, r"path_spacing = -5: must be zero or positive"),
    ("[fleet]\ntopology = 3\n", InputTypeError, r"line 2: \[fleet\] topology = 3: must be a"),
    ("[fleet]\nmeasure_distance = 1\n", InputTypeError, r"measure_distance = 1: must be true"),
    ("[vehicle]\nspeed = 25.0\n", SpecError, r"speed = 25.0: must be at most 20 m/s"),
    ("[vehicle]\nspeed = \"fast\"\n", InputTypeError, r"speed = 'fast': must be a number"),
    ("[vehicle]\nmodel = 3\n", InputTypeError, r"\[vehicle\] model = 3"),
    ("[design]\nQ = 1e300\n", SpecError, r"line 2: \[design\] Q = 1e\+300: has an entry of "
                                         r"magnitude 1e\+300; entries must be within \+-1e\+06"),
    ("[design]\nQ = [1, \"a\"]\n", InputTypeError, r"Q = \[1, 'a'\]: must hold numbers only"),
    ("[design]\nQ = [[[1]]]\n", SpecError, r"Q = \[\[\[1\]\]\]: nests lists too deeply"),
    ("[design]\nQ = [[1, 0], [0, nan]]\n", SpecError, r"has NaN or infinite entries"),
    ("[design]\nQ = { leader = \"big\" }\n", SpecError, r"Q = .*leader: use \"identity\""),
    ("[design]\nfollower_gain = [[1e9, 0]]\n", SpecError,
     r"follower_gain = .*magnitude 1e\+09; entries must be within \+-1e\+06"),
    ("[design]\nleader_gain = \"K\"\n", InputTypeError, r"leader_gain = 'K': must be a matrix"),
    ("[[followers]]\nspeed = 1e9\n", SpecError, r"line 2: \[\[followers\]\] entry 1: speed"),
    ("[[followers]]\ncount = 1.5\n", InputTypeError, r"entry 1: count = 1.5: give a positive"),
    ("[[followers]]\n[[followers]]\nR = 1e300\n", SpecError,
     r"line 3: \[\[followers\]\] entry 2: R = 1e\+300"),
    ("[design]\nQ = 1\nleader_speed_feedforward = \"yes\"\n", InputTypeError,
     r"line 3: \[design\] leader_speed_feedforward = 'yes': must be true or false"),
    ("[design]\nleader_speed_feedforward = 1\n", InputTypeError,
     r"line 2: \[design\] leader_speed_feedforward = 1: must be true or false"),
    ("[vehicle]\nspeed = 1.5\nmodel = \"nosuch\"\n", SpecError,
     r"line 3: \[vehicle\] model = 'nosuch': unknown vehicle 'nosuch'"),
])
def test_nonsense_in_a_spec_names_file_line_table_and_key(tmp_path, text, error, pattern):
    path = write(tmp_path, text)
    with pytest.raises(error, match=pattern) as exc:
        FleetSpec.from_cli(spec_path=path)
    assert str(path) in one_line(exc)


@pytest.mark.parametrize("text, error, pattern", [
    ("[design]\nR = [[1, 2, 3]]\n", SpecError, r"\[design\] R for the leader is not square"),
    ("[design]\nQ = [[1, 2], [3]]\n", InputTypeError,
     r"\[design\] Q for the leader has rows of different lengths"),
    ("[design]\nleader_gain = [[1, 2], [3]]\n", InputTypeError,
     r"\[design\] leader_gain is not a numeric matrix"),
])
def test_weight_shapes_are_checked_at_design(tmp_path, error, text, pattern):
    path = write(tmp_path, text)
    spec = FleetSpec.from_cli(spec_path=path)
    with pytest.raises(error, match=pattern) as exc:
        spec.design()
    assert str(path) in one_line(exc)


@pytest.mark.parametrize("Q, R, pattern", [
    (1e300, "identity", r"Q for the leader has an entry of magnitude 1e\+300"),
    ("identity", 1e-9, r"R for the leader has the smallest eigenvalue 1e-09"),
    ([[1, 2], [0, 1]], "identity", r"Q for the leader is 2x2"),
    ({"leader": [[1, 1, 0, 0, 0], [0, 1, 0, 0, 0], [0, 0, 1, 0, 0], [0, 0, 0, 1, 0],
                 [0, 0, 0, 0, 1]]}, "identity", r"Q for the leader is not symmetric"),
])
def test_bad_weights_at_the_api(paper_fleet, Q, R, pattern):
    with pytest.raises(SpecError, match=pattern) as exc:
        design(paper_fleet, Q=Q, R=R)
    one_line(exc)


def test_care_warnings_become_the_reason_of_the_error():
    """Weights past the documented bounds make scipy warn: the warning is the error, not
    a line on stderr."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a warning escaping lqr_gain would fail here
        with pytest.raises(SolverError, match=r"leader: the Riccati equation \(CARE\) failed"
                           ) as exc:
            lqr_gain(A24, B24, 1e300 * np.eye(5), np.eye(2), "leader")
    one_line(exc)


def test_unstabilizable_vehicle_is_a_clear_solver_error():
    A = [[1.0, 0.0], [0.0, -1.0]]
    B = [[0.0], [1.0]]
    leader = SimpleNamespace(A=A, B=B, states=["a", "b"], inputs=["t"])
    follower = SimpleNamespace(A=A, B=B, D=[[-1.0, 0.0]], E=[[1.0, 0.0]], states=["a", "b"],
                               inputs=["t"], error_states=["e_x"])
    with pytest.raises(SolverError, match=r"leader: \(A, B\) is not stabilizable: the mode "
                                          r"lambda = 1.0000 is uncontrollable") as exc:
        design(Fleet.leader_follower(leader, follower, 2))
    one_line(exc)


# --------------------------------------------------------------------------- model paths
def test_model_path_outside_toml_is_never_read(tmp_path):
    secret = tmp_path / "secret"
    secret.write_text("root:x:0:0:TOPSECRET\n")
    (tmp_path / "sub").mkdir()
    path = write(tmp_path / "sub", '[fleet]\nfollowers = 2\n[vehicle]\nmodel = "../secret"\n')
    with pytest.raises(SpecError) as exc:
        FleetSpec.from_cli(spec_path=path)
    message = one_line(exc)
    assert "line 4: [vehicle] model = '../secret'" in message and ".toml" in message
    assert "TOPSECRET" not in message and "root:x" not in message


@pytest.mark.parametrize("text, pattern", [
    ('[vehicle]\nmodel = "../../../../etc/passwd"\n', r"line 2: \[vehicle\] model = "),
    ('[vehicle]\nmodel = "missing.toml"\n', r"missing.toml does not exist"),
    ('[vehicle]\nmodel = "adir.toml"\n', r"adir.toml is not a regular file"),
    ('[[followers]]\nmodel = "/etc/passwd"\n', r"line 2: \[\[followers\]\] entry 1: model"),
])
def test_bad_model_paths(tmp_path, text, pattern):
    (tmp_path / "adir.toml").mkdir()
    with pytest.raises(SpecError, match=pattern) as exc:
        FleetSpec.from_cli(spec_path=write(tmp_path, text))
    assert "root:" not in one_line(exc)


def test_foreign_toml_content_is_not_echoed(tmp_path):
    write(tmp_path, 'token = "TOPSECRET"\n', name="other.toml")
    spec = FleetSpec.from_cli(spec_path=write(tmp_path, '[vehicle]\nmodel = "other.toml"\n'))
    with pytest.raises(SpecError) as exc:
        spec.fleet()
    message = one_line(exc)
    assert "line 2: [vehicle] model" in message and "TOPSECRET" not in message


# --------------------------------------------------------------------------- API types
@pytest.mark.parametrize("call", [
    lambda: FleetSpec.from_dict([]),
    lambda: FleetSpec.from_dict({"fleet": []}),
    lambda: FleetSpec.from_dict({}, path=3),
    lambda: FleetSpec.from_toml(None),
    lambda: FleetSpec.from_toml(b"spec.toml"),
    lambda: FleetSpec.from_cli(followers="3"),
    lambda: FleetSpec.from_cli(followers=3.0),
    lambda: FleetSpec.from_cli(topology=3),
    lambda: FleetSpec.from_cli(measure_distance="no"),
    lambda: FleetSpec.from_cli(nodes=3),
    lambda: FleetSpec.from_dict({}, strict=True),
    lambda: FleetSpec().with_overrides(nodes=3),
    lambda: FleetSpec().with_overrides(_lines=()),
    lambda: FleetSpec().with_overrides(Q=object()),
    lambda: FleetSpec().with_overrides(Q=np.eye(2) * 1j),
    lambda: FleetSpec().with_overrides(leader_speed_feedforward="true"),
    lambda: FleetSpec.from_cli(leader_speed_feedforward=0),
    lambda: FleetSpec.from_dict({"design": {"leader_speed_feedforward": None}}),
    lambda: FleetSpec().fleet(cache=False),
    lambda: FleetSpec().design(Q=3),
    lambda: design(None),
    lambda: design(FleetSpec().fleet(), Qx=1),
    lambda: design(FleetSpec().fleet(), leader_gain="K"),
    lambda: fixed_modes("fleet"),
    lambda: fixed_modes(FleetSpec().fleet(), method=3),
    lambda: fixed_modes(FleetSpec().fleet(), seed="0"),
    lambda: fixed_modes(FleetSpec().fleet(), tol=1e-3),
])
def test_wrong_types_raise_input_type_errors(call):
    with pytest.raises(InputTypeError) as exc:
        call()
    assert isinstance(exc.value, TypeError) and isinstance(exc.value, SpecError)
    one_line(exc)


def test_numpy_scalars_are_accepted():
    assert FleetSpec.from_cli(leader_speed_feedforward=np.bool_(True)).leader_speed_feedforward \
        is True
    spec = FleetSpec.from_cli(followers=np.int64(3), measure_distance=np.bool_(True))
    assert spec.followers == 3 and type(spec.followers) is int
    spec = spec.with_overrides(speed=np.float64(1.5), desired_distance=np.int32(12))
    assert spec.speed == 1.5 and spec.desired_distance == 12.0
    assert spec.fleet().n_followers == 3
    assert fixed_modes(spec.fleet(), seed=np.int64(1)).method == "structured"


def test_wrong_size_weight_array_is_one_line_with_the_expected_shape():
    spec = FleetSpec().with_overrides(Q=np.eye(5))
    assert spec.Q == np.eye(5).tolist()  # kept as TOML-like lists
    with pytest.raises(SpecError, match=r"Q for the follower is 5x5 but the vehicle needs 6x6"
                       ) as exc:
        spec.design()
    one_line(exc)


@pytest.mark.parametrize("call", [
    lambda: FleetSpec.from_cli(topology="mesh"),
    lambda: FleetSpec().with_overrides(topology="ring"),
    lambda: FleetSpec.from_dict({"fleet": {"topology": "tree"}}),
    lambda: Fleet.leader_follower(FleetSpec().leader_model, FleetSpec().follower_model, 2,
                                  topology="mesh"),
    lambda: fixed_modes(FleetSpec().fleet(), method="exact"),
])
def test_unknown_names_are_spec_errors(call):
    with pytest.raises(SpecError, match="unknown") as exc:
        call()
    one_line(exc)


# --------------------------------------------------------------------------- signs
def _marginal_design():
    """Leader closed loop +1e-12 (given gains): a true, tiny instability."""
    leader = SimpleNamespace(A=[[0.0]], B=[[1.0]], states=["u"], inputs=["t"])
    follower = SimpleNamespace(A=[[-1.0]], B=[[1.0]], D=[[-1.0]], E=[[1.0]], states=["u"],
                               inputs=["t"], error_states=["e_x"])
    fleet = Fleet.leader_follower(leader, follower, 1)
    return design(fleet, leader_gain=[[1e-12]], follower_gain=[[-1.0, 1.0]])


def test_a_positive_eigenvalue_never_rounds_to_zero():
    d = _marginal_design()
    out = d.to_dict()
    assert out["fleet_max_real_eigenvalue"] == pytest.approx(1e-12, rel=1e-9)
    assert out["leader"]["closed_loop_eigenvalues"][0][0] > 0
    assert out["stable"] is False
    table = d.format_table()
    assert "fleet max Re(lambda) = 1.000e-12 1/s (NOT asymptotically stable)" in table
    assert "closed-loop eigenvalues (1/s): 1.000e-12" in table
    assert "1.000e-12" in table.splitlines()[2]  # the gain row, not 0.0000


# --------------------------------------------------------------------------- linear vehicles
@pytest.mark.parametrize("call, error, pattern", [
    (lambda v: v.augment_path_following("paper-remus-3dof", 1.5), InputTypeError,
     r"needs a symform.symbolic.SymbolicModel .* got str"),
    (lambda v: v.augment_path_following(None, 1.5), InputTypeError, "got NoneType"),
    (lambda v: v.six_dof_linearization(SimpleNamespace(states=["u"]), 1.5), InputTypeError,
     "got SimpleNamespace"),
    (lambda v: v.six_dof_linearization(_load("paper-remus-3dof"), 1.5), ModelError,
     "is not a 6DOF model"),
    (lambda v: v.six_dof_linearization(_load("remus100"), -1.0), ModelError, r"speed \(m/s\)"),
    (lambda v: v.augment_path_following(_load("remus100"), 1.5), ModelError,
     "horizontal-plane model"),
    (lambda v: v.augment_formation_error(object()), InputTypeError, "needs a linear vehicle"),
    (lambda v: v.augment_formation_error(SimpleNamespace(A=A24, B=B24, states=["a"] * 5,
                                                         inputs=["t", "r"])), ModelError,
     "has no state 'u'"),
    (lambda v: v.augment_formation_error(SimpleNamespace(A=A24, B=B24, states=list("uvrab"),
                                                         inputs=["t", "r"]), axis=1),
     ModelError, "axis must be one of"),
])
def test_bad_linear_vehicle_arguments(call, error, pattern):
    from symform.fleet import vehicle

    with pytest.raises(error, match=pattern) as exc:
        call(vehicle)
    one_line(exc)


def _load(name):
    from symform.vehicles import load

    return load(name)


# --------------------------------------------------------------------------- 6DOF on 3D paths
def _six_dof_without_stern_plane():
    import sympy as sp

    from symform.symbolic import RigidBody6DOF

    tau = sp.Matrix(sp.symbols("thrust rudder c2:6", real=True))
    body = RigidBody6DOF(sp.eye(6), tau=tau)
    return body.model("no-fins", list(tau))


@pytest.mark.parametrize("text, error, pattern", [
    ("[fleet]\npath_depth = -5.0\n", SpecError,
     r"line 2: \[fleet\] path_depth = -5.0: is above the surface \(z is down\)"),
    ("[fleet]\npath_depth = 0\n", SpecError, r"path_depth = 0: must be positive"),
    ("[fleet]\npath_depth = 'deep'\n", InputTypeError, "path_depth = 'deep': must be a number"),
    ("[fleet]\npath_depth = inf\n", SpecError, "must be a finite number"),
    ("[fleet]\ndepth_spacing = -1.0\n", SpecError, r"depth_spacing = -1.0: must be zero or"),
    ("[fleet]\npath_depth = 1e9\n", SpecError, "must be at most 10000 m"),
])
def test_bad_path_depths(tmp_path, text, error, pattern):
    path = write(tmp_path, text)
    with pytest.raises(error, match=pattern) as exc:
        FleetSpec.from_toml(path)
    assert str(path) in one_line(exc)


@pytest.mark.parametrize("speed, bound", [(3.0, "thrust at its upper bound"),
                                          (0.9, "stern_plane at its lower bound")])
def test_infeasible_6dof_trim_names_the_spec_and_the_bound(tmp_path, speed, bound):
    from symform.errors import TrimError

    path = write(tmp_path, f'[vehicle]\nmodel = "remus100"\nspeed = {speed}\n')
    with pytest.raises(TrimError, match=rf"line 3: \[vehicle\] speed = {speed:g} m/s is "
                                        rf"infeasible: .*{bound}") as exc:
        FleetSpec.from_toml(path).fleet()
    one_line(exc)


def test_six_dof_model_without_stern_plane_cannot_hold_depth():
    from types import SimpleNamespace

    from symform.fleet import build, vehicle

    model = _six_dof_without_stern_plane()
    with pytest.raises(ModelError, match="has no 'stern_plane' input .* cannot hold a path "
                                         "depth") as exc:
        vehicle.augment_path_following_3d(model, 1.5)
    one_line(exc)
    spec = SimpleNamespace(vehicle_model=model, speed=1.5, model="no-fins.toml",
                           where=lambda *a: "fleet.toml line 4: ")
    with pytest.raises(SpecError, match=r"fleet.toml line 4: \[vehicle\] model = 'no-fins.toml"
                                        r"': .*cannot hold a path depth") as exc:
        build.linear_models(spec)
    one_line(exc)


def test_heterogeneous_6dof_counts_must_add_up(tmp_path):
    path = write(tmp_path, '[fleet]\nfollowers = 4\n[vehicle]\nmodel = "remus100"\n'
                           '[[followers]]\ncount = 2\n[[followers]]\ncount = 1\n')
    with pytest.raises(SpecError, match=r"followers = 4: does not match the 3 follower\(s\) "
                                        r"listed in \[\[followers\]\]") as exc:
        FleetSpec.from_toml(path)
    one_line(exc)


def test_mixed_kinds_in_a_6dof_fleet(tmp_path):
    path = write(tmp_path, '[vehicle]\nmodel = "remus100"\n[[followers]]\n'
                           'model = "remus100-3dof"\n')
    with pytest.raises(SpecError, match="is 3DOF but the leader") as exc:
        _ = FleetSpec.from_toml(path).follower_models
    one_line(exc)


@pytest.mark.parametrize("call, error, pattern", [
    (lambda v: v.path_coordinates("uvw", np.zeros(12), {}), InputTypeError,
     "must be a list of state names"),
    (lambda v: v.path_coordinates(list("uvw"), np.zeros(3), {}), ModelError, "lack"),
    (lambda v: v.path_coordinates(_PLANT, np.zeros(11), {}), InputTypeError,
     "12 entries per vehicle"),
    (lambda v: v.path_coordinates(_PLANT, ["a"] * 12, {}), InputTypeError, "strings"),
    (lambda v: v.path_coordinates(_PLANT, np.full(12, np.nan), {}), InputTypeError, "finite"),
    (lambda v: v.path_coordinates(_PLANT, np.zeros(12), {"depht": 1}), InputTypeError,
     "unknown path key 'depht'"),
    (lambda v: v.path_coordinates(_PLANT, np.zeros(12), 3.0), InputTypeError,
     "path must be a StraightPath"),
    (lambda v: v.path_coordinates(_PLANT, np.zeros((2, 12)), [{}]), InputTypeError,
     "1 paths for 2 state vectors"),
    (lambda v: v.StraightPath(depth=-1.0), ModelError, "above the surface"),
    (lambda v: v.StraightPath(beta="north"), InputTypeError, "beta"),
    (lambda v: v.path_following_model_3d(_load("remus100"), beta=np.nan), ModelError, "beta"),
    (lambda v: v.augment_path_following_3d("remus100", 1.5), InputTypeError,
     "needs a symform.symbolic.SymbolicModel"),
    (lambda v: v.augment_path_following_3d(_load("remus100"), 0.0), ModelError,
     r"speed \(m/s\)"),
    (lambda v: v.augment_path_following_3d(_load("paper-remus-3dof"), 1.5), ModelError,
     "not a 6DOF model"),
])
def test_bad_3d_path_arguments(call, error, pattern):
    from symform.fleet import vehicle

    with pytest.raises(error, match=pattern) as exc:
        call(vehicle)
    one_line(exc)


_PLANT = ["u", "v", "w", "p", "q", "r", "x", "y", "z", "phi", "theta", "psi"]


# --------------------------------------------------------------------------- Design.from_dict
def _saved_design(paper_fleet):
    return design(paper_fleet).to_dict()


@pytest.mark.parametrize("change, error, pattern", [
    (lambda d: None, InputTypeError, "needs the dict of Design.to_dict"),
    (lambda d: {k: v for k, v in d.items() if k != "leader"}, SpecError,
     "design dict lacks leader; pass the output of Design.to_dict"),
    (lambda d: {**d, "n_followers": 5}, SpecError, "n_followers = 5 but the fleet has 2"),
    (lambda d: {**d, "leader": {**d["leader"], "K": [[1.0, 2.0]]}}, SpecError,
     "the saved leader K has shape 1x2 but must be 2x5"),
    (lambda d: {**d, "leader": {**d["leader"], "K": "K"}}, InputTypeError,
     "must be a real matrix"),
    (lambda d: {**d, "leader": {**d["leader"], "states": ["a"]}}, SpecError,
     r"leader states \['a'\] differ from the fleet's"),
    (lambda d: {**d, "followers": [{**d["followers"][0], "members": [1, 9]}]}, SpecError,
     r"follower members \[1, 9\] outside 1..2"),
    (lambda d: {**d, "followers": [{**d["followers"][0], "members": [1]}]}, SpecError,
     r"no gain for follower\(s\) \[2\]"),
])
def test_design_from_dict_refuses_a_dict_that_does_not_fit(paper_fleet, change, error,
                                                          pattern):
    from symform.fleet import Design

    data = change(_saved_design(paper_fleet))
    with pytest.raises(error, match=pattern) as exc:
        Design.from_dict(data, paper_fleet)
    one_line(exc)


def test_design_from_dict_needs_the_fleet(paper_fleet):
    from symform.fleet import Design

    with pytest.raises(InputTypeError, match="needs the Fleet the design was made for") as exc:
        Design.from_dict(_saved_design(paper_fleet), "fleet")
    one_line(exc)


@pytest.mark.parametrize("text, error, pattern", [
    ("{not json", SpecError, "design JSON is not valid"),
    ("[" * 100000, SpecError, "design JSON is not valid"),
    (b"{}", InputTypeError, "JSON text or a path, got bytes"),
])
def test_design_from_json_refuses_bad_text(paper_fleet, text, error, pattern):
    from symform.fleet import Design

    with pytest.raises(error, match=pattern) as exc:
        Design.from_json(text, paper_fleet)
    one_line(exc)


def test_design_from_json_refuses_a_missing_file(paper_fleet, tmp_path):
    from symform.fleet import Design

    with pytest.raises(SpecError, match="design JSON file") as exc:
        Design.from_json(tmp_path / "missing.json", paper_fleet)
    one_line(exc)
