"""Monolithic Lyapunov certificate: one dense ``P`` for the whole ``F_c`` of Eq 17.

Bisection on the decay rate ``alpha`` of the LMI of :mod:`symform.certify.lmi`: a level is
accepted only if the solver reports ``optimal`` *and* the returned ``P`` passes the dense
numpy check of :func:`symform.certify.verify.check_dense`. The upper end of the bracket is
the spectral bound ``-max Re lambda(F_c)`` (no quadratic Lyapunov function can prove a faster
decay); the certificate itself never relies on eigenvalues of ``F_c``.

**Diagonal state scaling.** The margin test of :func:`check_dense` is invariant under scaling
``P`` by a constant but not under a change of state units, and a chain needs a Lyapunov
matrix whose blocks span many orders of magnitude (the composite weights ``r^(i-1)``): the
LMI's ``P >= I``, residual ``<= -I`` normalisation then leaves a residual of ``-1`` against a
``lambda_max(P) ~ 1e9`` and the level is rejected although the certificate is fine. When a
level comes back ``optimal`` but fails the margin test (or before the first solve: the
balancing of ``F_c``, ``scipy.linalg.matrix_balance``), the state is rescaled
``z = S y`` with ``S = diag(P_jj)^(-1/2)`` (Jacobi scaling of the returned ``P``), the LMI is
re-solved for ``S^-1 F_c S`` and checked there; ``F_c^T P + P F_c = S^-1 (Ft^T Pt + Pt Ft)
S^-1`` with ``P = S^-1 Pt S^-1``, so this is the same statement in other units (the
composite certificate is checked in its weighted coordinates the same way). The returned
``P`` is in the original coordinates; ``extras["state_scaling"]`` holds ``diag(S)`` (its
spread is capped at ``MAX_SCALING_SPREAD``; the scaling also follows the spread of each
accepted ``P`` so that the next bisection level starts well conditioned). A reviewer
re-checks ``(S^-1 F_c S, S P S)`` with the stated margin; in the original units the
residual is still negative definite but ``P`` may be too ill-conditioned for the margin.

Cost: one interior-point solve grows like a power 4-5 of the number of states (timings in
benchmarks/RESULTS.md, ``benchmarks/bench_certify_monolithic.py``); larger fleets use
:mod:`symform.certify.composite`.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps

from symform._checks import as_int, as_real
from symform._progress import progress as progress_bar
from symform.certify._args import (
    CertifyResourceError,
    CertifySpecError,
    as_closed_loop,
    captured_warnings,
    check_alpha,
    check_matrix,
)
from symform.certify.certificate import Certificate
from symform.certify.exact import prove_dense, transient_bound, with_exact
from symform.certify.lmi import LyapunovLMI, solver_name
from symform.certify.verify import check_dense, decay_rate_from_P
from symform.errors import ResourceLimitError
from symform.limits import check_memory, format_size

__all__ = ["certify_monolithic", "dense_closed_loop", "lmi_memory_estimate",
           "MONOLITHIC_MAX_STATES"]

#: Refuse larger dense SDPs whatever the memory budget: by :func:`lmi_memory_estimate` 200
#: states already need about 65 GB (and hours per solve); F_c would not even fit in memory for
#: 100,000 followers.
MONOLITHIC_MAX_STATES = 200

#: Peak memory of one clarabel solve of the dense LMI, as a multiple of one dense
#: ``m x m`` float64 matrix (``m = n (n + 1) / 2`` scalar unknowns of ``P``). Measured peak
#: RSS increase of ``LyapunovLMI([F]).solve(0)``: 36 MB (n = 29), 117 MB (41), 293 MB (53),
#: 626 MB (65), 1218 MB (77), i.e. 24x falling to 17x of ``8 m^2`` bytes; 40 followers
#: (245 states) aborted the process allocating exactly ``8 m^2`` = 7.26 GB.
LMI_MEMORY_FACTOR = 20.0

#: Fixed overhead added to the estimate (cvxpy's compiled problem, solver workspace).
LMI_MEMORY_BASE = 64 * 1024**2

MEMORY_HINT = "use --method composite (it scales to 100,000 followers)"


def lmi_memory_estimate(n: int) -> float:
    """Conservative peak memory (bytes) of the dense monolithic LMI with ``n`` states."""
    m = n * (n + 1) / 2
    return LMI_MEMORY_BASE + LMI_MEMORY_FACTOR * 8.0 * m * m


#: Jacobi rescalings tried when an optimal LMI solution fails only the margin test.
RESCALE_ROUNDS = 3


#: Largest spread max(S) / min(S) of the state scaling: beyond it the P of the original
#: coordinates (condition ~ spread^2) would no longer be representable in float64.
MAX_SCALING_SPREAD = 1e4


def _capped(S: np.ndarray) -> np.ndarray:
    """Clip a state scaling to ``MAX_SCALING_SPREAD`` around its geometric mean."""
    logS = np.log(S)
    mid = 0.5 * (logS.max() + logS.min())
    half = 0.5 * np.log(MAX_SCALING_SPREAD)
    return np.exp(np.clip(logS, mid - half, mid + half))


def _too_big(n: int) -> None:
    """Refuse a dense LMI above the memory budget or the size cap, before building it."""
    try:
        check_memory(lmi_memory_estimate(n), f"the dense monolithic LMI ({n} states)",
                     hint=MEMORY_HINT)
    except ResourceLimitError as exc:
        raise CertifyResourceError(str(exc)) from None
    if n > MONOLITHIC_MAX_STATES:
        raise CertifyResourceError(
            f"the monolithic LMI has {n} states (limit {MONOLITHIC_MAX_STATES}, about "
            f"{format_size(lmi_memory_estimate(MONOLITHIC_MAX_STATES))} of memory); use "
            "method='composite' (or 'auto') for large fleets")


def dense_closed_loop(closed_loop) -> np.ndarray:
    """The dense ``F_c`` from a matrix, a ``ClosedLoopFleet`` or a ``Design``."""
    if isinstance(closed_loop, (list, tuple)):
        closed_loop = check_matrix(closed_loop)
    if isinstance(closed_loop, np.ndarray) or sps.issparse(closed_loop):
        closed_loop = check_matrix(closed_loop)
        _too_big(closed_loop.shape[0])
        F = closed_loop.toarray() if sps.issparse(closed_loop) else closed_loop
    else:
        blocks = as_closed_loop(closed_loop)
        _too_big(blocks.n_states)
        F = blocks.dense()
    F = np.asarray(F, dtype=float)
    if F.ndim != 2 or F.shape[0] != F.shape[1] or F.shape[0] == 0:
        raise CertifySpecError(f"F_c must be a non-empty square matrix, got shape {F.shape}")
    if not np.all(np.isfinite(F)):
        raise CertifySpecError("F_c has non-finite entries; check the model and the gains")
    return F


@captured_warnings
def certify_monolithic(closed_loop, *, solver: str = "clarabel", rel_tol: float = 1e-3,
                       max_iter: int = 40, alpha: float | None = None,
                       progress: bool = False) -> Certificate:
    """Maximise the certified decay rate of ``F_c`` with one dense Lyapunov matrix.

    Parameters
    ----------
    closed_loop : ClosedLoopFleet, Design, numpy array or scipy.sparse matrix
        The closed loop ``zeta_dot = F_c zeta`` (Eq 17).
    solver : {"clarabel", "scs"}
        cvxpy solver; SCS only when asked for.
    rel_tol : float
        Stop the bisection when the bracket is below ``rel_tol`` times its upper end.
    alpha : float, optional
        Solve the LMI at this one decay rate only (no bisection): one solve, the verdict
        and a certificate of at least ``alpha``. Must be ``> 0``: ``alpha <= 0`` raises
        :class:`~symform.errors.SpecError` (it would prove nothing about stability).
    progress : bool
        Show a progress bar of the bisection on stderr.

    Returns
    -------
    Certificate
        ``P`` is the verified Lyapunov matrix in the original coordinates (normalised
        ``S P S >= I`` with the state scaling ``S = diag(extras["state_scaling"])``, 1 unless
        a rescale was needed); ``decay_rate`` the largest verified level. ``certified`` is
        true only with a verified decay rate ``> 0``.

    Raises
    ------
    SpecError
        Bad ``alpha``, ``rel_tol``, ``max_iter`` or matrix (InputTypeError for wrong types).
    ResourceLimitError
        The dense LMI would exceed the memory budget or :data:`MONOLITHIC_MAX_STATES`.
    """
    solver = solver_name(solver)
    alpha = check_alpha(alpha, "certify_monolithic")
    rel_tol = as_real(rel_tol, "rel_tol", lo=0.0, hi=1.0, lo_open=True, error=CertifySpecError)
    max_iter = as_int(max_iter, "max_iter", minimum=1, error=CertifySpecError)
    F = dense_closed_loop(closed_loop)
    t0 = time.perf_counter()
    upper = -float(np.max(np.linalg.eigvals(F).real))
    extras = {"solver": solver, "n_states": int(F.shape[0]), "spectral_bound": upper}
    if not upper > 0:
        # The spectral abscissa bounds every quadratic certificate: nothing to solve.
        extras.update(lmi_solves=0, solve_seconds=time.perf_counter() - t0)
        return Certificate.not_certified(
            "monolithic", f"no quadratic Lyapunov function: F_c has an eigenvalue with real "
            f"part {-upper:.6g} >= 0 (not exponentially stable)", extras=extras)
    # Current state scaling S (diagonal) and the LMI for S^-1 F S; start from the
    # balancing of F_c (powers of 2, exact) so that badly chosen units do not reach the solver.
    S0 = _capped(sla.matrix_balance(F, permute=False, separate=True)[1][0].astype(float))
    F0 = F * (S0[None, :] / S0[:, None])
    frame = {"S": S0, "F": F0, "lmi": LyapunovLMI([F0], solver=solver)}

    def verified_level(Ft: np.ndarray, P: np.ndarray, alpha: float):
        ver = check_dense(Ft, P, alpha)
        if not ver.ok:
            return None, ver
        # The returned P usually proves more than the level it was solved at (the pencil
        # bound of decay_rate_from_P); take the larger level when it passes the check too.
        boosted = decay_rate_from_P(Ft, P) * (1.0 - 1e-4)
        if boosted > alpha:
            ver_b = check_dense(Ft, P, boosted)
            if ver_b.ok:
                return boosted, ver_b
        return alpha, ver

    def attempt(alpha: float):
        if frame["lmi"] is None:
            frame["lmi"] = LyapunovLMI([frame["F"]], solver=solver)
        res = frame["lmi"].solve(alpha)
        if res.P is None:
            return None, f"LMI at alpha = {alpha:.6g}: solver status {res.status}"
        level, ver = verified_level(frame["F"], res.P, alpha)
        P, S, Ft, lmi = res.P, frame["S"], frame["F"], frame["lmi"]
        for _ in range(RESCALE_ROUNDS):
            if level is not None or not np.all(np.diag(P) > 0):
                break
            # Optimal but rejected by the margin test: retry in Jacobi-scaled units.
            S_new = _capped(S / np.sqrt(np.diag(P)))
            if np.allclose(S_new, S, rtol=1e-3):
                break  # nothing left to rescale (spread cap reached)
            S = S_new
            Ft = F * (S[None, :] / S[:, None])
            lmi = LyapunovLMI([Ft], solver=solver)
            res = lmi.solve(alpha)
            if res.P is None:
                break
            P = res.P
            level, ver = verified_level(Ft, P, alpha)
        if level is None:
            return None, f"LMI at alpha = {alpha:.6g}: solver said optimal but {ver.reason}"
        # Follow the spread of P as alpha grows: the next level starts in the units where
        # this P has unit diagonal.
        d = 1.0 / np.sqrt(np.diag(P))
        Sd = _capped(S * d)
        if np.max(d) > 2.0 * np.min(d) and not np.array_equal(Sd, S):
            d = Sd / S
            frame.update(S=S * d, F=F * ((S * d)[None, :] / (S * d)[:, None]), lmi=None)
        else:
            frame.update(S=S, F=Ft, lmi=lmi)
        # P in the original coordinates: P = S^-1 Pt S^-1.
        P_orig = P / np.outer(S, S)
        return (level, 0.5 * (P_orig + P_orig.T), ver, S.copy()), ver.reason

    with progress_bar(progress, total=max_iter, description="monolithic LMI bisection") as bar:
        cert = _bisect(attempt, alpha, upper, rel_tol, max_iter, extras, t0, bar)
    if not cert.certified:
        return cert
    # The float check accepted P; now prove the published P in exact rational arithmetic.
    t1 = time.perf_counter()
    result = prove_dense(F, cert.P, cert.decay_rate)
    out = with_exact(cert, result, transient_bound(cert.P))
    return out.with_extras(exact_seconds=time.perf_counter() - t1)


def _bisect(attempt, alpha: float | None, upper: float, rel_tol: float, max_iter: int,
            extras: dict, t0: float, bar) -> Certificate:
    """Bisection on the decay rate; each level is ``attempt(level)`` (solve + verify)."""
    solves = 1
    first, why = attempt(0.0 if alpha is None else float(alpha))
    bar.advance()
    if first is None:
        extras.update(lmi_solves=solves, solve_seconds=time.perf_counter() - t0)
        return Certificate.not_certified("monolithic", f"no quadratic Lyapunov function: {why}",
                                         extras=extras)
    best_alpha, best_P, best_ver, best_S = first
    lo, hi = best_alpha, max(upper, best_alpha)
    while alpha is None and hi - lo > rel_tol * hi and solves < max_iter:
        mid = 0.5 * (lo + hi)
        got, why = attempt(mid)
        solves += 1
        bar.update(solves, description=f"monolithic LMI: alpha = {mid:.4g} "
                                       f"{'feasible' if got else 'infeasible'}")
        if got is None:
            hi = mid
        else:
            best_alpha, best_P, best_ver, best_S = got
            lo = best_alpha
    extras.update(lmi_solves=solves, solve_seconds=time.perf_counter() - t0,
                  bisection_bracket=[lo, hi])
    if not best_alpha > 0:
        return Certificate.not_certified(
            "monolithic", f"no positive decay rate verified (best level {best_alpha:.6g}; "
            f"spectral bound {upper:.6g})", extras=extras)
    scaled = not np.all(best_S == 1.0)
    if scaled:
        extras["state_scaling"] = best_S
    units = " in diagonally scaled state units (extras state_scaling)" if scaled else ""
    reason = (f"verified: {best_ver.reason}{units}; decay rate {best_alpha:.6g} 1/s "
              f"(spectral bound {upper:.6g})")
    return Certificate.proven("monolithic", float(best_alpha), reason, P=best_P,
                              checks=best_ver.checks, extras=extras)
