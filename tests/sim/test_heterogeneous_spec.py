"""A heterogeneous [[followers]] spec of planar vehicles: simulated, designed and certified."""

import numpy as np
import pytest

from symform.errors import SimulationError
from symform.fleet.spec import FleetSpec

SPEC = """
[fleet]
followers = 2
topology = "TOPOLOGY"

[[followers]]
speed = 1.3

[[followers]]
model = "remus100-3dof"
"""


def _spec(tmp_path, topology="star"):
    path = tmp_path / f"mixed-{topology}.toml"
    path.write_text(SPEC.replace("TOPOLOGY", topology))
    return FleetSpec.from_cli(spec_path=path)


@pytest.fixture
def spec(tmp_path):
    return _spec(tmp_path)


@pytest.mark.parametrize("topology", ["star", "chain"])
@pytest.mark.parametrize("feedforward", [False, True])
def test_simulated_mixed_fleet_is_the_designed_closed_loop(tmp_path, topology, feedforward):
    # one model, one truth: the AD Jacobian of the simulated loop of a fleet of two models
    # and two trim speeds equals the design's F_c
    from symform.sim import closed_loop_linearization

    spec = _spec(tmp_path, topology).with_overrides(leader_speed_feedforward=feedforward)
    lin = closed_loop_linearization(spec)
    Fc = spec.design().closed_loop.Fc.toarray()
    assert lin.state_names == list(spec.fleet().state_names)
    np.testing.assert_allclose(lin.A, Fc, rtol=0, atol=1e-13 * np.max(np.abs(Fc)))


def test_mixed_fleet_simulates_each_vehicle_at_its_own_trim(spec):
    from symform.sim import guidance_for_spec, simulate_spec

    guidance, _ = guidance_for_spec(spec)
    assert guidance.heterogeneous and len(guidance.plants) == 2
    assert guidance.info()["vehicle_speeds"] == [1.5, 1.3, 1.5]
    result = simulate_spec(spec, seed=0, duration=600.0)
    d = result.to_dict()
    e = np.asarray(d["final_formation_error"])
    # the remus100-3dof follower trims at the leader's speed: it converges
    assert abs(e[1]) < 1e-6
    # the follower trimmed at 1.3 m/s keeps up with a 1.5 m/s leader only by a standing
    # formation error (proportional feedback, no integral action): steady (the last 60 s
    # hold it), and close to the linear design's steady state F z + c = 0, c the trim speed
    # difference in e_x_dot = u_0 - u_1 (the rest: the drag and damping are 0.2 m/s away
    # from the trim they were linearized at)
    assert d["max_abs_formation_error_last_60s"] == pytest.approx(abs(e[0]), rel=1e-6)
    blk = spec.design().closed_loop.follower_blocks[0]
    c = np.zeros(blk.shape[0])
    c[-1] = 1.5 - 1.3
    e_linear = np.linalg.solve(blk, -c)[-1]
    assert e[0] == pytest.approx(e_linear, rel=0.1)
    assert not d["converged"] and "not converged" in d["message"]


def test_a_mixed_fleet_with_a_6dof_follower_is_refused(tmp_path):
    from symform.sim import simulate_spec

    path = tmp_path / "bad.toml"
    path.write_text(SPEC.replace("TOPOLOGY", "star").replace('"remus100-3dof"', '"remus100"'))
    spec = FleetSpec.from_cli(spec_path=path)
    with pytest.raises(SimulationError, match="entry 2: 'remus100' is not a planar model"
                       ) as info:
        simulate_spec(spec, duration=10.0)
    assert "\n" not in str(info.value)


def test_every_certificate_method_handles_a_mixed_fleet(spec):
    # issue 13: heterogeneous [[followers]] specs work with every certify method
    from symform.certify import certify_spec

    for method in ("monolithic", "composite"):
        assert certify_spec(spec, method).certified
    robust = certify_spec(spec, "robust", search=False)
    assert robust.certified and robust.extras["verification"] == "exact"
    assert robust.envelope.status in ("proven", "grid-only")
