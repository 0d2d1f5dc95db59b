"""Robust certificate over the speed / relative-heading envelope."""

import math

import numpy as np
import pytest

from symform.certify import (
    ClosedLoopFleet,
    EnvelopeBuilder,
    certify,
    certify_robust,
    certify_spec_robust,
    common_lyapunov,
    heading_coupling,
)
from symform.certify.certificate import Certificate
from symform.certify.composite import structured_check
from symform.certify.robust import SEARCH_ALPHA
from symform.errors import CertificateError

from .conftest import random_hurwitz, spec

STATES = ["u", "v", "r", "theta_p", "d_perp"]


@pytest.fixture(scope="module")
def builder():
    return EnvelopeBuilder(spec(2))


def test_zero_heading_coupling_is_eq_27(builder):
    from symform.fleet.vehicle import paper_leader_follower

    fol = paper_leader_follower(1.5)[1]
    D, E = heading_coupling(STATES, 1.5, 0.0)
    np.testing.assert_array_equal(D, fol.D)
    np.testing.assert_array_equal(E, fol.E)


def test_heading_coupling_matches_finite_differences_of_eq_10():
    U, dpsi, dbar_y, h = 1.7, 0.4, 12.0, 1e-6

    def ex_dot(fol, lead):  # Eq 10 along x, written out independently in numpy
        u, v, r, th, _ = fol
        u0, v0, _, th0, _ = lead
        rel = dpsi + th0 - th
        return u0 * math.cos(rel) - v0 * math.sin(rel) - u + r * dbar_y

    trim = np.array([U, 0, 0, 0, 0.0])
    D, E = heading_coupling(STATES, U, dpsi, dbar_y)
    for k in range(5):
        step = np.eye(5)[k] * h
        d_fd = (ex_dot(trim + step, trim) - ex_dot(trim - step, trim)) / (2 * h)
        e_fd = (ex_dot(trim, trim + step) - ex_dot(trim, trim - step)) / (2 * h)
        assert D[0, k] == pytest.approx(d_fd, abs=1e-8)
        assert E[0, k] == pytest.approx(e_fd, abs=1e-8)


@pytest.mark.parametrize("speed", [1.0, 1.25, 2.0])
def test_envelope_linearization_matches_the_vehicles_layer(builder, speed):
    from symform import vehicles
    from symform.fleet.vehicle import augment_path_following

    ref = augment_path_following(vehicles.load("paper-remus-3dof"), speed)
    got = builder.vehicle_at(speed)
    assert got.states == list(ref.states)
    np.testing.assert_allclose(got.A, ref.A, atol=1e-12)
    np.testing.assert_allclose(got.B, ref.B, atol=1e-12)


def test_design_point_of_the_envelope_is_the_designed_closed_loop(builder):
    cl = spec(2).design().closed_loop
    b = builder.blocks(1.5)
    np.testing.assert_allclose(b.leader_block, cl.leader_block, atol=1e-12)
    np.testing.assert_allclose(b.follower_blocks[0], cl.follower_blocks[0], atol=1e-12)
    np.testing.assert_allclose(b.couplings[0][1], cl.couplings[0][1], atol=0)


def test_paper_gains_certified_over_one_to_two_metres_per_second():
    cert = certify_spec_robust(spec(2), search=False)
    assert cert.certified and cert.verified and cert.method == "robust"
    assert cert.extras["grid_points"] == 11
    env = cert.envelope
    assert env.speed == (1.0, 2.0) and env.heading_deg == (0.0, 0.0)
    # the loop is quadratic in the speed (SymPy), so the 3-vertex hull proof covers 1-2 m/s
    assert not env.affine_in_speed and env.status == "proven"
    assert "polynomials of degree 2" in cert.extras["speed_dependence"]
    assert cert.extras["envelope_vertices"] == 3 and "proven on the whole interval" in \
        cert.reason
    assert cert.decay_rate == pytest.approx(0.058, abs=0.002)
    assert cert.extras["verification"] == "exact"
    assert cert.extras["transient_bound"] > 1
    # the JSON keeps the flat keys and adds the contract's envelope entry
    data = cert.to_dict()
    assert data["envelope"] == {"speed": [1.0, 2.0], "heading_deg": [0.0, 0.0],
                                "status": "proven"}
    assert data["speed_envelope"] == [1.0, 2.0]
    again = Certificate.from_dict(data)
    assert again.envelope == env and again.certified
    assert "speed envelope" in cert.format_table() and "P_leader" not in cert.format_table()
    # The common V is slower than the nominal certificate, never faster.
    nominal = certify(spec(2).design().closed_loop, method="composite")
    assert 0 < cert.decay_rate <= nominal.decay_rate


def test_hull_certificate_holds_at_every_speed_between():
    from symform.certify.envelope import hull_vertices
    from symform.certify.exact import prove_structured

    cert = certify_spec_robust(spec(2), search=False)
    b = cert.blocks
    env = EnvelopeBuilder(spec(2))
    for s in (1.0, 1.013, 1.37, 1.5, 1.77, 1.999, 2.0):
        res = prove_structured(env.blocks(s), b["P0"], b["P_followers"], cert.decay_rate,
                               {"a0": b["a0"]})
        assert res.ok, (s, res.reason)
    T = np.vstack([np.array(hull_vertices(1.0, 2.0, 2)).T, np.ones(3)])
    for s in np.linspace(1.0, 2.0, 11):  # the arc lies in the triangle
        lam = np.linalg.solve(T, [s, s * s, 1.0])
        assert np.all(lam >= -1e-12), (s, lam)


def test_headings_range_at_one_speed_is_proven_by_intervals_not_by_the_hull():
    # the hull box proof needs a speed interval; at one speed a heading range is its grid
    # only, unless interval arithmetic proves it (the speed x heading box is proven in
    # test_envelope_heading.py)
    opts = dict(speeds=(1.5, 1.5), search=False, headings_deg=[-20.0, 0.0, 20.0])
    cert = certify_spec_robust(spec(2), envelope_proof="hull", **opts)
    assert cert.certified and cert.envelope.status == "grid-only"
    cert = certify_spec_robust(spec(2), **opts)
    assert cert.certified and cert.envelope.status == "proven"
    assert "interval arithmetic" in cert.reason and "[-20, 20] deg" in cert.reason


def test_robust_fails_where_a_vertex_is_unstable():
    rng = np.random.default_rng(4)
    L = random_hurwitz(rng, 3, 0.5)
    F = random_hurwitz(rng, 3, 0.5)
    E = np.zeros((3, 3))
    E[2, 0] = 1.0
    good = ClosedLoopFleet.from_blocks(L, [F, F], [(-1, E)] * 2)
    bad = ClosedLoopFleet.from_blocks(L, [F + 0.8 * np.eye(3)] * 2, [(-1, E)] * 2)
    assert certify_robust([good]).certified
    cert = certify_robust([good, bad], labels=["good", "bad"])
    assert not cert.certified and cert.decay_rate is None
    assert cert.extras["eigenvalue_unstable_points"] == ["bad"]
    assert "follower" in cert.reason


class _FakeEnvelope:
    """``blocks(s, h)``: a star fleet whose follower block is ``F + bump(s) I``."""

    def __init__(self, bump):
        rng = np.random.default_rng(11)
        self.L = random_hurwitz(rng, 3, 0.5)
        self.F = random_hurwitz(rng, 3, 0.5)
        self.E = np.zeros((3, 3))
        self.E[2, 0] = 1.0
        self.bump = bump

    def prefetch(self, speeds):
        pass

    def blocks(self, s, h=0.0):
        F = self.F + self.bump(s) * np.eye(3)
        return ClosedLoopFleet.from_blocks(self.L, [F, F], [(-1, self.E)] * 2)


def _grid_cert(env, speeds):
    return certify_robust([env.blocks(s) for s in speeds], alpha=SEARCH_ALPHA)


def test_between_grid_bound_proves_a_smooth_envelope_and_the_proof_holds_in_between():
    from symform.certify.robust import between_grid_bound

    env = _FakeEnvelope(lambda s: 0.1 * (s - 1.0) ** 2)
    speeds = np.linspace(1.0, 2.0, 3)
    cert = _grid_cert(env, speeds)
    assert cert.certified
    out = between_grid_bound(env, cert, 1.0, 2.0, [0.0], start_points=5)
    assert out["between_grid"] == "bounded" and out["between_grid_points"] >= 5
    # Independent check at speeds that are on no grid: the common V is a certificate there.
    for s in np.random.default_rng(0).uniform(1.0, 2.0, 20):
        b = env.blocks(s)
        assert structured_check(b, cert.blocks["P0"], cert.blocks["P_followers"], 0.0,
                                {"a0": cert.blocks["a0"]}).ok


def test_between_grid_bound_catches_instability_between_grid_points():
    from symform.certify.robust import between_grid_bound

    # Zero at every grid speed 1.0, 1.1, ..., 2.0; destabilising (+1 on the diagonal)
    # half-way between them.
    env = _FakeEnvelope(lambda s: float(np.sin(10 * np.pi * (s - 1.0)) ** 2))
    speeds = np.linspace(1.0, 2.0, 11)
    cert = _grid_cert(env, speeds)
    assert cert.certified  # the grid alone is fooled
    out = between_grid_bound(env, cert, 1.0, 2.0, [0.0], start_points=11)
    assert out["between_grid"] in ("failed", "grid only")
    assert out["between_grid"] != "bounded"


def test_robust_fails_when_stable_vertices_have_no_common_lyapunov_function():
    # Each matrix is Hurwitz, but switching between them is unstable (classic example).
    A1 = np.array([[-0.1, 1.0], [-10.0, -0.1]])
    A2 = np.array([[-0.1, 10.0], [-1.0, -0.1]])
    assert np.max(np.linalg.eigvals(A1).real) < 0 and np.max(np.linalg.eigvals(A2).real) < 0
    alpha, P, why = common_lyapunov([A1, A2])
    assert P is None and alpha is None and "solver status" in why
    assert common_lyapunov([A1])[1] is not None


def test_envelope_search_reports_interval_and_heading(builder):
    from symform.certify.robust import largest_heading, largest_speed_interval

    interval, _ = largest_speed_interval(builder, 1.0, 2.0, points=3, steps=2)
    assert interval == (1.0, 2.0)
    h, why = largest_heading(builder, [1.5], points=3, hmax=math.radians(30), steps=2)
    assert h == pytest.approx(math.radians(30)) and "bound" in why


def test_bad_envelope_raises():
    with pytest.raises(CertificateError, match="speed envelope"):
        certify_spec_robust(spec(2), speeds=(2.0, 1.0), search=False)
    with pytest.raises(CertificateError, match="no grid points"):
        certify_robust([])


def test_heading_coupling_needs_path_states():
    with pytest.raises(CertificateError, match="path-following states"):
        heading_coupling(["u", "v", "r"], 1.5, 0.1)


def test_identical_fleet_builder_validates_once():
    L, F = -np.eye(2), -np.eye(3)
    E0, Ef = np.zeros((3, 2)), np.zeros((3, 3))
    chain = ClosedLoopFleet.identical(L, F, E0, 5, "chain", Ef)
    assert chain.topology == "chain" and chain.n_states == 17
    np.testing.assert_array_equal(chain.dense(), ClosedLoopFleet.from_blocks(
        L, [F] * 5, [(-1, E0)] + [(i, Ef) for i in range(4)]).dense())
    with pytest.raises(CertificateError, match="at least one"):
        ClosedLoopFleet.identical(L, F, E0, 0)
    with pytest.raises(CertificateError, match="topology"):
        ClosedLoopFleet.identical(L, F, E0, 2, "ring")
    with pytest.raises(CertificateError, match="follower_coupling"):
        ClosedLoopFleet.identical(L, F, E0, 2, "chain")
    with pytest.raises(CertificateError, match="shape"):
        ClosedLoopFleet.identical(L, F, np.zeros((2, 2)), 2)


def test_destabilizing_explicit_gain_not_certified_over_the_envelope(tmp_path):
    from symform.fleet.spec import FleetSpec

    path = tmp_path / "bad.toml"
    path.write_text(
        "[fleet]\nfollowers = 2\n[design]\n"
        "leader_gain = [[40, 0, 0, 0, 0], [0, -1.27, 1.46, 3.04, 1.0]]\n"
        "follower_gain = [[-2.49, 0, 0, 0, 0, 1.0], [0, -1.27, 1.46, 3.04, 1.0, 0]]\n")
    cert = certify_spec_robust(FleetSpec.from_toml(path), search=False)
    assert not cert.certified and cert.decay_rate is None
    assert len(cert.extras["eigenvalue_unstable_points"]) == 11


def test_six_dof_spec_refused_for_the_envelope():
    from symform.fleet.spec import FleetSpec

    six = FleetSpec.from_dict({"vehicle": {"model": "remus100"}})
    with pytest.raises(CertificateError, match="3DOF"):
        EnvelopeBuilder(six)
