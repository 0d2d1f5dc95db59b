"""The envelope proved by interval arithmetic (issue 13, point 2's fallback)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from mpmath import iv

from symform.certify import EnvelopeBuilder, certify_spec_robust
from symform.certify.envelope import speed_polynomial_degree
from symform.certify.envelope_interval import prove_interval_envelope
from symform.certify.interval import NoEnclosure, TrimCurve, _check_continuous, iv_eval
from symform.certify.robust import _envelope_cert, _grid
from symform.fleet.spec import FleetSpec

from .conftest import spec


def _remus_spec():
    return FleetSpec.from_dict({"fleet": {"followers": 2, "topology": "star",
                                          "measure_distance": True, "desired_distance": 10.0,
                                          "path_spacing": 40.0},
                                "vehicle": {"model": "remus100-3dof", "speed": 1.5},
                                "design": {"Q": "identity", "R": "identity"}})


@pytest.fixture(scope="module")
def remus():
    return EnvelopeBuilder(_remus_spec())


@pytest.fixture(scope="module")
def paper():
    builder = EnvelopeBuilder(spec(2))
    return builder, _envelope_cert(builder, _grid(1.0, 2.0, 11), [0.0])


# ------------------------------------------------------------------ interval evaluation
def test_iv_eval_encloses_sampled_values():
    x, y = sp.symbols("x y", real=True)
    e = x * sp.Abs(x) - 3 * sp.sin(y) * x ** 2 + sp.cos(x * y) + y * sp.sign(y) / 7
    env = {x: iv.mpf([-0.3, 0.5]), y: iv.mpf([1.0, 1.25])}
    box = iv_eval(e, env)
    f = sp.lambdify((x, y), e, "numpy")
    rng = np.random.default_rng(1)
    for xv, yv in zip(rng.uniform(-0.3, 0.5, 200), rng.uniform(1.0, 1.25, 200)):
        assert float(box.a) <= f(xv, yv) <= float(box.b)


def test_iv_eval_refuses_what_it_cannot_enclose():
    x = sp.Symbol("x")
    with pytest.raises(NoEnclosure, match="gamma"):
        iv_eval(sp.gamma(x), {x: iv.mpf([1, 2])})
    with pytest.raises(NoEnclosure, match="symbol"):
        iv_eval(x + sp.Symbol("y"), {x: iv.mpf(1)})


def test_a_jacobian_with_a_jump_is_refused():
    v = sp.Symbol("v", real=True)
    _check_continuous(sp.Matrix([[sp.Abs(v) + v * sp.sign(v)]]))  # d(v|v|)/dv: continuous
    with pytest.raises(NoEnclosure, match="jumps"):
        _check_continuous(sp.Matrix([[sp.sign(v)]]))


# ------------------------------------------------------------------ trim curve enclosures
def test_krawczyk_box_and_jacobians_enclose_the_numeric_ones(remus):
    nm = remus.numeric
    tc = TrimCurve(nm, 1.5)
    lo, hi = 1.2, 1.3
    Z = tc.enclose(lo, hi)
    A, B = tc.jacobian(Z, lo, hi)
    dA, dB = tc.jacobian_slope(Z, lo, hi)
    for s in np.linspace(lo, hi, 5):
        t = nm.trim(speed=float(s))
        z = np.concatenate([np.ravel(t.x), np.ravel(t.u)])[tc._unknown]
        assert all(float(b.a) <= v <= float(b.b) for b, v in zip(Z, z))
        lin = remus.vehicle_at(float(s))
        assert np.all(A.lo <= lin.A) and np.all(lin.A <= A.hi)
        assert np.all(B.lo <= lin.B) and np.all(lin.B <= B.hi)
    s, h = 1.25, 1e-5
    up, dn = remus.vehicle_at(s + h), remus.vehicle_at(s - h)
    fd_A, fd_B = (up.A - dn.A) / (2 * h), (up.B - dn.B) / (2 * h)
    assert np.all(dA.lo - 1e-6 <= fd_A) and np.all(fd_A <= dA.hi + 1e-6)
    assert np.all(dB.lo - 1e-6 <= fd_B) and np.all(fd_B <= dB.hi + 1e-6)
    # tight where it should be: a point speed gives a point trim
    Zp = tc.enclose(1.25, 1.25)
    assert max(float(b.b - b.a) for b in Zp) < 1e-10


def test_absolute_assembly_bounds_every_perturbed_closed_loop(remus):
    rng = np.random.default_rng(3)
    lin = remus.vehicle_at(1.5)
    st = tuple(str(x) for x in lin.states)
    D, E = np.ones((1, len(st))) * 0.1, np.ones((1, len(st))) * 0.2
    RA, RB = np.abs(rng.normal(size=lin.A.shape)) * 1e-3, np.abs(rng.normal(size=lin.B.shape))
    RD, RE = np.full_like(D, 1e-3), np.full_like(E, 2e-3)

    def build(A, B, Dm, Em, absolute=False):
        return remus.assemble(lambda name, off: (A, B, st), lambda s_, off: (Dm, Em),
                              absolute=absolute)

    from symform.certify.envelope import _blocks_arrays

    base = _blocks_arrays(build(lin.A, lin.B, D, E))
    rad = _blocks_arrays(build(RA, RB, RD, RE, absolute=True))
    for _ in range(20):
        sgn = [rng.uniform(-1, 1, size=x.shape) for x in (RA, RB, RD, RE)]
        pert = _blocks_arrays(build(lin.A + sgn[0] * RA, lin.B + sgn[1] * RB,
                                    D + sgn[2] * RD, E + sgn[3] * RE))
        for P, C, R in zip(pert, base, rad):
            assert np.all(np.abs(P - C) <= R * (1 + 1e-12) + 1e-15)
    # the numeric path is the same assembly: blocks() == assemble() of the linearization
    Dn, En = __import__("symform.certify.heading", fromlist=["x"]).heading_coupling(
        st, 1.5, 0.0, 0.0)
    same = _blocks_arrays(build(lin.A, lin.B, Dn, En))
    for X, Y in zip(same, _blocks_arrays(remus.blocks(1.5))):
        assert np.array_equal(X, Y)


# ------------------------------------------------------------------ the proof
def test_remus_3dof_is_now_shown_polynomial(remus):
    degree, basis = speed_polynomial_degree(remus)
    assert degree == 2, basis


def test_paper_envelope_proved_and_checked_densely(paper):
    builder, grid = paper
    assert grid.certified
    cert, info = prove_interval_envelope(builder, 1.0, 2.0, 0.0, 0.0, grid)
    assert cert is not None and cert.certified, info
    assert cert.decay_rate == pytest.approx(0.5 * grid.decay_rate)
    assert "Krawczyk" in info["envelope_proof_reason"]
    # independent check: the dense Lyapunov residual of the grid's P at off-grid speeds
    bl = grid.blocks
    for s in np.linspace(1.0, 2.0, 37):
        fleet = builder.blocks(float(s))
        F = fleet.dense()
        P = _dense_P(fleet, bl)
        R = F.T @ P + P @ F + 2 * cert.decay_rate * P
        assert np.max(np.linalg.eigvalsh(0.5 * (R + R.T))) < 0, s


def _dense_P(fleet, bl):
    import scipy.linalg as sla

    n = fleet.n_followers
    Pf = bl["P_followers"]
    reps = fleet.representatives
    return sla.block_diag(bl["a0"] * np.asarray(bl["P0"]),
                          *[np.asarray(Pf[int(reps[i])]) for i in range(n)])


def test_interval_refuses_beyond_where_the_grid_lyapunov_function_holds(paper):
    builder, grid = paper
    bl = grid.blocks
    fleet = builder.blocks(0.85)
    F, P = fleet.dense(), _dense_P(fleet, bl)
    R = F.T @ P + P @ F
    assert np.max(np.linalg.eigvalsh(0.5 * (R + R.T))) > 0  # the grid's P fails at 0.85 m/s
    cert, info = prove_interval_envelope(builder, 0.8, 2.0, 0.0, 0.0, grid, alpha=1e-6)
    assert cert is None
    assert "no interval proof" in info["envelope_proof_reason"]
    # and it does hold a little beyond the grid (dense check at 2.19 m/s): proved there
    cert, info = prove_interval_envelope(builder, 1.9, 2.19, 0.0, 0.0, grid, alpha=1e-6)
    assert cert is not None and cert.certified, info


def test_interval_refuses_an_untrimmable_speed_range_in_one_line(paper):
    builder, grid = paper
    cert, info = prove_interval_envelope(builder, 1.0, 2.5, 0.0, 0.0, grid)
    assert cert is None
    reason = info["envelope_proof_reason"]
    assert reason.startswith("no interval proof") and "\n" not in reason


def test_interval_refuses_a_wrong_lyapunov_function(paper):
    builder, grid = paper
    bl = dict(grid.blocks)
    bl["P0"] = np.eye(np.asarray(bl["P0"]).shape[0]).tolist()
    bl["P_followers"] = {k: np.eye(np.asarray(v).shape[0]).tolist()
                         for k, v in bl["P_followers"].items()}
    wrong = grid.replace(blocks=bl)
    fleet = builder.blocks(1.5)
    F, P = fleet.dense(), _dense_P(fleet, bl)
    R = F.T @ P + P @ F
    assert np.max(np.linalg.eigvalsh(0.5 * (R + R.T))) > 0  # identity P is no certificate
    cert, info = prove_interval_envelope(builder, 1.4, 1.6, 0.0, 0.0, wrong, alpha=1e-6,
                                         max_pieces=16)
    assert cert is None, info


@pytest.mark.slow
def test_heading_box_by_interval_arithmetic():
    builder = EnvelopeBuilder(spec(2))
    h = math.radians(20.0)
    grid = _envelope_cert(builder, _grid(1.0, 2.0, 11), [-h, 0.0, h])
    cert, info = prove_interval_envelope(builder, 1.0, 2.0, -h, h, grid)
    assert cert is not None and cert.certified, info
    assert "x [-20, 20] deg" in info["envelope_proof_reason"]


def test_certify_spec_robust_interval_option_is_proven_and_json_says_so():
    cert = certify_spec_robust(spec(2), envelope_proof="interval", search=False)
    assert cert.certified and cert.envelope.status == "proven"
    assert "interval arithmetic" in cert.reason
    assert cert.extras["grid_decay_rate"] > cert.decay_rate > 0
    d = cert.to_dict()
    assert d["envelope"]["status"] == "proven"


MIXED = """
[fleet]
followers = 2

[[followers]]
speed = 1.3

[[followers]]
model = "remus100-3dof"
"""


@pytest.mark.slow
def test_heterogeneous_followers_by_interval_arithmetic(tmp_path):
    # two follower types whose slope blocks could group differently from the closed loop's
    path = tmp_path / "mixed.toml"
    path.write_text(MIXED)
    mixed = FleetSpec.from_cli(spec_path=path)
    builder = EnvelopeBuilder(mixed)
    grid = _envelope_cert(builder, _grid(1.0, 2.0, 11), [0.0])
    assert grid.certified
    cert, info = prove_interval_envelope(builder, 1.0, 2.0, 0.0, 0.0, grid)
    assert cert is not None and cert.certified, info
    for s in np.linspace(1.0, 2.0, 13):
        fleet = builder.blocks(float(s))
        F, P = fleet.dense(), _dense_P(fleet, grid.blocks)
        R = F.T @ P + P @ F + 2 * cert.decay_rate * P
        assert np.max(np.linalg.eigvalsh(0.5 * (R + R.T))) < 0, s
