"""Exact (rational) verification and the transient bound of certificates (issue 13)."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from symform.certify import Certificate, ClosedLoopFleet, certify_composite, certify_monolithic
from symform.certify.exact import (
    ExactResult,
    exact_positive_definite,
    prove_dense,
    prove_star,
    transient_bound,
    with_exact,
)

from .conftest import numpy_star

FUZZ = settings(max_examples=60, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])


def test_exact_positive_definite_decides_sylvester():
    assert exact_positive_definite(np.array([[2, 1], [1, 2]], dtype=object))[0]
    # positive semidefinite but singular: not positive definite
    assert not exact_positive_definite(np.array([[1, 1], [1, 1]], dtype=object))[0]
    ok, k = exact_positive_definite(np.array([[1, 2], [2, 1]], dtype=object))
    assert not ok and k == 1
    # a rational matrix whose float rounding would look positive definite
    eps = Fraction(1, 10**30)
    M = np.array([[Fraction(1), Fraction(1)], [Fraction(1), Fraction(1) - eps]], dtype=object)
    assert not exact_positive_definite(M)[0]
    assert np.linalg.eigvalsh(np.array(M, dtype=float))[0] >= -1e-15  # float cannot tell


def _lyap(F: np.ndarray, alpha: float) -> np.ndarray:
    n = F.shape[0]
    P = sla.solve_continuous_lyapunov((F + alpha * np.eye(n)).T, -np.eye(n))
    return 0.5 * (P + P.T)


@FUZZ
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 5),
       kind=st.sampled_from(["stable", "marginal", "unstable"]),
       frac=st.floats(0.05, 1.2))
def test_fuzz_exact_never_disagrees_with_eigen_solve(seed, n, kind, frac):
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(n, n))
    shift = {"stable": 0.5, "marginal": 0.0, "unstable": -0.3}[kind]
    F = M - (np.max(np.linalg.eigvals(M).real) + shift) * np.eye(n)
    if kind == "marginal" and n >= 2:
        # an exact zero eigenvalue (a zero row) - the float shift above is inexact
        F[0, :] = 0.0
        F[:, 0] *= 0.5
    abscissa = float(np.max(np.linalg.eigvals(F).real))
    alpha = frac * max(-abscissa, 0.1)
    P = _lyap(F, 0.9 * alpha if abscissa < 0 else 0.0)
    res = prove_dense(F, P, alpha)
    if res.ok:
        assert abscissa < -alpha, (kind, abscissa, alpha)
    if kind != "stable":
        assert not res.ok


@pytest.mark.parametrize("kind", ["marginal", "unstable"])
def test_monolithic_never_certifies_marginal_or_unstable(kind):
    F = np.array([[0.0, 1.0], [-1.0, 0.0]]) if kind == "marginal" \
        else np.array([[0.1, 1.0], [0.0, -1.0]])
    cert = certify_monolithic(F)
    assert not cert.certified and cert.decay_rate is None


def test_monolithic_is_proved_exactly():
    F = np.array([[-1.0, 3.0, 0.0], [0.0, -0.5, 1.0], [0.2, 0.0, -2.0]])
    cert = certify_monolithic(F)
    d = cert.to_dict()
    assert cert.certified and d["verification"] == "exact"
    assert "exact rational" in cert.reason
    assert np.max(np.linalg.eigvals(F).real) < -cert.decay_rate
    assert d["transient_bound"] == pytest.approx(np.sqrt(np.linalg.cond(cert.P)), rel=1e-6)


def test_failed_exact_proof_revokes():
    cert = Certificate.proven("monolithic", 0.5, "verified", P=np.eye(2))
    out = with_exact(cert, ExactResult(False, "exact", "exact check: minor 2 <= 0"), (1.0, 0.0))
    assert not out.certified and "exact proof failed" in out.reason
    kept = with_exact(cert, ExactResult(False, "float", "too large"), (1.0, 0.0))
    assert kept.certified and kept.extras["verification"] == "float"


def test_dense_too_large_is_float_only():
    F = -np.eye(70)
    res = prove_dense(F, np.eye(70), 0.5)
    assert not res.ok and res.verification == "float" and "70 states" in res.reason
    assert prove_dense(F, np.eye(70), 0.5, max_states=80).ok


def test_star_exact_rejects_too_small_leader_weight():
    rng = np.random.default_rng(3)
    b = numpy_star(rng, 5, coupling=5.0)
    cert = certify_composite(b)
    assert cert.certified and cert.extras["verification"] == "exact"
    bl = cert.blocks
    alpha = cert.decay_rate
    assert prove_star(b, bl["P0"], bl["a0"], bl["P_followers"], alpha).ok
    # the Schur condition needs a0 >= a0*/... ; a tiny weight must fail exactly
    bad = prove_star(b, bl["P0"], bl["a0"] * 1e-6, bl["P_followers"], alpha)
    assert not bad.ok and bad.verification == "exact" and "Schur" in bad.reason


def test_composite_100k_identical_followers_is_exact_and_fast():
    rng = np.random.default_rng(4)
    b = numpy_star(rng, 100_000)
    cert = certify_composite(b)
    assert cert.certified and cert.extras["verification"] == "exact"
    assert cert.extras["exact_seconds"] < 1.0


def test_transient_bound_trades_decay_rate_when_the_limit_is_met():
    rng = np.random.default_rng(0)
    b = numpy_star(rng, 4, coupling=3.0)
    fast = certify_composite(b, max_transient_bound=1e12)
    assert fast.extras["transient_limit_met"]
    target = 0.8 * fast.extras["transient_bound"]
    slow = certify_composite(b, max_transient_bound=target)
    assert slow.certified and slow.extras["transient_limit_met"]
    assert slow.extras["transient_bound"] <= target
    assert slow.decay_rate < fast.decay_rate
    assert "lowered" in slow.extras["transient_note"]
    assert fast.extras["transient_bound"] == pytest.approx(
        transient_bound(blocks=b, P0=fast.blocks["P0"], Pf=fast.blocks["P_followers"],
                        info={"a0": fast.blocks["a0"]})[0])


def test_long_chain_states_why_the_bound_is_large():
    rng = np.random.default_rng(1)
    L = -np.eye(2) + 0.1 * rng.normal(size=(2, 2))
    F = -0.5 * np.eye(3)
    E0 = np.zeros((3, 2))
    E0[2, 0] = 20.0
    Ef = np.zeros((3, 3))
    Ef[2, 0] = 20.0
    b = ClosedLoopFleet.identical(L, F, E0, 100_000, "chain", Ef)
    cert = certify_composite(b)
    assert cert.certified and cert.extras["verification"] == "exact"
    assert not cert.extras["transient_limit_met"]
    assert cert.extras["transient_bound_log10"] > 100
    assert "geometric weights" in cert.extras["transient_note"]
