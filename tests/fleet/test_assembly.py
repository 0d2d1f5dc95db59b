"""Assembly of F, G, H (Eq 12-14): ordering, topologies, sharing, LBT check, bad input."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from symform._jsonutil import dumps
from symform.errors import ModelError, SpecError
from symform.fleet import Fleet
from tests.fleet.conftest import A24, B24, D27, E27, six_dof_model


def dense_paper_F(n: int, measure_distance: bool = True):
    """F, G, H of Eq 14 written out block by block from the paper's layout."""
    N = 5 + 6 * n
    F = np.zeros((N, N))
    G = np.zeros((N, 2 * (n + 1)))
    H = np.zeros((N, N))
    F[:5, :5] = A24
    G[:5, :2] = B24
    H[:5, :5] = np.eye(5)
    for i in range(1, n + 1):
        o = 5 + 6 * (i - 1)
        F[o:o + 5, o:o + 5] = A24
        F[o + 5, o:o + 5] = D27
        F[o + 5, :5] = E27
        G[o:o + 5, 2 * i:2 * i + 2] = B24
        H[o:o + 5, o:o + 5] = np.eye(5)
        H[o + 5, o + 5] = 1.0 if measure_distance else 0.0
    return F, G, H


@pytest.mark.parametrize("n", [1, 2, 5])
@pytest.mark.parametrize("measure", [True, False])
def test_star_matches_paper_layout(paper_eq24, paper_eq26, n, measure):
    fleet = Fleet.leader_follower(paper_eq24, paper_eq26, n, measure_distance=measure)
    F, G, H = dense_paper_F(n, measure)
    np.testing.assert_array_equal(fleet.F.toarray(), F)
    np.testing.assert_array_equal(fleet.G.toarray(), G)
    np.testing.assert_array_equal(fleet.H.toarray(), H)
    assert fleet.F.format == "csr" and fleet.G.format == "csr" and fleet.H.format == "csr"
    assert fleet.lower_block_triangular


def test_derived_models_give_the_paper_fleet():
    """The default models come from paper-remus-3dof and reproduce Eq 24/26 in F."""
    from symform.fleet.vehicle import paper_leader_follower

    leader, follower = paper_leader_follower(1.5)
    fleet = Fleet.leader_follower(leader, follower, 2)
    F, G, H = dense_paper_F(2)
    np.testing.assert_allclose(fleet.F.toarray(), F, atol=5e-3)
    np.testing.assert_allclose(fleet.G.toarray(), G, atol=5e-3)
    np.testing.assert_array_equal(fleet.H.toarray(), H)


def test_names_follow_the_paper_ordering(paper_eq24, paper_eq26):
    fleet = Fleet.leader_follower(paper_eq24, paper_eq26, 2)
    assert fleet.state_names == [
        "u_0", "v_0", "r_0", "theta_p_0", "d_perp_0",
        "u_1", "v_1", "r_1", "theta_p_1", "d_perp_1", "e_x_1",
        "u_2", "v_2", "r_2", "theta_p_2", "d_perp_2", "e_x_2",
    ]
    assert fleet.input_names == ["thrust_0", "rudder_0", "thrust_1", "rudder_1",
                                 "thrust_2", "rudder_2"]
    assert fleet.output_names[5] == "y_u_1" and len(fleet.output_names) == fleet.n_outputs
    assert (fleet.n_states, fleet.n_inputs, fleet.n_outputs) == (17, 6, 17)


def test_no_distance_zeroes_C_i2_only(paper_eq24, paper_eq26):
    fleet = Fleet.leader_follower(paper_eq24, paper_eq26, 3, measure_distance=False)
    H = fleet.H.toarray()
    err = [k for k, s in enumerate(fleet.state_names) if s.startswith("e_x")]
    assert len(err) == 3
    assert not H[:, err].any() and not H[err, :].any()
    others = [k for k in range(fleet.n_states) if k not in err]
    np.testing.assert_array_equal(H[np.ix_(others, others)], np.eye(len(others)))


def test_chain_regulates_to_previous_follower(paper_eq24, paper_eq26):
    fleet = Fleet.leader_follower(paper_eq24, paper_eq26, 3, topology="chain")
    F = fleet.F.toarray()
    names = fleet.state_names
    for i, src in ((1, "u_0"), (2, "u_1"), (3, "u_2")):
        row = F[names.index(f"e_x_{i}")]
        nz = {names[k]: row[k] for k in np.flatnonzero(row)}
        assert nz == {src: 1.0, f"u_{i}": -1.0}
    assert fleet.topology == "chain" and fleet.lower_block_triangular
    assert [s for s, _ in fleet.couplings] == [-1, 0, 1]


def test_forward_reference_is_not_lbt(paper_eq24, paper_eq26):
    """A follower regulating to a *later* follower breaks the LBT form; the check sees it."""
    fleet = Fleet.leader_follower(paper_eq24, paper_eq26, 2, topology=[1, -1])
    assert not fleet.lower_block_triangular
    assert fleet.to_dict()["lower_block_triangular"] is False


def test_identical_followers_share_one_block(paper_eq24, paper_eq26):
    fleet = Fleet.leader_follower(paper_eq24, paper_eq26, 100_000)
    assert fleet.followers[0] is fleet.followers[-1]
    assert len(fleet.distinct_followers) == 1
    assert fleet.n_states == 5 + 6 * 100_000
    assert fleet.F.nnz == 8 + 100_000 * (8 + 2)
    assert fleet.lower_block_triangular
    d = fleet.to_dict()
    assert len(d["state_names"]) == fleet.n_states and d["state_names"][-1] == "e_x_100000"


def test_heterogeneous_followers(paper_eq24, paper_eq26):
    slow = SimpleNamespace(**{**vars(paper_eq26), "A": A24 * 1.1})
    copy = SimpleNamespace(**vars(paper_eq26))  # equal content, distinct object
    fleet = Fleet.leader_follower(paper_eq24, [paper_eq26, slow, copy], topology="chain")
    assert fleet.n_followers == 3
    assert fleet.followers[0] is fleet.followers[2]
    assert fleet.followers[1] is not fleet.followers[0]
    F = fleet.F.toarray()
    np.testing.assert_allclose(F[11:16, 11:16], A24 * 1.1)
    np.testing.assert_allclose(F[17:22, 17:22], A24)


def test_three_axis_error_without_D_E(six_dof_like):
    """Without D/E the follower gets e = [e_x e_y e_z] with D = [-I 0], E = [I 0] on u v w."""
    fleet = Fleet.leader_follower(six_dof_like, six_dof_like, 2)
    block = fleet.followers[0]
    assert block.error_names == ("e_x", "e_y", "e_z")
    D = np.zeros((3, 8))
    D[[0, 1, 2], [0, 1, 2]] = -1
    np.testing.assert_array_equal(block.D, D)
    F = fleet.F.toarray()
    e_rows = [fleet.state_names.index(f"e_{a}_2") for a in "xyz"]
    np.testing.assert_array_equal(F[np.ix_(e_rows, range(8))], -D)   # E on the leader's u v w
    assert fleet.n_states == 8 + 2 * 11


def test_three_axis_error_for_heterogeneous_chain():
    """A chain between different 6DOF-like followers matches the velocity states by name."""
    a, b = six_dof_model(seed=1), six_dof_model(roll_damping=2.0, seed=2)
    b.states = ["v", "u", "w", "p", "q", "r", "phi", "theta"]  # same names, other order
    b.A = b.A[np.ix_([1, 0, 2, 3, 4, 5, 6, 7], [1, 0, 2, 3, 4, 5, 6, 7])]
    b.B = b.B[[1, 0, 2, 3, 4, 5, 6, 7]]
    fleet = Fleet.leader_follower(a, [a, b], topology="chain")
    F = fleet.F.toarray()
    names = fleet.state_names
    row = F[names.index("e_x_2")]
    assert {names[k]: row[k] for k in np.flatnonzero(row)} == {"u_1": 1.0, "u_2": -1.0}


def test_to_dict_is_json_with_contract_keys(paper_eq24, paper_eq26):
    fleet = Fleet.leader_follower(paper_eq24, paper_eq26, 2)
    d = json.loads(dumps(fleet))
    for key in ("n_states", "n_inputs", "n_outputs", "lower_block_triangular", "state_names"):
        assert key in d
    assert d["lower_block_triangular"] is True
    assert "lower block triangular: yes" in fleet.format_table()


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("n", [0, -1, 2.5, True, "2"])
def test_bad_follower_count(paper_eq24, paper_eq26, n):
    with pytest.raises(SpecError, match="follower"):
        Fleet.leader_follower(paper_eq24, paper_eq26, n)


def test_unknown_topology(paper_eq24, paper_eq26):
    with pytest.raises(SpecError, match="unknown topology 'ring'"):
        Fleet.leader_follower(paper_eq24, paper_eq26, 2, topology="ring")


@pytest.mark.parametrize("topology", [[0, -1], [-1, 5], [-1]])
def test_bad_custom_topology(paper_eq24, paper_eq26, topology):
    with pytest.raises(SpecError, match="topology"):
        Fleet.leader_follower(paper_eq24, paper_eq26, 2, topology=topology)


def test_mismatched_A_B(paper_eq24, paper_eq26):
    bad = SimpleNamespace(**{**vars(paper_eq24), "B": B24[:4]})
    with pytest.raises(ModelError, match="B has 4 rows"):
        Fleet.leader_follower(bad, paper_eq26, 2)
    bad = SimpleNamespace(**{**vars(paper_eq26), "B": B24[:3]})
    with pytest.raises(ModelError, match="B has 3 rows"):
        Fleet.leader_follower(paper_eq24, bad, 2)


def test_non_square_A(paper_eq24, paper_eq26):
    bad = SimpleNamespace(**{**vars(paper_eq24), "A": A24[:4]})
    with pytest.raises(ModelError, match="square"):
        Fleet.leader_follower(bad, paper_eq26, 2)


def test_bad_D_E(paper_eq24, paper_eq26):
    bad = SimpleNamespace(**{**vars(paper_eq26), "D": np.array([[-1.0, 0, 0]])})
    with pytest.raises(ModelError, match="D has 3 columns"):
        Fleet.leader_follower(paper_eq24, bad, 2)
    bad = SimpleNamespace(**{**vars(paper_eq26), "E": np.array([[1.0, 0, 0, 0]])})
    with pytest.raises(ModelError, match="E has 4 columns"):
        Fleet.leader_follower(paper_eq24, bad, 2)


def test_no_error_model_without_velocities(paper_eq24):
    with pytest.raises(ModelError, match="no D/E"):
        Fleet.leader_follower(paper_eq24, paper_eq24, 2)


def test_list_length_mismatch(paper_eq24, paper_eq26):
    with pytest.raises(SpecError, match="3 but 2"):
        Fleet.leader_follower(paper_eq24, [paper_eq26, paper_eq26], 3)


def test_non_finite_matrix(paper_eq24, paper_eq26):
    A = A24.copy()
    A[0, 0] = np.nan
    with pytest.raises(ModelError, match="NaN"):
        Fleet.leader_follower(SimpleNamespace(A=A, B=B24), paper_eq26, 1)


def test_followers_at_their_own_trim():
    """Heterogeneous by trim: each follower linearized at its own speed (Eq 23's U)."""
    from symform import vehicles
    from symform.fleet import design, fixed_modes
    from symform.fleet.vehicle import augment_formation_error, augment_path_following

    model = vehicles.load("paper-remus-3dof")
    leader = augment_path_following(model, 1.5)
    followers = [augment_formation_error(augment_path_following(model, u))
                 for u in (1.3, 1.5, 1.7)]
    fleet = Fleet.leader_follower(leader, followers, topology="chain")
    assert len(fleet.distinct_followers) == 3
    F = fleet.F.toarray()
    names = fleet.state_names
    for i, u in enumerate((1.3, 1.5, 1.7), start=1):
        assert F[names.index(f"d_perp_{i}"), names.index(f"theta_p_{i}")] == pytest.approx(u)
    assert fixed_modes(fleet).modes.size == 0
    d = design(fleet)
    assert d.care_solves == 4 and d.closed_loop.is_stable()


def test_block_pattern_and_small_matrices(paper_eq24, paper_eq26):
    star = Fleet.leader_follower(paper_eq24, paper_eq26, 3)
    assert star.block_pattern() == ["A...", "EA..", "E.A.", "E..A"]
    chain = Fleet.leader_follower(paper_eq24, paper_eq26, 3, topology="chain")
    assert chain.block_pattern() == ["A...", "EA..", ".EA.", "..EA"]
    assert "EA.." in chain.format_table()
    d = json.loads(dumps(star))
    np.testing.assert_array_equal(np.array(d["F"]), star.F.toarray())
    assert "F" not in Fleet.leader_follower(paper_eq24, paper_eq26, 20).to_dict()
