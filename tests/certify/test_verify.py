"""The independent numpy verification: accepts true certificates, rejects false ones."""

import numpy as np
import pytest
import scipy.linalg as sla

from symform.certify import MARGIN, check_dense, decay_rate_from_P
from symform.certify.verify import check_star

from .conftest import numpy_star, random_hurwitz


def lyap(F, alpha=0.0):
    Fa = F + alpha * np.eye(F.shape[0])
    return sla.solve_continuous_lyapunov(Fa.T, -np.eye(F.shape[0]))


def test_lyapunov_solution_is_accepted_and_decay_matches_spectrum():
    rng = np.random.default_rng(0)
    F = random_hurwitz(rng, 5, 0.7)
    ver = check_dense(F, lyap(F, 0.5), 0.5)
    assert ver.ok, ver.reason
    assert ver.checks["residual_max_eig"] < 0
    # The pencil bound of any valid P lies between the level and the spectral bound.
    rate = decay_rate_from_P(F, lyap(F, 0.6))
    assert 0.6 <= rate <= 0.7 + 1e-9


def test_decay_rate_from_P_is_exact_for_a_normal_matrix():
    F = np.diag([-1.0, -2.0, -3.5])
    assert decay_rate_from_P(F, np.eye(3)) == pytest.approx(1.0)


def test_unstable_matrix_rejected_for_any_P():
    F = np.array([[0.1, 1.0], [0.0, -1.0]])
    for P in (np.eye(2), np.diag([1.0, 10.0]), lyap(F - 0.2 * np.eye(2))):
        assert not check_dense(F, P, 0.0).ok


def test_indefinite_or_asymmetric_P_rejected():
    F = -np.eye(2)
    assert "positive definite" in check_dense(F, np.diag([1.0, -1e-3]), 0.0).reason
    assert "symmetric" in check_dense(F, np.array([[1.0, 0.5], [0.0, 1.0]]), 0.0).reason
    assert not check_dense(F, np.diag([1.0, 0.5 * MARGIN]), 0.0).ok


def test_decay_rate_above_the_certified_level_rejected():
    F = np.diag([-1.0, -2.0])
    assert check_dense(F, np.eye(2), 0.99).ok
    assert not check_dense(F, np.eye(2), 1.0).ok  # residual singular: no margin
    assert not check_dense(F, np.eye(2), 1.01).ok


def test_star_check_agrees_with_dense_check():
    rng = np.random.default_rng(3)
    blocks = numpy_star(rng, 3)
    alpha = 0.1
    P0, Pf = lyap(blocks.leader_block, alpha), lyap(blocks.follower_blocks[0], alpha)
    Fc = blocks.dense()
    for a0 in (1e-3, 1e6):
        P = sla.block_diag(a0 * P0, Pf, Pf, Pf)
        star = check_star(blocks, P0, a0, {0: Pf}, alpha)
        dense = check_dense(Fc, P, alpha)
        assert star.ok == dense.ok
    assert check_star(blocks, P0, 1e6, {0: Pf}, alpha).ok
