"""Layers that model one vehicle type refuse a heterogeneous [[followers]] spec clearly."""

import pytest

from symform.errors import SimulationError
from symform.fleet.spec import FleetSpec

SPEC = """
[fleet]
followers = 2

[[followers]]
speed = 1.3

[[followers]]
model = "remus100-3dof"
"""


@pytest.fixture
def spec(tmp_path):
    path = tmp_path / "mixed.toml"
    path.write_text(SPEC)
    return FleetSpec.from_cli(spec_path=path)


def test_simulation_refuses_a_mixed_fleet(spec):
    from symform.sim import simulate_spec

    with pytest.raises(SimulationError, match=r"\[\[followers\]\]"):
        simulate_spec(spec, duration=10.0)


def test_every_certificate_method_handles_a_mixed_fleet(spec):
    # issue 13: heterogeneous [[followers]] specs work with every certify method
    from symform.certify import certify_spec

    for method in ("monolithic", "composite"):
        assert certify_spec(spec, method).certified
    robust = certify_spec(spec, "robust", search=False)
    assert robust.certified and robust.extras["verification"] == "exact"
    assert robust.envelope.status in ("proven", "grid-only")
