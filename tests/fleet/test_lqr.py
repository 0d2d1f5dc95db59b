"""Decentralized LQR (Eq 28 ff.), closed loop (Eq 17) and block eigenvalues (Eq 18)."""

from __future__ import annotations

import json
from types import SimpleNamespace

import control
import numpy as np
import pytest
import scipy.linalg as la

from symform._jsonutil import dumps
from symform.errors import SolverError, SpecError
from symform.fleet import Fleet, design
from tests.fleet.conftest import A24, B24, match_spectra, six_dof_model


@pytest.fixture
def paper_fleet(paper_eq24, paper_eq26):
    return Fleet.leader_follower(paper_eq24, paper_eq26, 2)


def augmented(A, B, D):
    n, p = A.shape[0], D.shape[0]
    Aa = np.block([[A, np.zeros((n, p))], [D, np.zeros((p, p))]])
    return Aa, np.vstack([B, np.zeros((p, B.shape[1]))])


def test_gains_match_python_control(paper_fleet):
    d = design(paper_fleet)
    K0, _, _ = control.lqr(A24, B24, np.eye(5), np.eye(2))
    np.testing.assert_allclose(d.leader_gain, -np.asarray(K0), atol=1e-8)
    Aa, Ba = augmented(A24, B24, np.array([[-1.0, 0, 0, 0, 0]]))
    K1, _, _ = control.lqr(Aa, Ba, np.eye(6), np.eye(2))
    for K in d.follower_gains:
        np.testing.assert_allclose(K, -np.asarray(K1), atol=1e-8)


def test_care_residual_and_sign_convention(paper_fleet):
    Q = np.diag([1, 2, 3, 4, 5, 6.0])
    R = np.array([[2.0, 0.3], [0.3, 1.0]])
    d = design(paper_fleet, Q={"leader": "identity", "follower": Q}, R=R)
    P = d.riccati["follower"][0]
    block = paper_fleet.followers[0]
    A, B = block.A_aug, block.B_aug
    residual = P @ A + A.T @ P - P @ B @ np.linalg.solve(R, B.T @ P) + Q
    assert np.abs(residual).max() < 1e-9
    np.testing.assert_allclose(d.follower_gains[0], -np.linalg.solve(R, B.T @ P))
    assert np.all(np.linalg.eigvalsh(P) > 0)


def test_identical_followers_one_care(paper_eq24, paper_eq26):
    fleet = Fleet.leader_follower(paper_eq24, paper_eq26, 1000)
    d = design(fleet)
    assert d.care_solves == 2
    assert d.follower_gains[0] is d.follower_gains[-1]
    assert d.closed_loop.follower_blocks[0] is d.closed_loop.follower_blocks[-1]


def test_heterogeneous_one_care_per_distinct(paper_eq24, paper_eq26):
    models = [SimpleNamespace(**{**vars(paper_eq26), "A": A24 * (1 + 0.1 * (k % 3))})
              for k in range(7)]
    d = design(Fleet.leader_follower(paper_eq24, models))
    assert d.care_solves == 1 + 3
    assert len(d.to_dict()["followers"]) == 3


def scaled_followers(model, n, step):
    """n followers with distinct dynamics (A scaled), so dense eigen-solves stay accurate."""
    return [SimpleNamespace(**{**vars(model), "A": model.A * (1 + step * k)}) for k in range(n)]


@pytest.mark.parametrize("n", [1, 2, 7, 50])
def test_block_eigenvalues_match_dense_star(paper_eq24, paper_eq26, n):
    d = design(Fleet.leader_follower(paper_eq24, paper_eq26, n))
    dense = la.eigvals(d.closed_loop.Fc.toarray())
    assert match_spectra(d.eigenvalues(), dense) < 1e-6


@pytest.mark.parametrize("n, topology, step", [
    (2, "star", 0.01), (7, "star", 0.01), (50, "star", 0.01),
    # a chain's eigenvectors are badly conditioned (cond ~ 1e12 for 7 followers 1% apart),
    # so the dense reference needs well separated followers
    (2, "chain", 0.1), (7, "chain", 0.1),
])
def test_block_eigenvalues_match_dense_heterogeneous(paper_eq24, paper_eq26, n, topology, step):
    fleet = Fleet.leader_follower(paper_eq24, scaled_followers(paper_eq26, n, step),
                                  topology=topology)
    d = design(fleet)
    assert d.care_solves == 1 + n
    dense = la.eigvals(d.closed_loop.Fc.toarray())
    assert match_spectra(d.eigenvalues(), dense) < 1e-6


@pytest.mark.parametrize("n", [7, 20])
def test_block_eigenvalues_identical_chain(paper_eq24, paper_eq26, n):
    """Identical followers in a chain give Jordan blocks of size n, on which a dense
    eigen-solve is inaccurate (error ~ eps^(1/n)); check the multiset instead by the
    power sums trace(Fc^k) = sum lambda^k and by Fc - lambda I being singular."""
    d = design(Fleet.leader_follower(paper_eq24, paper_eq26, n, topology="chain"))
    Fc = d.closed_loop.Fc.toarray()
    ev = d.eigenvalues()
    P = np.eye(Fc.shape[0])
    for k in range(1, 5):
        P = P @ Fc
        assert abs(np.trace(P) - np.sum(ev**k)) < 1e-9 * max(1.0, abs(np.trace(P)))
    for lam in np.unique(np.round(ev, 9)):
        smin = np.linalg.svd(Fc - lam * np.eye(Fc.shape[0]), compute_uv=False)[-1]
        assert smin < 1e-8


@pytest.mark.parametrize("measure", [True, False])
def test_Fc_is_F_plus_GKH(paper_eq24, paper_eq26, measure):
    fleet = Fleet.leader_follower(paper_eq24, paper_eq26, 3, measure_distance=measure,
                                  topology="chain")
    d = design(fleet)
    K = la.block_diag(d.leader_gain, *d.follower_gains)
    expected = fleet.F.toarray() + fleet.G.toarray() @ K @ fleet.H.toarray()
    np.testing.assert_allclose(d.closed_loop.Fc.toarray(), expected, atol=1e-12)
    cl = d.closed_loop
    np.testing.assert_allclose(cl.leader_block, A24 + B24 @ d.leader_gain)
    src, M = cl.couplings[2]
    assert src == 1 and M.shape == (6, 6) and M[5, 0] == 1.0


def test_heterogeneous_6dof_like_eigenvalues():
    models = [six_dof_model(seed=s, roll_damping=1 + 0.2 * s) for s in range(4)]
    for k, m in enumerate(models):
        m.A = m.A * (1 + 0.05 * k)
    fleet = Fleet.leader_follower(models[0], models, topology="chain")
    d = design(fleet)
    dense = la.eigvals(d.closed_loop.Fc.toarray())
    assert match_spectra(d.eigenvalues(), dense) < 1e-6
    assert d.closed_loop.is_stable()


def test_no_distance_leaves_a_zero_per_follower(paper_eq24, paper_eq26):
    d = design(Fleet.leader_follower(paper_eq24, paper_eq26, 4, measure_distance=False))
    ev = d.eigenvalues()
    assert np.sum(np.abs(ev) < 1e-12) == 4
    assert d.to_dict()["fleet_max_real_eigenvalue"] == 0.0
    assert not d.closed_loop.is_stable()


def test_weights_diag_dict_and_scalar(paper_fleet):
    a = design(paper_fleet, Q={"leader": [1] * 5, "follower": np.eye(6).tolist()}, R=[1, 1])
    b = design(paper_fleet)
    np.testing.assert_allclose(a.leader_gain, b.leader_gain)
    c = design(paper_fleet, Q={"leader": [1, 1, 1, 1, 1], "follower": [1, 1, 1, 1, 1, 10]})
    assert not np.allclose(c.follower_gains[0], b.follower_gains[0])
    np.testing.assert_allclose(c.leader_gain, b.leader_gain)
    K, _, _ = control.lqr(*augmented(A24, B24, np.array([[-1.0, 0, 0, 0, 0]])),
                          np.diag([1, 1, 1, 1, 1, 10.0]), np.eye(2))
    np.testing.assert_allclose(c.follower_gains[0], -np.asarray(K), atol=1e-8)


def test_explicit_gains(paper_fleet):
    lqr = design(paper_fleet)
    given = design(paper_fleet, leader_gain=lqr.leader_gain.tolist(),
                   follower_gain=lqr.follower_gains[0].tolist())
    assert given.care_solves == 0
    assert match_spectra(given.eigenvalues(), lqr.eigenvalues()) < 1e-12
    assert given.to_dict()["leader"]["gain_source"] == "given"


def test_to_dict_contract_and_determinism(paper_fleet):
    d = design(paper_fleet)
    text = dumps(d)
    assert text == dumps(design(paper_fleet))
    data = json.loads(text)
    for role, cols in (("leader", 5), ("follower", 6)):
        assert np.array(data[role]["K"]).shape == (2, cols)
        ev = data[role]["closed_loop_eigenvalues"]
        assert len(ev) == cols and all(len(z) == 2 for z in ev)
    assert data["fleet_max_real_eigenvalue"] < 0
    assert "fleet max Re(lambda)" in d.format_table()


# --------------------------------------------------------------------------- bad input
def test_unstabilizable_leader_names_the_mode(paper_eq26):
    A = A24.copy()
    A[0, 0] = 0.5            # unstable surge ...
    B = B24.copy()
    B[0, 0] = 0.0            # ... and no thrust: uncontrollable
    leader = SimpleNamespace(A=A, B=B, states=list("uvrtd"), inputs=["a", "b"])
    fleet = Fleet.leader_follower(leader, SimpleNamespace(**{**vars(paper_eq26),
                                                            "E": np.eye(1, 5)}), 1)
    with pytest.raises(SolverError, match=r"leader: \(A, B\) is not stabilizable.*0\.5000"):
        design(fleet)


def test_unstabilizable_follower_error(paper_eq24, paper_eq26):
    """A follower without thrust cannot regulate its along-track error (mode 0)."""
    B = B24.copy()
    B[0, 0] = 0.0
    bad = SimpleNamespace(**{**vars(paper_eq26), "B": B})
    with pytest.raises(SolverError, match=r"follower.*not stabilizable.*lambda = 0\.0000"):
        design(Fleet.leader_follower(paper_eq24, bad, 2))


def test_undetectable_Q(paper_fleet):
    Q = np.diag([1, 1, 1, 1, 0.0])   # d_perp (an integrator) not weighted
    with pytest.raises(SolverError, match="leader.*not detectable.*lambda = 0.0000"):
        design(paper_fleet, Q={"leader": Q})


@pytest.mark.parametrize("Q, message", [
    (np.ones((5, 4)), "not square"),
    (np.diag([1, 1, 1, 1, -1.0]), "not positive semidefinite"),
    ([[1, 2], [0, 1]], "is 2x2 but the vehicle needs 5x5"),
    ([1, 1, 1], "3 diagonal entries but needs 5"),
    ("ones", "use \"identity\""),
    (np.triu(np.ones((5, 5))), "not symmetric"),
    ([[1, 2], [3]], "has rows of different lengths"),
])
def test_bad_Q(paper_fleet, Q, message):
    with pytest.raises(SpecError, match=message):
        design(paper_fleet, Q={"leader": Q})


@pytest.mark.parametrize("R", [np.zeros((2, 2)), np.diag([1.0, -1.0]), [[1.0, 0.0]]])
def test_bad_R(paper_fleet, R):
    with pytest.raises(SpecError, match="R for the leader"):
        design(paper_fleet, R=R)


def test_shared_Q_of_wrong_size_says_use_dict(paper_fleet):
    with pytest.raises(SpecError, match="Q for the follower is 5x5 but the vehicle needs 6x6"):
        design(paper_fleet, Q=np.eye(5))


@pytest.mark.parametrize("key, gain", [("leader_gain", np.zeros((2, 6))),
                                       ("follower_gain", np.zeros((2, 5))),
                                       ("follower_gain", [[1, 2], [3]])])
def test_wrong_gain_shape(paper_fleet, key, gain):
    with pytest.raises(SpecError, match=key):
        design(paper_fleet, **{key: gain})


def test_unknown_weight_key(paper_fleet):
    with pytest.raises(SpecError, match="unknown weight key"):
        design(paper_fleet, Q={"leaders": "identity"})


def test_heterogeneous_error_names_the_follower(paper_eq24, paper_eq26):
    B = B24.copy()
    B[0, 0] = 0.0
    bad = SimpleNamespace(**{**vars(paper_eq26), "B": B})
    fleet = Fleet.leader_follower(paper_eq24, [paper_eq26, bad, paper_eq26])
    with pytest.raises(SolverError, match=r"^follower 2: \(A, B\) is not stabilizable"):
        design(fleet)


def test_undetectable_follower_error_weight(paper_fleet):
    with pytest.raises(SolverError, match=r"follower: \(Q\^1/2, A\) is not detectable"):
        design(paper_fleet, Q={"follower": [1, 1, 1, 1, 1, 0]})


def test_members_in_to_dict(paper_eq24, paper_eq26):
    d = design(Fleet.leader_follower(paper_eq24, paper_eq26, 3)).to_dict()
    assert d["followers"][0]["members"] == [1, 2, 3] and d["followers"][0]["count"] == 3


@pytest.mark.parametrize("topology, acyclic", [([1, -1, 0], True), ([2, 0, 1], False),
                                               ([-1, 2, 1], False)])
def test_custom_topology_eigenvalues_match_dense(paper_eq24, paper_eq26, topology, acyclic):
    """A DAG of sources is block triangular after reordering (blocks are exact); a cycle of
    followers is not, and must not be reported by blocks: it has a marginal mode (the sum
    of the errors around the cycle is an integrator no follower sees)."""
    # distinct followers: identical ones in a chain form Jordan blocks, inaccurate densely
    fleet = Fleet.leader_follower(paper_eq24, scaled_followers(paper_eq26, 3, 0.1),
                                  topology=topology)
    assert fleet.acyclic is acyclic and not fleet.lower_block_triangular
    d = design(fleet)
    dense = la.eigvals(d.closed_loop.Fc.toarray())
    assert match_spectra(d.eigenvalues(), dense) < 1e-6
    assert d.closed_loop.max_real_eigenvalue() == pytest.approx(dense.real.max(), abs=1e-9)
    assert d.closed_loop.is_stable() is acyclic
    assert d.to_dict()["stable"] is acyclic


# --------------------------------------------------------------------------- feedforward
def _hand_built_feedforward(fleet, d):
    """F + G K H plus, per follower, -B_i K_i[:, u] in its own rows, source's u column."""
    K = la.block_diag(d.leader_gain, *d.follower_gains)
    Fc = fleet.F.toarray() + fleet.G.toarray() @ K @ fleet.H.toarray()
    offs = fleet.state_offsets
    for i, (block, Ki) in enumerate(zip(fleet.followers, d.follower_gains)):
        src = int(fleet.sources[i])
        u_src = offs[src + 1] + list(fleet.block(src).states).index("u")
        rows = slice(offs[i + 1], offs[i + 1] + block.n)
        Fc[rows, u_src] -= block.B @ Ki[:, block.states.index("u")]
    return Fc


@pytest.mark.parametrize("topology", ["star", "chain"])
def test_leader_speed_feedforward_is_in_the_designed_closed_loop(paper_eq24, paper_eq26,
                                                                 topology):
    fleet = Fleet.leader_follower(paper_eq24, paper_eq26, 3, topology=topology)
    plain = design(fleet)
    ff = design(fleet, leader_speed_feedforward=True)
    assert ff.leader_speed_feedforward and not plain.leader_speed_feedforward
    np.testing.assert_allclose(ff.closed_loop.Fc.toarray(), _hand_built_feedforward(fleet, ff),
                               atol=1e-12)
    # same gains, only off-diagonal blocks differ: the spectrum does not move
    np.testing.assert_array_equal(ff.follower_gains[0], plain.follower_gains[0])
    diff = ff.closed_loop.Fc.toarray() - plain.closed_loop.Fc.toarray()
    assert np.abs(diff).max() > 0.01
    offs = fleet.state_offsets
    for v in range(fleet.n_followers + 1):
        blk = slice(offs[v], offs[v + 1])
        assert not diff[blk, blk].any()
    np.testing.assert_array_equal(ff.eigenvalues(), plain.eigenvalues())
    # repeated eigenvalues of identical followers: dense solves agree to ~sqrt(eps)
    assert match_spectra(la.eigvals(ff.closed_loop.Fc.toarray()),
                         la.eigvals(plain.closed_loop.Fc.toarray())) < 1e-5
    assert ff.to_dict()["leader_speed_feedforward"] is True
    assert "leader_speed_feedforward" not in plain.to_dict()


def test_leader_speed_feedforward_changes_the_l2_gain_not_the_certificate(paper_eq24,
                                                                          paper_eq26):
    from symform.certify import certify, l2_gain

    fleet = Fleet.leader_follower(paper_eq24, paper_eq26, 2)
    plain, ff = design(fleet), design(fleet, leader_speed_feedforward=True)
    g_plain, g_ff = l2_gain(plain.closed_loop), l2_gain(ff.closed_loop)
    assert g_plain.verified and g_ff.verified
    assert g_plain.error_gain == pytest.approx(14.82, abs=0.01)  # issue 12: designed loop
    # issue 12: F[u_i, u_0] = +0.0747 and a gain near the simulated loop's 12.33 m per m/s
    assert ff.closed_loop.Fc[5, 0] - plain.closed_loop.Fc[5, 0] == pytest.approx(0.0747,
                                                                                abs=1e-4)
    assert 12.0 < g_ff.error_gain < 12.6
    cert = certify(ff.closed_loop, method="composite")
    assert cert.certified


def test_leader_speed_feedforward_bad_input(paper_eq24, paper_eq26):
    from symform.errors import InputTypeError

    fleet = Fleet.leader_follower(paper_eq24, paper_eq26, 2)
    for bad in ("yes", 1, None):
        with pytest.raises(InputTypeError, match="leader_speed_feedforward"):
            design(fleet, leader_speed_feedforward=bad)
    renamed = SimpleNamespace(**{**vars(paper_eq24), "states": ["s", "v", "r", "t", "d"]})
    fleet = Fleet.leader_follower(renamed, paper_eq26, 2)
    with pytest.raises(SpecError, match="surge speed state 'u'.*leader") as exc:
        design(fleet, leader_speed_feedforward=True)
    assert "\n" not in str(exc.value)


# --------------------------------------------------------------------------- closed loop
def test_closed_loop_offers_what_the_certificates_need(paper_eq24, paper_eq26):
    from symform.certify._args import as_closed_loop
    from symform.fleet import ClosedLoopFleet

    fleet = Fleet.leader_follower(paper_eq24, paper_eq26, 4, topology="chain")
    d = design(fleet)
    cl = d.closed_loop
    # chain: follower 1 measures the leader, 2..4 the previous follower: two groups
    assert [(g.representative, g.count, g.from_leader) for g in cl.groups] == [
        (0, 1, True), (1, 3, False)]
    assert cl.groups is cl.groups  # computed once
    assert cl.topology == "chain" and cl.n_states == fleet.n_states == 5 + 4 * 6
    assert cl.leader_states == tuple(fleet.leader.states)
    assert cl.follower_state_names(2) == tuple(fleet.followers[2].states) + ("e_x",)
    assert cl.state_names == fleet.state_names
    np.testing.assert_array_equal(cl.dense(), cl.Fc.toarray())
    np.testing.assert_array_equal(cl.representatives, [0, 1, 1, 1])
    # the numpy constructor gives the same closed loop, validated
    again = ClosedLoopFleet.from_blocks(cl.leader_block, cl.follower_blocks, cl.couplings)
    np.testing.assert_array_equal(again.dense(), cl.dense())
    np.testing.assert_array_equal(again.eigenvalues(), cl.eigenvalues())
    # certify consumes the design's object itself (nothing re-derived)
    assert as_closed_loop(cl) is cl and as_closed_loop(d) is cl
    sys = cl.to_control()
    assert sys.nstates == cl.n_states and sys.state_labels == list(fleet.state_names)
    np.testing.assert_array_equal(sys.A, cl.dense())


def test_dense_closed_loop_refused_above_the_memory_budget(paper_eq24, paper_eq26):
    from symform.errors import ResourceLimitError
    from symform.limits import memory_limit

    cl = design(Fleet.leader_follower(paper_eq24, paper_eq26, 100)).closed_loop
    with memory_limit(8 * cl.n_states**2 - 1), pytest.raises(ResourceLimitError,
                                                             match="dense F_c"):
        cl.dense()
