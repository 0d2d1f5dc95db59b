"""Bad input to the certify layer: clear one-line SymformErrors, never a false certificate."""

from __future__ import annotations

import dataclasses
import warnings

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from symform.certify import (
    Certificate,
    ClosedLoopFleet,
    certify,
    certify_composite,
    certify_monolithic,
    certify_robust,
    certify_spec,
    common_lyapunov,
    l2_gain,
)
from symform.certify.certificate import fmt
from symform.certify.monolithic import MONOLITHIC_MAX_STATES, lmi_memory_estimate
from symform.errors import (
    CertificateError,
    InputTypeError,
    ResourceLimitError,
    SpecError,
    SymformError,
)
from symform.limits import memory_limit

from .conftest import random_hurwitz, spec

FAST = settings(max_examples=25, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])


def raises_one_line(exc_type, fn, *args, match: str | None = None, **kwargs):
    """Call ``fn``; assert it raises ``exc_type`` (a SymformError) with a one-line message."""
    with pytest.raises(exc_type, match=match) as info:
        fn(*args, **kwargs)
    assert isinstance(info.value, SymformError), type(info.value)
    text = str(info.value)
    assert text and "\n" not in text and "\r" not in text, text
    return info.value


def never_certified(fn, *args, **kwargs) -> None:
    """``fn`` either refuses with a one-line SpecError or returns a negative certificate."""
    try:
        cert = fn(*args, **kwargs)
    except SpecError as exc:
        assert "\n" not in str(exc)
        return
    assert not cert.certified and cert.decay_rate is None and not cert.verified
    assert "\n" not in cert.reason


def unstable_matrix(rng: np.random.Generator, n: int, abscissa: float) -> np.ndarray:
    """A random ``n x n`` matrix whose largest eigenvalue real part is ``abscissa``."""
    M = rng.normal(size=(n, n))
    return M - (np.max(np.linalg.eigvals(M).real) - abscissa) * np.eye(n)


def marginal_matrix(rng: np.random.Generator, n: int) -> np.ndarray:
    """A stable random matrix plus an exact eigenvalue 0 or pair +-i w (block diagonal)."""
    S = random_hurwitz(rng, n, 0.5)
    w = float(rng.uniform(0.0, 2.0))
    J = np.array([[0.0, w], [-w, 0.0]]) if rng.random() < 0.5 else np.zeros((1, 1))
    M = np.block([[S, np.zeros((n, J.shape[0]))], [np.zeros((J.shape[0], n)), J]])
    Q = np.linalg.qr(rng.normal(size=M.shape))[0]
    return Q @ M @ Q.T


ALPHAS = [None, -3.0, -0.5, 0.0, 1e-9, 0.1, 2.0]


# ------------------------------------------------------------------ property: no false
@FAST
@given(seed=st.integers(0, 10_000), n=st.integers(1, 4), shift=st.floats(0.0, 3.0),
       marginal=st.booleans(), alpha=st.sampled_from(ALPHAS),
       method=st.sampled_from(["auto", "monolithic"]))
def test_unstable_or_marginal_matrices_never_certified(seed, n, shift, marginal, alpha, method):
    rng = np.random.default_rng(seed)
    M = marginal_matrix(rng, n) if marginal else unstable_matrix(rng, n, shift)
    opts = {} if alpha is None else {"alpha": alpha}
    never_certified(certify, M, method=method, **opts)
    never_certified(certify_monolithic, M, **opts)
    never_certified(common_lyapunov_cert, M, alpha)


def common_lyapunov_cert(M, alpha):
    a, P, why = common_lyapunov([M], alpha=alpha)
    assert a is None and P is None
    return Certificate.not_certified("robust", why)


def random_fleet(rng, n_followers: int, topology: str, bad: str, marginal: bool) -> ClosedLoopFleet:
    n0, nf = 3, 3
    L = random_hurwitz(rng, n0, 0.4)
    F = random_hurwitz(rng, nf, 0.3)
    if marginal:
        X = np.zeros((3, 3))
        X[:2, :2] = random_hurwitz(rng, 2, 0.3)  # eigenvalue exactly 0 in the last state
    else:
        X = unstable_matrix(rng, 3, float(rng.uniform(0.0, 1.0)))
    if bad == "leader":
        L = X
    else:
        F = X
    E0 = np.zeros((nf, n0))
    E0[-1, 0] = 1.0
    Ef = np.zeros((nf, nf))
    Ef[-1, 0] = 1.0
    return ClosedLoopFleet.identical(L, F, E0, n_followers, topology, Ef)


@FAST
@given(seed=st.integers(0, 10_000), n=st.integers(1, 3),
       topology=st.sampled_from(["star", "chain"]), bad=st.sampled_from(["leader", "follower"]),
       marginal=st.booleans(), alpha=st.sampled_from(ALPHAS))
def test_unstable_or_marginal_fleets_never_certified_by_any_method(seed, n, topology, bad,
                                                                   marginal, alpha):
    blocks = random_fleet(np.random.default_rng(seed), n, topology, bad, marginal)
    opts = {} if alpha is None else {"alpha": alpha}
    for method in ("auto", "monolithic", "composite"):
        never_certified(certify, blocks, method=method, **opts)
    for design in ("lyapunov", "lmi"):
        never_certified(certify_composite, blocks, chain_design=design, **opts)
    stable = ClosedLoopFleet.identical(random_hurwitz(np.random.default_rng(seed + 1), 3, 0.4),
                                   random_hurwitz(np.random.default_rng(seed + 2), 3, 0.3),
                                   blocks.couplings[0][1], n, topology,
                                   blocks.couplings[-1][1] if n > 1 else None)
    never_certified(certify_robust, [blocks], **opts)
    never_certified(certify_robust, [stable, blocks], **opts)
    never_certified(certify, None, method="robust", vertices=[stable, blocks], **opts)
    if bad == "follower":
        assert not l2_gain(blocks).verified


@settings(max_examples=5, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(k=st.floats(15.0, 200.0), alpha=st.sampled_from([None, -3.0, 0.0, 0.1]))
def test_destabilizing_explicit_gains_never_certified(k, alpha):
    from symform.fleet import design

    fleet = spec(2).fleet()
    good = spec(2).design()
    K0 = np.array(good.leader_gain, dtype=float)
    K0[0, 0] = k  # positive surge feedback: u_dot = (-0.37 + 0.03 k) u is unstable
    bad = design(fleet, leader_gain=K0, follower_gain=good.follower_gains[0])
    assert bad.closed_loop.max_real_eigenvalue() > 0
    opts = {} if alpha is None else {"alpha": alpha}
    for method in ("auto", "monolithic", "composite"):
        never_certified(certify, bad.closed_loop, method=method, **opts)


# ------------------------------------------------------------------ the alpha rule
@pytest.fixture(scope="module")
def unstable_spec(tmp_path_factory):
    from symform.fleet.spec import FleetSpec

    path = tmp_path_factory.mktemp("bad") / "bad.toml"
    path.write_text(
        "[fleet]\nfollowers = 2\n[design]\n"
        "leader_gain = [[40, 0, 0, 0, 0], [0, -1.27, 1.46, 3.04, 1.0]]\n"
        "follower_gain = [[-2.49, 0, 0, 0, 0, 1.0], [0, -1.27, 1.46, 3.04, 1.0, 0]]\n")
    return FleetSpec.from_toml(path)


@pytest.mark.parametrize("alpha", [-3.0, -0.5, 0.0, -0.0, np.float64(-1.0), -1])
@pytest.mark.parametrize("method", ["auto", "monolithic", "composite"])
def test_non_positive_alpha_refused_everywhere(alpha, method):
    err = raises_one_line(SpecError, certify, np.eye(3), method="monolithic", alpha=alpha,
                          match="alpha")
    assert "> 0" in str(err)
    raises_one_line(SpecError, certify_spec, spec(2), method=method, alpha=alpha, match="alpha")
    blocks = random_fleet(np.random.default_rng(0), 2, "star", "leader", False)
    raises_one_line(SpecError, certify, blocks, method=method, alpha=alpha, match="alpha")
    raises_one_line(SpecError, certify_composite, blocks, alpha=alpha, match="alpha")
    raises_one_line(SpecError, certify_robust, [blocks], alpha=alpha, match="alpha")
    raises_one_line(SpecError, common_lyapunov, [-np.eye(2)], alpha=alpha, match="alpha")


def test_unstable_spec_with_negative_alpha_is_refused_and_without_is_not_certified(unstable_spec):
    for method in ("auto", "monolithic", "composite"):
        raises_one_line(SpecError, certify_spec, unstable_spec, method=method, alpha=-3.0)
        cert = certify_spec(unstable_spec, method=method)
        assert not cert.certified and cert.decay_rate is None


def test_hundred_thousand_followers_with_negative_alpha_refused():
    raises_one_line(SpecError, certify_spec, spec(100_000), method="composite", alpha=-3.0)


def test_marginal_fleet_not_certified_and_negative_alpha_refused():
    from symform.fleet.spec import FleetSpec

    marginal = FleetSpec.from_cli(spec_path=None, followers=2, measure_distance=False,
                                  topology="star")
    for method in ("auto", "monolithic", "composite"):
        raises_one_line(SpecError, certify_spec, marginal, method=method, alpha=-0.5)
        assert not certify_spec(marginal, method=method).certified


def test_numpy_scalar_alpha_accepted():
    cert = certify(-np.eye(2), method="monolithic", alpha=np.float64(0.1))
    assert cert.certified and cert.decay_rate >= 0.1
    cert = certify_composite(_stable_star(), alpha=np.float32(0.05))
    assert cert.certified and cert.decay_rate == pytest.approx(0.05)


def _stable_star() -> ClosedLoopFleet:
    rng = np.random.default_rng(5)
    E = np.zeros((3, 3))
    E[-1, 0] = 1.0
    return ClosedLoopFleet.identical(random_hurwitz(rng, 3, 0.4), random_hurwitz(rng, 3, 0.3), E, 3)


# ------------------------------------------------------------------ Certificate itself
@pytest.mark.parametrize("rate", [None, 0.0, -3.0, float("nan"), float("-inf")])
def test_certificate_refuses_certified_without_positive_decay_rate(rate):
    raises_one_line(CertificateError, Certificate, True, "monolithic", rate, True, "x")
    with pytest.raises(ValueError):
        Certificate(True, "monolithic", rate, True, "x")


def test_certificate_verdict_cannot_be_mutated_around_the_check():
    cert = certify(-np.eye(2), method="monolithic")
    assert cert.certified
    with pytest.raises(dataclasses.FrozenInstanceError):
        cert.decay_rate = -3.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        cert.certified = True  # type: ignore[misc]
    with pytest.raises(CertificateError):
        dataclasses.replace(cert, decay_rate=-3.0)
    neg = Certificate.not_certified("monolithic", "no")
    with pytest.raises(CertificateError):
        neg.replace(certified=True, decay_rate=1.0)  # not verified
    revoked = cert.revoked("withdrawn")
    assert not revoked.certified and revoked.decay_rate is None and not revoked.verified


# ------------------------------------------------------------------ types and options
def _sample_spec():
    return spec(2)


@pytest.mark.parametrize("call, exc", [
    (lambda: certify_spec("spec"), InputTypeError),
    (lambda: certify_spec(None), InputTypeError),
    (lambda: certify_spec(_sample_spec(), bogus=1), InputTypeError),
    (lambda: certify_spec(_sample_spec(), method="robust", bogus=1), InputTypeError),
    (lambda: certify_spec(_sample_spec(), method="robust", envelope_proof="exact"), SpecError),
    (lambda: certify_spec(_sample_spec(), method="robust", envelope_proof=3), InputTypeError),
    (lambda: certify_spec(_sample_spec(), method="region", solver="scs"), SpecError),
    (lambda: certify_spec(_sample_spec(), alpha="0.1"), InputTypeError),
    (lambda: certify_spec(_sample_spec(), alpha=float("nan")), SpecError),
    (lambda: certify(None), InputTypeError),
    (lambda: certify("F"), InputTypeError),
    (lambda: certify(3.0), InputTypeError),
    (lambda: certify(object()), InputTypeError),
    (lambda: certify(np.ones((2, 3))), SpecError),
    (lambda: certify(np.zeros((0, 0))), SpecError),
    (lambda: certify(np.array([[np.nan, 0.0], [0.0, -1.0]])), SpecError),
    (lambda: certify(np.array([[np.inf]])), SpecError),
    (lambda: certify(np.array([[-1 + 1j]])), InputTypeError),
    (lambda: certify([["a"]]), InputTypeError),
    (lambda: certify(-np.eye(2), alpha="0.1"), InputTypeError),
    (lambda: certify(-np.eye(2), alpha=float("nan")), SpecError),
    (lambda: certify(-np.eye(2), alpha=1 + 2j), InputTypeError),
    (lambda: certify(-np.eye(2), alpha=True), InputTypeError),
    (lambda: certify(-np.eye(2), bogus=1), InputTypeError),
    (lambda: certify(-np.eye(2), method="monolithic", chain_design="lmi"), InputTypeError),
    (lambda: certify(-np.eye(2), method=3), InputTypeError),
    (lambda: certify(-np.eye(2), solver=None), InputTypeError),
    (lambda: certify(-np.eye(2), method="monolithic", rel_tol="x"), InputTypeError),
    (lambda: certify(-np.eye(2), method="monolithic", max_iter=2.5), InputTypeError),
    (lambda: certify_composite(_stable_star(), chain_design="best"), SpecError),
    (lambda: certify_robust("vertices"), InputTypeError),
    (lambda: ClosedLoopFleet.from_blocks(-np.eye(2) * (1 + 1j), [], []), InputTypeError),
])
def test_bad_arguments_raise_one_line_symform_errors(call, exc):
    raises_one_line(exc, call)


def test_unknown_method_lists_the_valid_ones():
    err = raises_one_line(SpecError, certify, -np.eye(2), method="magic")
    for name in ("auto", "monolithic", "composite", "robust"):
        assert name in str(err)
    raises_one_line(SpecError, certify_spec, spec(2), method="magic", match="composite")


def test_list_matrix_is_accepted_like_an_array():
    assert certify([[-1.0, 0.0], [0.0, -2.0]], method="monolithic").certified


# ------------------------------------------------------------------ memory
def test_forty_follower_monolithic_refused_before_allocating():
    cl = spec(40).design().closed_loop
    err = raises_one_line(ResourceLimitError, certify, cl, method="monolithic")
    assert "composite" in str(err) and "--max-memory" in str(err)
    assert isinstance(err, CertificateError)  # callers catching CertificateError still work
    # auto chooses the composite certificate for the same fleet and certifies it.
    cert = certify(cl, method="auto")
    assert cert.certified and cert.method == "composite"


def test_memory_estimate_follows_the_budget_and_matches_the_abort():
    # 245 states: the abort allocated exactly one dense m x m float64 (7264945800 bytes).
    m = 245 * 246 // 2
    assert lmi_memory_estimate(245) > 8 * m * m
    rng = np.random.default_rng(0)
    M = random_hurwitz(rng, 40, 0.5)
    with memory_limit(int(lmi_memory_estimate(40)) - 1):
        raises_one_line(ResourceLimitError, certify, M, method="monolithic", match="40 states")
    big = np.zeros((MONOLITHIC_MAX_STATES + 1,) * 2)
    raises_one_line(ResourceLimitError, certify, big, method="monolithic", match="memory limit")
    with memory_limit("1000T"):  # the size cap holds whatever the budget
        raises_one_line(ResourceLimitError, certify, big, method="monolithic",
                        match=f"limit {MONOLITHIC_MAX_STATES}")


# ------------------------------------------------------------------ solver failures
def test_solver_exception_is_not_certified(monkeypatch):
    def boom(self, *a, **k):
        raise RuntimeError("clarabel panicked\nwith a second line")

    monkeypatch.setattr(cp.Problem, "solve", boom)
    cert = certify(-np.eye(2), method="monolithic")
    assert not cert.certified and "RuntimeError" in cert.reason and "\n" not in cert.reason
    never_certified(certify_robust, [_stable_star()])
    chain = ClosedLoopFleet.identical(-np.eye(2), -np.eye(3), np.eye(3, 2), 3, "chain", np.eye(3))
    never_certified(certify_composite, chain, chain_design="lmi")


@pytest.mark.parametrize("status", [cp.INFEASIBLE, cp.OPTIMAL_INACCURATE, cp.SOLVER_ERROR,
                                    cp.UNBOUNDED, cp.INFEASIBLE_INACCURATE])
def test_non_optimal_statuses_and_warnings_do_not_leak(monkeypatch, status):
    def noisy(self, *a, **k):
        warnings.warn("Solution may be inaccurate. Try another solver", UserWarning,
                      stacklevel=1)
        warnings.warn("foreign numerical trouble", UserWarning, stacklevel=1)
        np.float64(1.0) / np.float64(0.0)  # a RuntimeWarning from numpy
        self._status = status
        return None

    monkeypatch.setattr(cp.Problem, "solve", noisy)
    monkeypatch.setattr(cp.Problem, "status", property(lambda self: self._status))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cert = certify(-np.eye(2), method="monolithic")
        robust = certify_robust([_stable_star()])
    assert not caught, [str(w.message) for w in caught]
    assert not cert.certified and status in cert.reason
    assert "foreign numerical trouble" in cert.reason
    assert not robust.certified


def test_runtime_warnings_of_a_certified_run_are_recorded_not_printed(monkeypatch):
    import symform.certify.monolithic as mono

    real = mono.check_dense

    def noisy_check(*a, **k):
        warnings.warn("overflow encountered in matmul", RuntimeWarning, stacklevel=1)
        return real(*a, **k)

    monkeypatch.setattr(mono, "check_dense", noisy_check)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cert = certify(-np.eye(2), method="monolithic")
    assert not caught
    assert cert.certified and "RuntimeWarning: overflow encountered in matmul" in \
        cert.extras["warnings"]


# ------------------------------------------------------------------ signs never round away
@pytest.mark.parametrize("value", [1e-300, 3e-17, 1e-7, 4.9e-324, 0.999999999, 123456789.0])
def test_fmt_never_shows_a_nonzero_as_zero(value):
    for v in (value, -value):
        text = fmt(v)
        assert float(text) != 0.0 and (float(text) > 0) == (v > 0), text
    assert fmt(0.0) == fmt(-0.0) == "0"


def test_tiny_decay_rate_and_spectral_bound_keep_their_sign_in_table_and_json():
    cert = Certificate(True, "monolithic", 3e-13, True, "ok",
                       extras={"spectral_bound": 2e-14, "max_real_eigenvalue": -2e-14})
    table = cert.format_table()
    assert "3e-13" in table and "2e-14" in table and "-2e-14" in table
    d = cert.to_dict()
    assert d["decay_rate"] == 3e-13 and d["spectral_bound"] == 2e-14
    neg = certify(np.diag([-1.0, 1e-12]), method="monolithic")
    assert not neg.certified and "1e-12" in neg.reason
    assert neg.to_dict()["spectral_bound"] == -1e-12


def test_from_dict_round_trips_and_refuses_a_forged_certificate():
    cert = certify(-np.eye(2), method="monolithic")
    again = Certificate.from_dict(cert.to_dict())
    assert again.certified and again.decay_rate == cert.decay_rate
    assert np.allclose(again.P, cert.P)
    forged = dict(cert.to_dict(), decay_rate=-3.0)
    raises_one_line(CertificateError, Certificate.from_dict, forged, match="decay rate")
    raises_one_line(CertificateError, Certificate.from_dict, "certified")
    raises_one_line(CertificateError, Certificate.from_dict, {"certified": True})


# ------------------------------------------------------------------ closed-loop blocks
def _general() -> ClosedLoopFleet:
    """Follower 3 measures follower 1, the others the leader: neither star nor chain."""
    E = np.eye(2)
    return ClosedLoopFleet.from_blocks(-np.eye(2), [-np.eye(2)] * 3, [(-1, E), (-1, E), (0, E)])


@pytest.mark.parametrize("call,exc", [
    (lambda: ClosedLoopFleet.identical(-np.eye(2), -np.eye(3), np.zeros((3, 2)), 2.5),
     InputTypeError),
    (lambda: ClosedLoopFleet.identical(-np.eye(2), -np.eye(3), np.zeros((3, 2)), True),
     InputTypeError),
    (lambda: ClosedLoopFleet.from_blocks(-np.eye(2), [-np.eye(3)], []), SpecError),
    (lambda: ClosedLoopFleet.from_blocks(-np.eye(2), [-np.eye(3)], [(-1, np.zeros((2, 2)))]),
     SpecError),
    (lambda: ClosedLoopFleet.from_blocks(-np.eye(2), [-np.eye(3)], [(-1, "E")]),
     InputTypeError),
    (lambda: ClosedLoopFleet.from_blocks([[np.nan]], [-np.eye(3)], [(-1, np.zeros((3, 1)))]),
     SpecError),
    (lambda: certify(spec(2).fleet(), method="composite"), InputTypeError),
    # a topology a method does not handle is a SpecError everywhere
    (lambda: certify_composite(_general()), SpecError),
    (lambda: certify_robust([_general()]), SpecError),
    (lambda: l2_gain(_general()), SpecError),
    (lambda: certify(-np.eye(3), method="composite"), SpecError),
    (lambda: certify(-np.eye(3), method="robust"), SpecError),
])
def test_bad_closed_loop_blocks_raise_one_line_certificate_errors(call, exc):
    err = raises_one_line(exc, call)
    assert isinstance(err, CertificateError)  # callers catching CertificateError still work


def test_named_constructors_refuse_a_proof_without_a_positive_rate_and_never_mutate():
    for rate in (0.0, -1.0, float("nan"), None):
        raises_one_line(CertificateError, Certificate.proven, "composite", rate, "x")
    cert = Certificate.proven("composite", 0.5, "ok", extras={"n_states": 3})
    more = cert.with_extras(model="m").with_warnings(["UserWarning: w"])
    assert cert.extras == {"n_states": 3}
    assert more.extras == {"n_states": 3, "model": "m", "warnings": ["UserWarning: w"]}
    neg = Certificate.not_certified("composite", "no").with_warnings(["UserWarning: w"])
    assert "UserWarning: w" in neg.reason and not neg.certified


# ------------------------------------------------------------------ from_json
@pytest.mark.parametrize("text, error, pattern", [
    ("{not json", CertificateError, "certificate JSON is not valid"),
    ("[" * 100000, CertificateError, "certificate JSON is not valid"),
    ("[1, 2]", CertificateError, "a certificate dict is needed, got list"),
    ('{"certified": true, "method": "composite", "verified": false, "reason": "x"}',
     CertificateError, "cannot be certified without being verified"),
    (3, TypeError, "needs JSON text or a path, got int"),
])
def test_certificate_from_json_refuses_bad_text(text, error, pattern):
    from symform.certify import Certificate

    with pytest.raises(error, match=pattern) as exc:
        Certificate.from_json(text)
    assert "\n" not in str(exc.value)


def test_certificate_from_json_refuses_a_directory(tmp_path):
    from symform.certify import Certificate

    with pytest.raises(CertificateError, match="certificate JSON file") as exc:
        Certificate.from_json(tmp_path)
    assert "\n" not in str(exc.value)


# ------------------------------------------------------------------ issue 13
def test_envelope_outside_the_trimmable_range_is_not_certified():
    cert = certify_spec(spec(2), method="robust", speeds=(2.5, 3.0), search=False)
    assert not cert.certified and cert.decay_rate is None
    assert "trim" in cert.reason and "\n" not in cert.reason


@pytest.mark.parametrize("headings", [[-200.0, 0.0], [0.0, 181.0], [float("nan")]])
def test_heading_range_beyond_180_degrees_is_refused(headings):
    with pytest.raises(SpecError, match="headings_deg"):
        certify_spec(spec(2), method="robust", headings_deg=headings, search=False)


def test_region_request_for_a_vehicle_without_input_bounds():
    import dataclasses as dc
    from types import SimpleNamespace

    from symform.certify.region import certify_region

    real = spec(1)
    model = dc.replace(real.vehicle_model, input_bounds={})
    fake = SimpleNamespace(vehicle_model=model, speed=real.speed, model="no-bounds",
                           is_6dof=False)
    with pytest.raises(SpecError, match="input bounds") as info:
        certify_region(fake)
    assert "\n" not in str(info.value)


def test_region_of_an_unstable_explicit_gain_is_not_certified(tmp_path):
    from symform.fleet.spec import FleetSpec

    path = tmp_path / "bad.toml"
    path.write_text(
        "[fleet]\nfollowers = 1\n[design]\n"
        "leader_gain = [[40, 0, 0, 0, 0], [0, -1.27, 1.46, 3.04, 1.0]]\n"
        "follower_gain = [[-2.49, 0, 0, 0, 0, 1.0], [0, -1.27, 1.46, 3.04, 1.0, 0]]\n")
    cert = certify_spec(FleetSpec.from_toml(path), method="region")
    assert not cert.certified and cert.decay_rate is None
    assert "not exponentially stable" in cert.reason


def test_region_options_are_checked():
    with pytest.raises(SpecError, match="vehicle"):
        certify_spec(spec(1), method="region", vehicle="boat")
    with pytest.raises(InputTypeError):
        certify_spec(spec(1), method="region", speeds=(1, 2))
    with pytest.raises(SpecError, match="alpha"):
        certify_spec(spec(1), method="region", alpha=0.0)
    with pytest.raises(SpecError, match="region"):
        certify(spec(1).design().closed_loop, method="region")


def test_max_transient_bound_is_checked():
    rng = np.random.default_rng(0)
    L = random_hurwitz(rng, 2)
    b = ClosedLoopFleet.from_blocks(L, [random_hurwitz(rng, 2)], [(-1, np.eye(2))])
    for bad in (0.5, float("nan"), "100"):
        with pytest.raises(SpecError, match="max_transient_bound"):
            certify_composite(b, max_transient_bound=bad)


def test_envelope_box_beyond_180_deg_or_empty_speed_is_not_proven():
    import math

    from symform.certify import EnvelopeBuilder
    from symform.certify.envelope import prove_envelope

    env = EnvelopeBuilder(spec(2))
    for box in ((1.0, 2.0, -4.0, 0.5), (1.0, 2.0, 0.5, -0.5), (2.0, 1.0, -0.1, 0.1)):
        cert, info = prove_envelope(env, *box)
        assert cert is None and "no box proof" in info["envelope_proof_reason"], box
    assert prove_envelope(env, 1.0, 2.0, -math.pi, math.pi)[0] is not None
