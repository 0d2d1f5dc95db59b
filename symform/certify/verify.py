"""Independent numpy/scipy verification of Lyapunov certificates.

Nothing here trusts a solver: each function takes the returned Lyapunov matrices and the
closed-loop matrices, rebuilds the Lyapunov residual ``F^T P + P F + 2 alpha P`` (Eq 17's
``F_c``) and checks with symmetric eigenvalue solvers that

* ``P`` is positive definite with margin: ``lambda_min(P) >= MARGIN * lambda_max(P)``
  (i.e. condition number at most ``1 / MARGIN``), and
* the residual is negative definite with margin:
  ``lambda_max(F^T P + P F + 2 alpha P) <= -MARGIN * scale`` with
  ``scale = lambda_max(P) * max(||F||_2, |alpha|, 1)`` (a relative margin far above the
  round-off of forming the residual, ``~ 1e-16 * scale``).

For structured certificates of large fleets the same residual is checked block-wise: the
residual of ``V = a0 zeta0^T P0 zeta0 + sum_i w_i zeta_i^T P_i zeta_i`` is an arrow (star)
or block-tridiagonal (chain) matrix, which is negative definite if and only if its diagonal
follower blocks are and the Schur complement (star) / every pivot of the block LDL^T
factorisation (chain) is.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg as sla

from symform.certify._blas import small_blas
from symform.fleet.closed_loop import ClosedLoopFleet

__all__ = [
    "MARGIN",
    "Verification",
    "check_dense",
    "check_star",
    "check_chain",
    "decay_rate_from_P",
]

#: Relative margin of every definiteness test (see module docstring).
MARGIN = 1e-9


@dataclass
class Verification:
    """Outcome of a check: ``ok``, a one-line ``reason`` and the numbers behind it."""

    ok: bool
    reason: str
    checks: dict[str, Any] = field(default_factory=dict)


def _sym(X: np.ndarray) -> np.ndarray:
    return 0.5 * (X + X.T)


def _eig_extremes(X: np.ndarray) -> tuple[float, float]:
    w = np.linalg.eigvalsh(_sym(X))
    return float(w[0]), float(w[-1])


def _residual(F: np.ndarray, P: np.ndarray, alpha: float) -> np.ndarray:
    return _sym(F.T @ P + P @ F + 2.0 * alpha * P)


def decay_rate_from_P(F: np.ndarray, P: np.ndarray) -> float:
    """The best decay rate that ``V = z^T P z`` proves for ``z' = F z``.

    It is the smallest generalized eigenvalue of the pencil ``(-(F^T P + P F), 2 P)``:
    the largest ``alpha`` with ``F^T P + P F + 2 alpha P <= 0``. Requires ``P > 0``.
    """
    P = _sym(np.asarray(P, dtype=float))
    w = sla.eigh(-_residual(F, P, 0.0), 2.0 * P, eigvals_only=True)
    return float(w[0])


def _check_P(name: str, P: np.ndarray, checks: dict[str, Any]) -> str | None:
    if not np.all(np.isfinite(P)):
        return f"{name} has non-finite entries"
    asym = float(np.max(np.abs(P - P.T))) if P.size else 0.0
    pmin, pmax = _eig_extremes(P)
    checks[f"{name}_min_eig"] = pmin
    checks[f"{name}_max_eig"] = pmax
    if asym > 1e-8 * max(abs(pmax), 1e-300):
        return f"{name} is not symmetric (max |P - P^T| = {asym:.3g})"
    if not pmin > MARGIN * pmax:
        return (f"{name} is not positive definite with margin (lambda_min = {pmin:.3g}, "
                f"lambda_max = {pmax:.3g}, margin {MARGIN:g})")
    return None


@small_blas
def check_dense(F: np.ndarray, P: np.ndarray, alpha: float) -> Verification:
    """Check ``P > 0`` and ``F^T P + P F + 2 alpha P < 0`` with the stated margins (dense)."""
    F = np.asarray(F, dtype=float)
    P = np.asarray(P, dtype=float)
    checks: dict[str, Any] = {"verification": "dense eigenvalues", "margin": MARGIN}
    if P.shape != F.shape:
        return Verification(False, f"P has shape {P.shape} but F_c has {F.shape}", checks)
    bad = _check_P("P", P, checks)
    if bad:
        return Verification(False, bad, checks)
    R = _residual(F, _sym(P), alpha)
    rmin, rmax = _eig_extremes(R)
    scale = checks["P_max_eig"] * max(np.linalg.norm(F, 2), abs(alpha), 1.0)
    checks["residual_max_eig"] = rmax
    checks["residual_margin"] = -rmax / scale
    checks["decay_rate_from_P"] = decay_rate_from_P(F, P)
    if not rmax <= -MARGIN * scale:
        return Verification(
            False,
            f"Lyapunov residual not negative definite at alpha = {alpha:.6g} "
            f"(lambda_max = {rmax:.3g}, needs <= {-MARGIN * scale:.3g})",
            checks)
    return Verification(True, "P > 0 and F_c^T P + P F_c + 2 alpha P < 0 re-checked in numpy",
                        checks)


def _neg_residual(F: np.ndarray, P: np.ndarray, alpha: float, name: str,
                  checks: dict[str, Any]) -> tuple[np.ndarray | None, str | None]:
    bad = _check_P(name, P, checks)
    if bad:
        return None, bad
    N = -_residual(F, _sym(P), alpha)
    nmin, _ = _eig_extremes(N)
    scale = checks[f"{name}_max_eig"] * max(np.linalg.norm(F, 2), abs(alpha), 1.0)
    checks[f"{name}_residual_max_eig"] = -nmin
    if not nmin >= MARGIN * scale:
        return None, (f"block residual of {name} not negative definite at alpha = "
                      f"{alpha:.6g} (lambda_max = {-nmin:.3g})")
    return N, None


def check_star(blocks: ClosedLoopFleet, P0: np.ndarray, a0: float,
               P_followers: dict[int, np.ndarray], alpha: float) -> Verification:
    """Block-wise check of the star (arrow-shaped) composite certificate.

    ``-(residual)`` of ``V = a0 zeta0^T P0 zeta0 + sum_i z_i^T P_i z_i`` is the arrow matrix
    ``[[a0 N0, -G_1^T, ...], [-G_1, N_1], ...]`` with ``N = -(F^T P + P F + 2 alpha P)`` and
    ``G_i = P_i E_i``. It is positive definite iff every ``N_i > 0`` and the Schur complement
    ``a0 N0 - sum_i G_i^T N_i^{-1} G_i > 0``; identical followers contribute ``n_g`` times.
    """
    checks: dict[str, Any] = {"verification": "block-wise Schur complement (arrow)",
                              "margin": MARGIN}
    if not a0 > 0:
        return Verification(False, f"leader weight a0 = {a0:.3g} must be positive", checks)
    N0, bad = _neg_residual(blocks.leader_block, P0, alpha, "P_leader", checks)
    if bad:
        return Verification(False, bad, checks)
    schur = a0 * N0
    for g in blocks.groups:
        rep, E = g.representative, g.coupling
        if not g.from_leader:
            return Verification(False, "check_star needs every follower coupled to the leader",
                                checks)
        P = P_followers[rep]
        N, bad = _neg_residual(blocks.follower_blocks[rep], P, alpha, f"P_follower{rep}", checks)
        if bad:
            return Verification(False, bad, checks)
        G = P @ E
        schur = schur - g.count * (G.T @ np.linalg.solve(N, G))
    smin, smax = _eig_extremes(schur)
    checks["schur_min_eig"] = smin
    checks["schur_margin"] = smin / (a0 * checks["P_leader_max_eig"])
    if not smin >= MARGIN * a0 * checks["P_leader_max_eig"]:
        return Verification(False, f"Schur complement of the arrow residual is not positive "
                                   f"definite (lambda_min = {smin:.3g}); increase a0", checks)
    return Verification(True, "per-vehicle blocks and arrow Schur complement re-checked in numpy",
                        checks)


def _pivot_ok(T: np.ndarray, N: np.ndarray) -> float:
    """lambda_min of ``N^{-1/2} T N^{-1/2}`` (pivot relative to its block)."""
    return float(sla.eigh(_sym(T), _sym(N), eigvals_only=True)[0])


def check_chain(blocks: ClosedLoopFleet, P0: np.ndarray, a0: float,
                P_followers: dict[int, np.ndarray], alpha: float,
                ratio: float | None = None, weights: np.ndarray | None = None) -> Verification:
    """Block-wise check of the chain (block-tridiagonal) composite certificate.

    With weights ``a0`` (leader) and ``w_i`` (followers) the negated residual is block
    tridiagonal with diagonal ``a0 N0, w_1 N_1, ...`` and sub-diagonal ``-w_i G_i``
    (``G_i = P_i E_i``). Its block LDL^T pivots, normalised by the weights, obey
    ``T_0 = N0``, ``T_i = N_i - (w_i / w_{i-1}) G_i T_{i-1}^{-1} G_i^T``; positive definite
    iff every ``T_i > 0``.

    Identical followers after the first with geometric weights ``w_i = ratio^(i-1)``: if
    ``T_1 >= N/2`` and ``N/2 - 2 ratio G N^{-1} G^T >= 0``, induction gives ``T_i >= N/2``
    for every ``i`` (``T_{i-1} >= N/2`` implies ``T_{i-1}^{-1} <= 2 N^{-1}``), so one
    constant-size check covers any chain length. Otherwise (``weights`` given) the recursion
    is run for every follower.
    """
    checks: dict[str, Any] = {"margin": MARGIN}
    n = blocks.n_followers
    N0, bad = _neg_residual(blocks.leader_block, P0, alpha, "P_leader", checks)
    if bad:
        return Verification(False, bad, checks)
    if not a0 > 0:
        return Verification(False, f"leader weight a0 = {a0:.3g} must be positive", checks)
    Ns: dict[int, np.ndarray] = {}
    rep_of = blocks.representatives
    for rep in (g.representative for g in blocks.groups):
        N, bad = _neg_residual(blocks.follower_blocks[rep], P_followers[rep], alpha,
                               f"P_follower{rep}", checks)
        if bad:
            return Verification(False, bad, checks)
        Ns[rep] = N

    def G(i: int) -> np.ndarray:
        return P_followers[rep_of[i]] @ blocks.couplings[i][1]

    if weights is None:
        if ratio is None or not ratio > 0:
            return Verification(False, "chain certificate needs a positive weight ratio", checks)
        checks["verification"] = "block LDL^T pivots by induction (chain)"
        N1 = Ns[rep_of[0]]
        T1 = N1 - (1.0 / a0) * G(0) @ np.linalg.solve(N0, G(0).T)
        checks["pivot1_rel_min_eig"] = _pivot_ok(T1, N1)
        if n >= 2:
            reps = {int(r) for r in np.unique(rep_of[1:])}
            if len(reps) != 1:
                return Verification(False, "induction check needs identical followers 2..n; "
                                           "pass per-follower weights", checks)
            rep = reps.pop()
            N = Ns[rep]
            r0 = rep_of[0]
            same = (np.array_equal(blocks.follower_blocks[r0], blocks.follower_blocks[rep])
                    and np.array_equal(P_followers[r0], P_followers[rep]))
            if not same:
                return Verification(False, "induction check needs follower 1's block and P "
                                           "equal to the others'; pass per-follower weights",
                                    checks)
            Gf = G(1)
            inv = 0.5 * N - 2.0 * ratio * Gf @ np.linalg.solve(N, Gf.T)
            checks["invariant_rel_min_eig"] = _pivot_ok(inv, N)
            if not checks["invariant_rel_min_eig"] >= MARGIN:
                return Verification(False, "chain invariant N/2 - 2 r G N^-1 G^T >= 0 fails; "
                                           "decrease the weight ratio", checks)
            if not checks["pivot1_rel_min_eig"] >= 0.5 + MARGIN:
                return Verification(False, "first pivot T_1 >= N/2 fails; increase a0", checks)
        elif not checks["pivot1_rel_min_eig"] >= MARGIN:
            return Verification(False, "first pivot not positive definite; increase a0", checks)
        return Verification(True, "per-vehicle blocks and chain pivots (induction) re-checked "
                                  "in numpy", checks)

    checks["verification"] = "block LDL^T pivots, every follower (chain)"
    weights = np.asarray(weights, dtype=float)
    T_prev, w_prev = N0, a0
    worst = np.inf
    for i in range(n):
        Ni = Ns[rep_of[i]]
        Gi = G(i)
        T = Ni - (weights[i] / w_prev) * Gi @ np.linalg.solve(T_prev, Gi.T)
        rel = _pivot_ok(T, Ni)
        worst = min(worst, rel)
        if not rel >= MARGIN:
            checks["worst_pivot_rel_min_eig"] = rel
            return Verification(False, f"chain pivot {i + 1} not positive definite "
                                       f"(relative lambda_min = {rel:.3g})", checks)
        T_prev, w_prev = T, weights[i]
    checks["worst_pivot_rel_min_eig"] = float(worst)
    return Verification(True, "per-vehicle blocks and every chain pivot re-checked in numpy",
                        checks)
