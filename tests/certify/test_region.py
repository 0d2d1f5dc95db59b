"""The certified region of attraction of one vehicle (issue 13, point 4)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from symform.certify import certify_spec
from symform.certify.region import certify_region, region_boundary

from .conftest import spec


@pytest.fixture(scope="module")
def leader_region():
    return certify_region(spec(1))


def test_region_is_certified_and_has_the_contract_keys(leader_region):
    cert = leader_region
    assert cert.certified and cert.method == "region"
    d = cert.to_dict()
    reg = d["region"]
    assert reg["states"] == ["u", "v", "r", "theta_p", "d_perp"] and reg["level"] == 1.0
    P = np.asarray(reg["P"])
    assert np.linalg.eigvalsh(P)[0] > 0
    assert d["max_cross_track_offset"] == pytest.approx(1 / np.sqrt(P[4, 4]))
    assert d["max_heading_error_deg"] == pytest.approx(np.degrees(1 / np.sqrt(P[3, 3])))
    # the ellipsoid stays inside the guidance's cross-track clipping
    assert np.sqrt(np.linalg.inv(P)[4, 4]) <= d["cross_track_limit"]
    json.dumps(d, default=lambda x: np.asarray(x).tolist())


def test_region_boundary_lies_on_the_ellipsoid(leader_region):
    x, y = region_boundary(leader_region, n=50)
    P = np.asarray(leader_region.extras["region"]["P"])
    Ps = P[np.ix_([4, 3], [4, 3])]
    z = np.vstack([x, np.radians(y)])
    np.testing.assert_allclose(np.einsum("in,ij,jn->n", z, Ps, z), 1.0, rtol=1e-9)


def test_simulated_starts_inside_the_region_converge(leader_region):
    from symform.sim.initial import initial_state
    from symform.sim.simulate import guidance_for_spec, simulate

    P = np.asarray(leader_region.extras["region"]["P"])
    guidance, _ = guidance_for_spec(spec(1))
    p = guidance.plant
    rng = np.random.default_rng(7)
    L = np.linalg.cholesky(np.linalg.inv(P))
    for _ in range(3):
        w = rng.normal(size=5)
        z = L @ (w / np.linalg.norm(w)) * 0.98  # on the boundary: z^T P z = 0.96
        assert z @ P @ z <= 1.0
        X0 = initial_state(guidance, cross=np.array([z[4], 0.0]), along=np.zeros(2),
                           heading=np.array([z[3], 0.0]))
        X0[p.index("u"), 0] += z[0]
        X0[p.index("v"), 0] += z[1]
        X0[p.index("r"), 0] += z[2]
        res = simulate(guidance, X0, duration=120.0, dt=0.05, record_dt=1.0)
        d, th = res.cross_track_error[:, 0], res.heading_error[:, 0]
        assert abs(d[-1]) < 1e-3 * max(abs(z[4]), 1e-3) + 1e-6
        assert abs(th[-1]) < 1e-3
        # V decreases along the run (sampled each second)
        X = res.X  # (time, state, vehicle)
        u = X[:, p.index("u"), 0] - guidance.trim_state[p.index("u")]
        Z = np.vstack([u, X[:, p.index("v"), 0], X[:, p.index("r"), 0], th, d])
        V = np.einsum("in,ij,jn->n", Z, P, Z)
        assert np.all(V <= 1.0) and V[-1] < 1e-3 * V[0]


def test_follower_region_includes_the_formation_error():
    cert = certify_spec(spec(1), method="region", vehicle="follower")
    assert cert.certified and cert.extras["region"]["states"][-1] == "e_x"
    assert cert.extras["model"] == "paper-remus-3dof"


MIXED = """
[fleet]
followers = 2

[[followers]]
speed = 1.3

[[followers]]
model = "remus100-3dof"
"""


def test_region_of_a_heterogeneous_spec_uses_the_followers_own_entry(tmp_path):
    from symform.errors import SpecError
    from symform.fleet.spec import FleetSpec

    path = tmp_path / "mixed.toml"
    path.write_text(MIXED)
    mixed = FleetSpec.from_cli(spec_path=path)
    cert = certify_spec(mixed, method="region", vehicle="follower", index=0)
    assert cert.certified and cert.extras["speed"] == 1.3
    assert cert.extras["vehicle"] == "follower 1"
    with pytest.raises(SpecError, match="follower index 5"):
        certify_spec(mixed, method="region", vehicle="follower", index=5)


def test_cli_certify_method_region_json(capsys):
    from symform.cli import main

    assert main(["certify", "--method", "region", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["certified"] and data["method"] == "region"
    assert set(data["region"]) >= {"states", "P", "level"}
    assert data["max_cross_track_offset"] > 0 and data["max_heading_error_deg"] > 0
