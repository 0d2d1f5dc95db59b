"""Composite (structured) certificate: consistent with the monolithic one, scales to 100,000."""

import numpy as np
import pytest
import scipy.linalg as sla

from symform.certify import ClosedLoopFleet, certify, certify_composite, check_dense
from symform.certify.composite import scaled_dense
from symform.errors import CertificateError

from .conftest import numpy_star, random_hurwitz, spec


@pytest.mark.parametrize("topology,followers",
                         [("star", 1), ("star", 2), ("star", 3), ("chain", 2), ("chain", 3)])
def test_composite_not_above_monolithic_on_small_fleets(topology, followers):
    cl = spec(followers, topology).design().closed_loop
    mono = certify(cl, method="monolithic")
    comp = certify(cl, method="composite")
    assert mono.certified and comp.certified
    # The composite V is one particular P of the monolithic LMI.
    assert comp.decay_rate <= mono.decay_rate * (1 + 1e-9)
    assert comp.decay_rate >= 0.95 * mono.decay_rate
    # The monolithic P re-checks in the state units it was verified in (a chain's P spans
    # many orders of magnitude; see symform.certify.monolithic).
    S = np.asarray(mono.extras.get("state_scaling", np.ones(cl.Fc.shape[0])))
    F = cl.Fc.toarray()
    assert check_dense(F * (S[None, :] / S[:, None]), mono.P * np.outer(S, S),
                       mono.decay_rate).ok


def test_composite_on_random_numpy_star_matches_dense_check():
    rng = np.random.default_rng(7)
    blocks = numpy_star(rng, 4, coupling=5.0)
    # the fastest level (no trade of decay rate for the transient bound)
    cert = certify_composite(blocks, max_transient_bound=None)
    assert cert.certified and cert.checks["dense_cross_check"]
    b = cert.blocks
    P = sla.block_diag(b["a0"] * b["P0"], *[b["P_followers"][0]] * 4)
    assert check_dense(blocks.dense(), P, cert.decay_rate).ok
    bound = min(blocks.block_decay_rates().values())
    assert cert.decay_rate == pytest.approx(0.99 * bound)


def test_leader_weight_grows_linearly_with_the_fleet():
    a = certify_composite(numpy_star(np.random.default_rng(1), 10), alpha=0.1)
    b = certify_composite(numpy_star(np.random.default_rng(1), 1000), alpha=0.1)
    assert a.certified and b.certified
    assert b.blocks["a0"] / a.blocks["a0"] == pytest.approx(100.0, rel=1e-9)


def test_hundred_thousand_followers_certified_one_lyapunov_solve_per_type():
    cl = spec(100_000).design().closed_loop
    cert = certify(cl)
    assert cert.method == "composite" and cert.certified and cert.verified
    assert cert.extras["n_states"] == 5 + 6 * 100_000
    assert cert.extras["distinct_followers"] == 1
    assert len(cert.blocks["P_followers"]) == 1
    assert cert.decay_rate == pytest.approx(0.99 * -cl.max_real_eigenvalue())


def test_chain_topology_certified_and_dense_cross_checked():
    cl = spec(4, "chain").design().closed_loop
    cert = certify(cl, method="composite")
    assert cert.certified and cert.extras["topology"] == "chain"
    assert cert.checks["dense_cross_check"]
    assert 0 < cert.blocks["ratio"] <= 1
    long = certify(spec(100_000, "chain").design().closed_loop)
    assert long.certified and long.decay_rate == pytest.approx(cert.decay_rate)


def test_chain_weighting_is_a_valid_lyapunov_function_in_original_coordinates():
    rng = np.random.default_rng(5)
    L = random_hurwitz(rng, 3, 0.5)
    F = random_hurwitz(rng, 3, 0.5)
    E0 = np.zeros((3, 3))
    E0[2, 0] = 1.0
    Ef = np.zeros((3, 3))
    Ef[2, 0] = 0.5
    blocks = ClosedLoopFleet.from_blocks(L, [F] * 3, [(-1, E0), (0, Ef), (1, Ef)])
    cert = certify_composite(blocks)
    assert cert.certified
    r, a0 = cert.blocks["ratio"], cert.blocks["a0"]
    Pf = cert.blocks["P_followers"][0]
    P = sla.block_diag(a0 * cert.blocks["P0"], Pf, r * Pf, r * r * Pf)
    ev = np.linalg.eigvalsh(blocks.dense().T @ P + P @ blocks.dense() + 2 * cert.decay_rate * P)
    assert ev[-1] < 0
    Ft, Pt = scaled_dense(blocks, cert.blocks["P0"], cert.blocks["P_followers"], cert.blocks)
    assert check_dense(Ft, Pt, cert.decay_rate).ok


def test_non_identical_chain_uses_per_follower_weights():
    rng = np.random.default_rng(9)
    L = random_hurwitz(rng, 2, 0.5)
    Fs = [random_hurwitz(rng, 2, 0.2 + 0.1 * k) for k in range(4)]
    E0 = np.zeros((2, 2))
    E0[1, 0] = 2.0
    blocks = ClosedLoopFleet.from_blocks(L, Fs, [(-1, E0), (0, E0), (1, E0), (2, E0)])
    cert = certify_composite(blocks)
    assert cert.certified and "weights" in cert.blocks
    assert cert.checks["dense_cross_check"]


def test_unstable_follower_block_not_certified():
    rng = np.random.default_rng(2)
    blocks = numpy_star(rng, 3)
    F = blocks.follower_blocks[0] + 1.0 * np.eye(4)
    bad = ClosedLoopFleet.from_blocks(blocks.leader_block, [F] * 3, blocks.couplings)
    cert = certify_composite(bad)
    assert not cert.certified and cert.decay_rate is None
    assert "no structured certificate" in cert.reason


def test_general_topology_refused_and_bad_shapes_raise():
    L = -np.eye(2)
    F = -np.eye(2)
    E = np.eye(2)
    blocks = ClosedLoopFleet.from_blocks(L, [F, F, F], [(-1, E), (-1, E), (0, E)])
    with pytest.raises(CertificateError, match="monolithic"):
        certify_composite(blocks)
    assert certify(blocks).method == "monolithic"
    with pytest.raises(CertificateError, match="shape"):
        ClosedLoopFleet.from_blocks(L, [F], [(-1, np.eye(3))])
    with pytest.raises(CertificateError, match="source"):
        ClosedLoopFleet.from_blocks(L, [F], [(0, E)])
    with pytest.raises(CertificateError, match="couplings"):
        ClosedLoopFleet.from_blocks(L, [F, F], [(-1, E)])
    with pytest.raises(CertificateError, match="square"):
        ClosedLoopFleet.from_blocks(np.ones((2, 3)), [F], [(-1, E)])


def test_fleet_without_distance_measurements_is_marginal_and_never_certified():
    from symform.fleet.spec import FleetSpec

    cl = FleetSpec.from_cli(spec_path=None, followers=3, measure_distance=False,
                            topology=None).design().closed_loop
    assert cl.max_real_eigenvalue() == pytest.approx(0.0, abs=1e-9)  # Section III
    for method in ("monolithic", "composite"):
        cert = certify(cl, method=method)
        assert not cert.certified and cert.decay_rate is None, method


def test_chain_lmi_design_gives_a_larger_weight_ratio():
    cl = spec(6, "chain").design().closed_loop
    alpha = 0.5 * -cl.max_real_eigenvalue()
    lyap = certify_composite(cl, alpha=alpha)
    lmi = certify_composite(cl, alpha=alpha, chain_design="lmi")
    assert lyap.certified and lmi.certified and lmi.checks["dense_cross_check"]
    assert lmi.blocks["ratio"] > 100 * lyap.blocks["ratio"]
    with pytest.raises(CertificateError, match="chain_design"):
        certify_composite(cl, chain_design="magic")
