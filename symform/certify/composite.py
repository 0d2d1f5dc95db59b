r"""Structured (composite) certificate for the lower-block-triangular fleet of Eq 17.

Per-vehicle Lyapunov matrices come from small Lyapunov equations, one per *distinct*
vehicle (identical followers are solved once and reused)::

    (F_i + alpha I)^T P_i + P_i (F_i + alpha I) = -I        (so N_i := -(F_i^T P_i + P_i F_i
                                                             + 2 alpha P_i) = I)

and are combined into ``V = a0 zeta0^T P0 zeta0 + sum_i w_i z_i^T P_i z_i``. Along Eq 17,
``V_dot + 2 alpha V = -x^T M x`` where ``M`` has the diagonal blocks ``a0 N0, w_i N_i`` and the
coupling blocks ``-w_i G_i`` with ``G_i = P_i E_i`` (the ``E`` of Eq 13/27 moved into follower
``i``'s state). So ``V_dot <= -2 alpha V`` iff ``M > 0``.

**Star (every follower measures the leader).** ``M`` is arrow-shaped; by the Schur complement
``M > 0`` iff ``N_i > 0`` and ``a0 N0 - sum_i G_i^T N_i^{-1} G_i > 0``. With ``n`` identical
followers this is ``a0 N0 > n G^T N^{-1} G``, i.e.

    a0 > a0* = n * lambda_max(G^T N^{-1} G, N0),

``n`` times the single-follower requirement. We take ``a0 = 2 a0*`` (Schur complement
``>= a0 N0 / 2``). The test is a 5x5 eigenvalue problem whatever ``n`` is.

**Chain (follower i measures follower i-1).** ``M`` is block tridiagonal; its block
``LDL^T`` pivots normalised by the weights are ``T_0 = N0``,
``T_i = N_i - (w_i / w_{i-1}) G_i T_{i-1}^{-1} G_i^T``. With identical followers and
geometric weights ``w_i = r^{i-1}``: ``T_1 >= N/2`` holds for ``a0 = 4 lambda_max(G_1 N0^{-1}
G_1^T, N)`` and ``T_i >= N/2`` propagates for ``r <= 1 / (4 lambda_max(G N^{-1} G^T, N))``;
we take ``r = min(1, 0.999 / (4 lambda_max))``. The per-vehicle ``P`` of a chain can also
come from a small LMI that maximises ``r`` (``chain_design="lmi"``, :func:`chain_ratio_lmi`):
``[[N/2, sqrt(2 r) G], [sqrt(2 r) G^T, N]] >= I`` is the invariant as an LMI in ``P``.
``r = 1`` (equal weights) means one Lyapunov function that does not discount later
followers.

Any ``alpha`` below the slowest block's decay rate is certifiable this way (the LBT
argument of Section III); the decay rate is chosen by bisection up to 99 % of it, every
level checked by :mod:`symform.certify.verify`.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable

import numpy as np
import scipy.linalg as sla

from symform._checks import as_int, as_real
from symform.certify._args import (
    CertifySpecError,
    as_closed_loop,
    captured_warnings,
    check_alpha,
    check_name,
)
from symform.certify._blas import small_blas
from symform.certify.certificate import Certificate
from symform.certify.exact import prove_structured, transient_bound, with_exact
from symform.certify.verify import (
    Verification,
    check_chain,
    check_dense,
    check_star,
)
from symform.fleet.closed_loop import ClosedLoopFleet

__all__ = [
    "certify_composite",
    "lyapunov_blocks",
    "star_weight",
    "chain_weights",
    "chain_ratio_lmi",
    "structured_check",
    "scaled_dense",
    "DENSE_CHECK_MAX_STATES",
]

#: Fleets up to this many states also get the dense re-check of the assembled P.
DENSE_CHECK_MAX_STATES = 1500

#: Fraction of the slowest block decay rate the bisection starts from.
TARGET_FRACTION = 0.99


def _lyap(F: np.ndarray, alpha: float) -> np.ndarray:
    n = F.shape[0]
    Fa = F + alpha * np.eye(n)
    # solve_continuous_lyapunov(a, q) solves a X + X a^H = q. For a block that is not
    # alpha-stable the "solution" is indefinite or garbage; the verification says so.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        P = sla.solve_continuous_lyapunov(Fa.T, -np.eye(n))
    return 0.5 * (P + P.T)


def lyapunov_blocks(blocks: ClosedLoopFleet, alpha: float
                    ) -> tuple[np.ndarray, dict[int, np.ndarray]]:
    """``P0`` and one ``P`` per distinct follower block from the shifted Lyapunov equation."""
    P0 = _lyap(blocks.leader_block, alpha)
    by_bytes: dict[bytes, np.ndarray] = {}
    Pf: dict[int, np.ndarray] = {}
    for g in blocks.groups:
        rep, F = g.representative, g.block
        key = F.tobytes() + repr(F.shape).encode()
        if key not in by_bytes:
            by_bytes[key] = _lyap(F, alpha)
        Pf[rep] = by_bytes[key]
    return P0, Pf


def _neg_res(F: np.ndarray, P: np.ndarray, alpha: float) -> np.ndarray:
    R = F.T @ P + P @ F + 2 * alpha * P
    return -0.5 * (R + R.T)


def _gen_max(X: np.ndarray, N: np.ndarray) -> float:
    """lambda_max of the pencil ``(X, N)`` (N > 0); raises LinAlgError when N is not."""
    return float(sla.eigh(0.5 * (X + X.T), 0.5 * (N + N.T), eigvals_only=True)[-1])


def star_weight(blocks: ClosedLoopFleet, P0: np.ndarray, Pf: dict[int, np.ndarray],
                alpha: float) -> float:
    """Leader weight ``a0 = 2 lambda_max(sum_g n_g G_g^T N_g^{-1} G_g, N0)`` (see module doc)."""
    N0 = _neg_res(blocks.leader_block, P0, alpha)
    W = np.zeros_like(N0)
    for g in blocks.groups:
        P = Pf[g.representative]
        N = _neg_res(g.block, P, alpha)
        G = P @ g.coupling
        W += g.count * (G.T @ np.linalg.solve(N, G))
    lam = _gen_max(W, N0)
    return 2.0 * lam if lam > 0 else 1.0


def chain_weights(blocks: ClosedLoopFleet, P0: np.ndarray, Pf: dict[int, np.ndarray],
                  alpha: float) -> dict:
    """Weights of the chain certificate: ``{"a0", "ratio"}`` or ``{"a0", "weights"}``."""
    N0 = _neg_res(blocks.leader_block, P0, alpha)
    rep_of = blocks.representatives
    N1 = _neg_res(blocks.follower_blocks[0], Pf[rep_of[0]], alpha)
    G1 = Pf[rep_of[0]] @ blocks.couplings[0][1]
    lam1 = _gen_max(G1 @ np.linalg.solve(N0, G1.T), N1)
    a0 = 4.0 * lam1 if lam1 > 0 else 1.0
    n = blocks.n_followers
    reps = {int(r) for r in np.unique(rep_of[1:])}
    if n == 1:
        return {"a0": a0, "ratio": 1.0}
    if len(reps) == 1:
        rep = next(iter(reps))
        same = (np.array_equal(blocks.follower_blocks[rep_of[0]], blocks.follower_blocks[rep])
                and np.array_equal(Pf[rep_of[0]], Pf[rep]))
        if same:
            N = _neg_res(blocks.follower_blocks[rep], Pf[rep], alpha)
            G = Pf[rep] @ blocks.couplings[rep][1]
            lam = _gen_max(G @ np.linalg.solve(N, G.T), N)
            # Invariant needs r <= 1 / (4 lam); keep 0.1 % of it as margin.
            ratio = 1.0 if lam <= 0 else min(1.0, 1.0 / (4.004 * lam))
            return {"a0": a0, "ratio": ratio, "chain_coupling_lambda": lam}
    # General chain: greedy ratios keep every pivot >= 3/4 of its block.
    weights = np.empty(n)
    T_prev, w_prev = N0, a0
    for i in range(n):
        Ni = _neg_res(blocks.follower_blocks[i], Pf[rep_of[i]], alpha)
        Gi = Pf[rep_of[i]] @ blocks.couplings[i][1]
        lam = _gen_max(Gi @ np.linalg.solve(T_prev, Gi.T), Ni)
        r = 1.0 if lam <= 0 else min(1.0, 1.0 / (4.0 * lam))
        weights[i] = w_prev * r
        T_prev = Ni - r * Gi @ np.linalg.solve(T_prev, Gi.T)
        w_prev = weights[i]
    return {"a0": a0, "weights": weights}


def chain_ratio_lmi(F: np.ndarray, E: np.ndarray, alpha: float, *, solver: str = "clarabel",
                    steps: int = 16) -> tuple[float, np.ndarray | None]:
    """Largest chain weight ratio ``r`` (bisection) and its follower ``P`` from the LMI

    ``P >= I``, ``N = -(F^T P + P F + 2 alpha P) >= I``,
    ``[[N/2, sqrt(2 r) P E], [sqrt(2 r) E^T P, N]] >= I``

    (the Schur complement of the last one is the chain invariant
    ``N/2 - 2 r G N^{-1} G^T > 0`` with ``G = P E``). Returns ``(0.0, None)`` if no ``r``
    in ``(2^-steps, 1]`` is feasible.
    """
    import cvxpy as cp

    from symform.certify.lmi import solve_quietly

    n = F.shape[0]
    P = cp.Variable((n, n), symmetric=True)
    sr = cp.Parameter(nonneg=True)
    R = F.T @ P + P @ F + 2 * float(alpha) * P
    N = -0.5 * (R + R.T)
    G = P @ E
    M = cp.bmat([[N / 2, sr * G], [sr * G.T, N]])
    eye = np.eye(n)
    prob = cp.Problem(cp.Minimize(cp.trace(P)),
                      [P >> eye, N >> eye, 0.5 * (M + M.T) >> np.eye(2 * n)])
    def feasible(r: float):
        sr.value = float(np.sqrt(2.0 * r))
        if solve_quietly(prob, solver) != cp.OPTIMAL or P.value is None:
            return None
        if not np.all(np.isfinite(P.value)):
            return None
        return 0.5 * (P.value + P.value.T)

    best = feasible(1.0)
    if best is not None:
        return 1.0, best
    lo, hi, bestP = 0.0, 1.0, None
    for _ in range(steps):
        mid = 0.5 * (lo + hi) if lo > 0 else hi / 4.0
        got = feasible(mid)
        if got is None:
            hi = mid
        else:
            lo, bestP = mid, got
    return (lo, bestP) if bestP is not None else (0.0, None)


def _log_weights(blocks: ClosedLoopFleet, info: dict) -> np.ndarray:
    """Natural logs of the follower weights (geometric weights would underflow as floats)."""
    n = blocks.n_followers
    if "weights" in info:
        with np.errstate(divide="ignore"):
            return np.log(np.asarray(info["weights"], dtype=float))
    if blocks.topology == "star":
        return np.zeros(n)
    return np.log(info["ratio"]) * np.arange(n, dtype=float)


def scaled_dense(blocks: ClosedLoopFleet, P0: np.ndarray, Pf: dict[int, np.ndarray],
                 info: dict) -> tuple[np.ndarray, np.ndarray]:
    """``(S F_c S^-1, diag(P0, P_i))`` with ``S = diag(sqrt(a0), sqrt(w_i))``.

    ``F_c^T P + P F_c + 2 alpha P = S (Ft^T Pt + Pt Ft + 2 alpha Pt) S`` for the weighted
    ``P = S Pt S``, so checking ``(Ft, Pt)`` is the same test without the huge spread of the
    weights in the condition number.
    """
    logw = np.concatenate([[np.log(info["a0"])], _log_weights(blocks, info)])
    scaled = [(src, E * np.exp(0.5 * (logw[i + 1] - logw[src + 1])))
              for i, (src, E) in enumerate(blocks.couplings)]
    Ft = blocks.with_couplings(scaled).dense()
    rep_of = blocks.representatives
    Pt = sla.block_diag(P0, *[Pf[rep_of[i]] for i in range(blocks.n_followers)])
    return Ft, Pt


def structured_check(blocks: ClosedLoopFleet, P0: np.ndarray, Pf: dict[int, np.ndarray],
                     alpha: float, info: dict, dense_max: int = DENSE_CHECK_MAX_STATES
                     ) -> Verification:
    """Block-wise check, plus the dense check of the assembled P for small fleets."""
    if blocks.topology == "star":
        ver = check_star(blocks, P0, info["a0"], Pf, alpha)
    else:
        ver = check_chain(blocks, P0, info["a0"], Pf, alpha, ratio=info.get("ratio"),
                          weights=info.get("weights"))
    if ver.ok and blocks.n_states <= dense_max:
        Ft, Pt = scaled_dense(blocks, P0, Pf, info)
        dense = check_dense(Ft, Pt, alpha)
        ver.checks["dense_cross_check"] = dense.ok
        ver.checks["dense_residual_margin"] = dense.checks.get("residual_margin")
        if not dense.ok:
            return Verification(False, f"dense cross-check failed: {dense.reason}", ver.checks)
    return ver


def _attempt(blocks: ClosedLoopFleet, alpha: float, design: Callable):
    try:
        P0, Pf = design(blocks, alpha)
        if blocks.topology == "star":
            info = {"a0": star_weight(blocks, P0, Pf, alpha)}
        else:
            info = chain_weights(blocks, P0, Pf, alpha)
    except (np.linalg.LinAlgError, sla.LinAlgError, ValueError) as exc:
        return None, f"at alpha = {alpha:.6g} no positive definite block solution ({exc})"
    ver = structured_check(blocks, P0, Pf, alpha, info)
    if not ver.ok:
        return None, f"at alpha = {alpha:.6g}: {ver.reason}"
    return (P0, Pf, info, ver), ver.reason


@captured_warnings
@small_blas
def certify_composite(closed_loop, *, alpha: float | None = None, max_iter: int = 40,
                      chain_design: str = "lyapunov", max_transient_bound: float | None = 100.0,
                      progress: bool = False) -> Certificate:
    """Structured certificate for a star or chain fleet of any size.

    Parameters
    ----------
    closed_loop : ClosedLoopFleet or Design
        Block structure of Eq 17.
    alpha : float, optional
        Certify this decay rate only (default: bisection up to 99 % of the slowest
        vehicle block's decay rate). Must be ``> 0``: ``alpha <= 0`` raises
        :class:`~symform.errors.SpecError` (it would prove nothing about stability).
    chain_design : {"lyapunov", "lmi"}
        Chains of identical followers: follower ``P`` from the Lyapunov equation (default,
        fastest) or from :func:`chain_ratio_lmi` (larger weight ratio, a less discounted V).
    max_transient_bound : float
        Trade decay rate for a useful certificate: when the fastest certified level's
        transient bound ``sqrt(cond P)`` (original coordinates, ``P = diag(a0 P0, w_i P_i)``)
        exceeds this, slower levels (:data:`TRADE_FRACTIONS` of the slowest block rate) are
        tried and the fastest one whose bound is at most this is returned. When none is,
        the fastest certificate is kept and ``transient_note`` says why the structure cannot
        give a smaller bound (a star's leader weight grows with the number of followers; a
        chain's geometric weights ``ratio^(i-1)`` make the bound grow like
        ``ratio^(-(n-1)/2)``). Ignored when ``alpha`` is given.

    Returns
    -------
    Certificate
        ``blocks`` holds ``P0``, ``a0``, ``P_followers`` (one per distinct follower) and the
        follower weights (``ratio`` or ``weights``). ``certified`` is true only with a
        verified decay rate ``> 0``.
    """
    t0 = time.perf_counter()
    alpha = check_alpha(alpha, "certify_composite")
    max_iter = as_int(max_iter, "max_iter", minimum=1, error=CertifySpecError)
    chain_design = check_name(chain_design, "chain_design", ("lyapunov", "lmi"))
    if max_transient_bound is not None:
        max_transient_bound = as_real(max_transient_bound, "max_transient_bound", lo=1.0,
                                      error=CertifySpecError)
    blocks = as_closed_loop(closed_loop)
    if blocks.topology == "general":
        raise CertifySpecError("the composite certificate handles star and chain topologies; "
                               "use method='monolithic' for other coupling graphs")
    rates = blocks.block_decay_rates()
    slowest = min(rates.values())
    extras = {"topology": blocks.topology, "n_followers": blocks.n_followers,
              "chain_design": chain_design if blocks.topology == "chain" else None,
              "n_states": blocks.n_states, "distinct_followers": len(blocks.groups),
              "block_decay_bound": slowest}

    if not slowest > 0:
        # F_c is lower block triangular: its spectrum is the union of the blocks' spectra.
        extras["solve_seconds"] = time.perf_counter() - t0
        worst = min(rates, key=rates.get)
        return Certificate.not_certified(
            "composite", f"no structured certificate: the {worst} block has an eigenvalue "
            f"with real part {-slowest:.6g} >= 0 (not exponentially stable)", extras=extras)
    use_lmi = (chain_design == "lmi" and blocks.topology == "chain"
               and blocks.n_followers >= 2 and len(blocks.groups) == 2)

    def design(b: ClosedLoopFleet, a: float):
        P0, Pf = lyapunov_blocks(b, a)
        if use_lmi:
            r1 = b.groups[1].representative
            _, P = chain_ratio_lmi(b.follower_blocks[r1], b.couplings[r1][1], a)
            if P is None:
                raise ValueError("chain LMI infeasible")
            Pf = {rep: P for rep in Pf}
        return P0, Pf

    if alpha is not None:
        levels = [float(alpha)]
    else:
        levels = [TARGET_FRACTION * slowest] if slowest > 0 else [0.0]
    got, why = _attempt(blocks, levels[0], design)
    best_alpha = levels[0] if got else None
    if got is None and alpha is None and slowest > 0:
        lo, hi, it = 0.0, levels[0], 0
        zero, why0 = _attempt(blocks, 0.0, design)
        if zero is not None:
            got, best_alpha = zero, 0.0
            while hi - lo > 1e-6 * hi and it < max_iter:
                mid = 0.5 * (lo + hi)
                cand, _ = _attempt(blocks, mid, design)
                it += 1
                if cand is None:
                    hi = mid
                else:
                    lo, got, best_alpha = mid, cand, mid
        else:
            why = why0
    extras["solve_seconds"] = time.perf_counter() - t0
    if got is None:
        return Certificate.not_certified("composite", f"no structured certificate: {why}",
                                         extras=extras)
    if not best_alpha > 0:
        return Certificate.not_certified(
            "composite", "no structured certificate with a positive decay rate (only "
            "alpha = 0 verified)", extras=extras)
    got, best_alpha, trade = _trade_transient(blocks, got, best_alpha, slowest, design,
                                              max_transient_bound, alpha is not None)
    extras.update(trade)
    P0, Pf, info, ver = got
    weights = {k: v for k, v in info.items() if k != "a0"}
    cert_blocks = {"P0": P0, "a0": float(info["a0"]), "P_followers": Pf, **weights}
    extras["a0"] = float(info["a0"])
    if "ratio" in info:
        extras["weight_ratio"] = float(info["ratio"])
    reason = f"verified: {ver.reason}; decay rate {best_alpha:.6g} 1/s"
    cert = Certificate.proven("composite", float(best_alpha), reason, blocks=cert_blocks,
                              checks=ver.checks, extras=extras)
    t1 = time.perf_counter()
    result = prove_structured(blocks, P0, Pf, best_alpha, info)
    cert = with_exact(cert, result, transient_bound(blocks=blocks, P0=P0, Pf=Pf, info=info))
    return cert.with_extras(exact_seconds=time.perf_counter() - t1)


#: Fractions of the slowest block decay rate tried when trading rate for transient bound.
TRADE_FRACTIONS = (0.9, 0.75, 0.5, 0.3, 0.1, 0.03)


def _bound_of(blocks: ClosedLoopFleet, got) -> tuple[float, float]:
    P0, Pf, info, _ = got
    return transient_bound(blocks=blocks, P0=P0, Pf=Pf, info=info)


def _trade_transient(blocks: ClosedLoopFleet, got, best_alpha: float, slowest: float,
                     design: Callable, limit: float | None, fixed: bool):
    """The fastest certified level whose transient bound is at most ``limit`` (see
    :func:`certify_composite`); returns ``(got, alpha, extras)``."""
    bound = _bound_of(blocks, got)
    extras: dict = {"max_transient_bound": limit}
    if limit is None:
        return got, best_alpha, extras
    if fixed or bound[0] <= limit:
        extras["transient_limit_met"] = bool(bound[0] <= limit)
        return got, best_alpha, extras
    tried = [[float(best_alpha), bound[1]]]
    smallest = bound
    for frac in TRADE_FRACTIONS:
        level = frac * slowest
        if level >= best_alpha:
            continue
        cand, _ = _attempt(blocks, level, design)
        if cand is None:
            continue
        b = _bound_of(blocks, cand)
        tried.append([float(level), b[1]])
        smallest = min(smallest, b, key=lambda x: x[1])
        if b[0] <= limit:
            extras.update(transient_limit_met=True, transient_trade_log10=tried,
                          fastest_decay_rate=float(best_alpha),
                          transient_note=f"decay rate lowered from {best_alpha:.6g} to "
                          f"{level:.6g} 1/s so that sqrt(cond P) = {b[0]:.4g} <= {limit:g}")
            return cand, level, extras
    if blocks.topology == "chain" and blocks.n_followers > 1:
        why = ("the chain's geometric weights ratio^(i-1) (ratio < 1 for this coupling) make "
               "sqrt(cond P) grow like ratio^(-(n-1)/2) with the chain length")
    else:
        why = ("the leader weight a0 must dominate the summed coupling of all followers, so "
               "cond P grows with the coupling strength and the number of followers")
    extras.update(transient_limit_met=False, transient_trade_log10=tried,
                  transient_note=f"no level of this structured certificate has a transient "
                  f"bound <= {limit:g} (smallest found 10^{smallest[1]:.3g}): {why}; the "
                  f"decay rate is certified but the Lyapunov bound on the peak of "
                  f"||x(t)|| / ||x(0)|| is this large")
    return got, best_alpha, extras
