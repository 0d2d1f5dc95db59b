r"""Exact (rational) verification of Lyapunov certificates.

Every float64 number is a binary rational, so the float matrices a certificate publishes are
exact rational data: ``P`` (its upper triangle, mirrored, so it is exactly symmetric), the
closed-loop ``F`` (``Fraction(float)``) and the claimed decay rate ``alpha``. The checks below
form ``P`` and ``N = -(F^T P + P F + 2 alpha P)`` in exact integer arithmetic (all entries
scaled by one power of two) and prove positive definiteness by Sylvester's criterion: every
leading principal minor ``> 0``, computed by fraction-free (Bareiss) Gaussian elimination,
which is the exact ``LDL^T`` with all pivots ``> 0``. No rounding happens anywhere, so a
``True`` answer is a proof that ``V = z^T P z`` decays at rate ``alpha`` for ``z' = F z``.

Composite certificates are proved per distinct block, with the Schur/pivot coupling
conditions written as small block matrices (``n`` identical followers enter as the rational
factor ``1/n``), so 100,000 identical followers cost one block:

* star: ``[[a0 N0, -G_1^T, ...], [-G_1, N_1 / n_1, 0], ...] > 0`` (one row per follower
  group) is equivalent to ``N_g > 0`` and ``a0 N0 - sum_g n_g G_g^T N_g^{-1} G_g > 0``;
* chain (identical followers, weights ``ratio^(i-1)``): ``[[N/2, G], [G^T, N/(2 r)]] > 0``
  (the invariant ``N/2 - 2 r G N^-1 G^T > 0``) and ``[[N_1/2, G_0], [G_0^T, a0 N0]] > 0``
  (the first pivot ``T_1 > N_1/2``), see :func:`symform.certify.verify.check_chain`;
* chain with per-follower weights: the whole block-tridiagonal matrix, up to
  :data:`EXACT_MAX_STATES` states.

Above :data:`EXACT_MAX_STATES` rows only the float check runs (``verification: "float"``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from symform.fleet.closed_loop import ClosedLoopFleet

__all__ = ["EXACT_MAX_STATES", "ExactResult", "exact_positive_definite", "prove_dense",
           "prove_star", "prove_chain", "prove_structured", "transient_bound"]

#: Largest matrix (rows) the exact elimination handles; beyond it the cost (cubic in the
#: size, on integers that grow with the minors) is not worth it and the float check stands.
EXACT_MAX_STATES = 64


@dataclass(frozen=True)
class ExactResult:
    """``ok`` (proved), ``verification`` (``"exact"`` or ``"float"``) and ``reason``."""

    ok: bool
    verification: str
    reason: str


def _as_fractions(X: np.ndarray) -> np.ndarray:
    if isinstance(X, np.ndarray) and X.dtype == object:
        # already exact (e.g. P = T^T T of symform.certify.envelope_interval)
        return np.vectorize(Fraction, otypes=[object])(X) if X.size else X
    X = np.asarray(X, dtype=float)
    if not np.all(np.isfinite(X)):
        raise ValueError("non-finite entries")
    out = np.empty(X.shape, dtype=object)
    for idx, v in np.ndenumerate(X):
        out[idx] = Fraction(float(v))
    return out


def _sym_upper(P: np.ndarray) -> np.ndarray:
    """``P`` with its upper triangle mirrored: exactly symmetric, no rounding."""
    if not (isinstance(P, np.ndarray) and P.dtype == object):
        P = np.asarray(P, dtype=float)
    return np.triu(P) + np.triu(P, 1).T


def _int_matrix(X: np.ndarray) -> np.ndarray:
    """A positive integer multiple of the rational matrix ``X`` (object dtype)."""
    flat = list(X.ravel())
    den = 1
    for v in flat:
        den = den * v.denominator // math.gcd(den, v.denominator)
    out = np.empty(X.shape, dtype=object)
    for idx, v in np.ndenumerate(X):
        out[idx] = int(v * den)
    return out


def exact_positive_definite(M: np.ndarray) -> tuple[bool, int]:
    """Prove that the symmetric rational (or integer) matrix ``M`` is positive definite.

    Fraction-free (Bareiss) elimination: after step ``k`` the pivot is the ``(k+1)``-th
    leading principal minor; ``M > 0`` iff all of them are ``> 0`` (Sylvester).

    Returns
    -------
    (bool, int)
        ``(True, n)`` when proved, else ``(False, k)`` with ``k`` the first failing pivot.
    """
    A = np.asarray(M, dtype=object)
    if A.size and not isinstance(A.flat[0], int):
        A = _int_matrix(A)
    A = A.copy()
    n = A.shape[0]
    prev = 1
    for k in range(n):
        piv = A[k, k]
        if not piv > 0:
            return False, k
        if k + 1 < n:
            sub = A[k + 1:, k + 1:] * piv - np.outer(A[k + 1:, k], A[k, k + 1:])
            A[k + 1:, k + 1:] = sub // prev
        prev = piv
    return True, n


def _neg_residual_exact(F: np.ndarray, P: np.ndarray, alpha: Fraction) -> np.ndarray:
    """``-(F^T P + P F + 2 alpha P)`` exactly (rational object matrix)."""
    R = F.T.dot(P)
    R = R + R.T + (2 * alpha) * P
    return -R


def _prepare(F: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return _as_fractions(F), _as_fractions(_sym_upper(P))


def prove_dense(F: np.ndarray, P: np.ndarray, alpha: float,
                max_states: int = EXACT_MAX_STATES) -> ExactResult:
    """Exact proof of ``P > 0`` and ``F^T P + P F + 2 alpha P < 0`` (dense).

    ``alpha`` is taken as the exact binary rational ``Fraction(alpha)`` (the claimed rate).
    Larger than ``max_states``: not attempted (``verification = "float"``).
    """
    n = np.asarray(F).shape[0]
    if n > max_states:
        return ExactResult(False, "float", f"exact check skipped: {n} states > "
                           f"{max_states} (exact elimination limit); float check only")
    try:
        Fq, Pq = _prepare(F, P)
    except ValueError as exc:
        return ExactResult(False, "float", f"exact check impossible: {exc}")
    a = Fraction(float(alpha))
    ok, k = exact_positive_definite(Pq)
    if not ok:
        return ExactResult(False, "exact", f"exact check: P is not positive definite "
                           f"(leading minor {k + 1} <= 0)")
    ok, k = exact_positive_definite(_neg_residual_exact(Fq, Pq, a))
    if not ok:
        return ExactResult(False, "exact", f"exact check: -(F^T P + P F + 2 alpha P) is not "
                           f"positive definite at alpha = {float(a):.6g} (leading minor "
                           f"{k + 1} <= 0)")
    return ExactResult(True, "exact", f"proved in exact rational arithmetic (Bareiss LDL^T, "
                       f"{n} states): P > 0 and F^T P + P F + 2 alpha P < 0 at alpha = "
                       f"{float(a):.6g}")


def _block_parts(F: np.ndarray, P: np.ndarray, alpha: Fraction, name: str
                 ) -> tuple[np.ndarray | None, np.ndarray, str | None]:
    Fq, Pq = _prepare(F, P)
    ok, k = exact_positive_definite(Pq)
    if not ok:
        return None, Pq, f"{name} is not positive definite (exact, minor {k + 1})"
    N = _neg_residual_exact(Fq, Pq, alpha)
    ok, k = exact_positive_definite(N)
    if not ok:
        return None, Pq, (f"block residual of {name} is not negative definite at alpha = "
                          f"{float(alpha):.6g} (exact, minor {k + 1})")
    return N, Pq, None


def _bmat(rows: list[list[np.ndarray | None]], sizes: list[int]) -> np.ndarray:
    n = sum(sizes)
    out = np.empty((n, n), dtype=object)
    out[...] = Fraction(0)
    r0 = 0
    for i, row in enumerate(rows):
        c0 = 0
        for j, blk in enumerate(row):
            if blk is not None:
                out[r0:r0 + sizes[i], c0:c0 + sizes[j]] = blk
            c0 += sizes[j]
        r0 += sizes[i]
    return out


def prove_star(blocks: ClosedLoopFleet, P0: np.ndarray, a0: float,
               P_followers: dict[int, np.ndarray], alpha: float,
               max_states: int = EXACT_MAX_STATES) -> ExactResult:
    """Exact proof of the star composite certificate (per distinct block, see module doc)."""
    a = Fraction(float(alpha))
    w0 = Fraction(float(a0))
    size = blocks.leader_block.shape[0] + sum(g.block.shape[0] for g in blocks.groups)
    if size > max_states:
        return ExactResult(False, "float", f"exact check skipped: the arrow Schur matrix has "
                           f"{size} rows > {max_states} ({len(blocks.groups)} distinct "
                           "follower groups); float check only")
    try:
        N0, _, bad = _block_parts(blocks.leader_block, P0, a, "P_leader")
        if bad:
            return ExactResult(False, "exact", f"exact check: {bad}")
        rows_diag, cols = [w0 * N0], []
        for g in blocks.groups:
            N, Pq, bad = _block_parts(g.block, P_followers[g.representative], a,
                                      f"P_follower{g.representative}")
            if bad:
                return ExactResult(False, "exact", f"exact check: {bad}")
            G = Pq.dot(_as_fractions(g.coupling))
            rows_diag.append(N * Fraction(1, int(g.count)))
            cols.append(-G)
    except ValueError as exc:
        return ExactResult(False, "float", f"exact check impossible: {exc}")
    k = len(rows_diag)
    sizes = [m.shape[0] for m in rows_diag]
    rows: list[list[np.ndarray | None]] = [[None] * k for _ in range(k)]
    for i in range(k):
        rows[i][i] = rows_diag[i]
    for i, G in enumerate(cols, start=1):
        rows[i][0] = G
        rows[0][i] = G.T
    ok, m = exact_positive_definite(_bmat(rows, sizes))
    if not ok:
        return ExactResult(False, "exact", f"exact check: arrow Schur complement not positive "
                           f"definite (minor {m + 1})")
    return ExactResult(True, "exact", f"proved in exact rational arithmetic: every block and "
                       f"the arrow Schur complement ({len(blocks.groups)} follower group(s), "
                       f"{blocks.n_followers} followers) at alpha = {float(a):.6g}")


def prove_chain(blocks: ClosedLoopFleet, P0: np.ndarray, a0: float,
                P_followers: dict[int, np.ndarray], alpha: float,
                ratio: float | None = None, weights: np.ndarray | None = None,
                max_states: int = EXACT_MAX_STATES) -> ExactResult:
    """Exact proof of the chain composite certificate (see module doc)."""
    a = Fraction(float(alpha))
    w0 = Fraction(float(a0))
    rep_of = blocks.representatives
    n = blocks.n_followers
    try:
        N0, _, bad = _block_parts(blocks.leader_block, P0, a, "P_leader")
        if bad:
            return ExactResult(False, "exact", f"exact check: {bad}")
        parts: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        for rep in sorted({int(r) for r in rep_of}):
            N, Pq, bad = _block_parts(blocks.follower_blocks[rep], P_followers[rep], a,
                                      f"P_follower{rep}")
            if bad:
                return ExactResult(False, "exact", f"exact check: {bad}")
            parts[rep] = (N, Pq)

        def G(i: int) -> np.ndarray:
            return parts[int(rep_of[i])][1].dot(_as_fractions(blocks.couplings[i][1]))

        if weights is None:
            r = Fraction(float(ratio))
            N1 = parts[int(rep_of[0])][0]
            G0 = G(0)
            half = Fraction(1, 2) if n >= 2 else Fraction(1)
            s1 = [N1.shape[0], N0.shape[0]]
            ok, m = exact_positive_definite(_bmat([[N1 * half, G0], [G0.T, w0 * N0]], s1))
            if not ok:
                return ExactResult(False, "exact", f"exact check: first chain pivot fails "
                                   f"(minor {m + 1})")
            if n >= 2:
                N = parts[int(rep_of[1])][0]
                Gf = G(1)
                s = [N.shape[0], N.shape[0]]
                ok, m = exact_positive_definite(
                    _bmat([[N * Fraction(1, 2), Gf], [Gf.T, N / (2 * r)]], s))
                if not ok:
                    return ExactResult(False, "exact", f"exact check: chain invariant "
                                       f"N/2 - 2 r G N^-1 G^T > 0 fails (minor {m + 1})")
            return ExactResult(True, "exact", f"proved in exact rational arithmetic: every "
                               f"block, the first pivot and the chain invariant (any length, "
                               f"{n} followers) at alpha = {float(a):.6g}")
        size = blocks.n_states
        if size > max_states:
            return ExactResult(False, "float", f"exact check skipped: a chain with "
                               f"per-follower weights needs the whole {size}-row matrix "
                               f"> {max_states}; float check only")
        w = [Fraction(float(x)) for x in np.asarray(weights, dtype=float)]
        diag = [w0 * N0] + [w[i] * parts[int(rep_of[i])][0] for i in range(n)]
        sizes = [d.shape[0] for d in diag]
        rows: list[list[np.ndarray | None]] = [[None] * (n + 1) for _ in range(n + 1)]
        for i in range(n + 1):
            rows[i][i] = diag[i]
        for i in range(n):
            src = blocks.couplings[i][0]
            j = src + 1  # leader is row 0
            off = -w[i] * G(i)
            rows[i + 1][j] = off
            rows[j][i + 1] = off.T
        ok, m = exact_positive_definite(_bmat(rows, sizes))
    except ValueError as exc:
        return ExactResult(False, "float", f"exact check impossible: {exc}")
    if not ok:
        return ExactResult(False, "exact", f"exact check: chain residual not positive "
                           f"definite (minor {m + 1})")
    return ExactResult(True, "exact", f"proved in exact rational arithmetic: the whole "
                       f"{blocks.n_states}-state chain residual at alpha = {float(a):.6g}")


def prove_structured(blocks: ClosedLoopFleet, P0: np.ndarray, Pf: dict[int, np.ndarray],
                     alpha: float, info: dict) -> ExactResult:
    """:func:`prove_star` or :func:`prove_chain` by the fleet's topology."""
    if blocks.topology == "star":
        return prove_star(blocks, P0, info["a0"], Pf, alpha)
    return prove_chain(blocks, P0, info["a0"], Pf, alpha, ratio=info.get("ratio"),
                       weights=info.get("weights"))


def transient_bound(P: np.ndarray | None = None, *, blocks: ClosedLoopFleet | None = None,
                    P0: np.ndarray | None = None, Pf: dict[int, np.ndarray] | None = None,
                    info: dict | None = None) -> tuple[float, float]:
    """``sqrt(cond P)`` in the original coordinates and its log10.

    ``||z(t)|| <= sqrt(lambda_max(P) / lambda_min(P)) e^(-alpha t) ||z(0)||`` for a certificate
    ``V = z^T P z`` of decay rate alpha. For a composite certificate ``P`` is block diagonal
    ``diag(a0 P0, w_i P_i)``; the extremes are taken over the blocks and weights (in logs, so
    geometric chain weights of 100,000 followers do not overflow).
    """
    if P is not None:
        w = np.linalg.eigvalsh(_sym_upper(P))
        lo, hi = np.log10(w[0]) if w[0] > 0 else np.inf, np.log10(w[-1])
        log_c = 0.5 * (hi - lo)
        return (float(10 ** log_c) if log_c < 300 else float("inf")), float(log_c)
    assert blocks is not None and P0 is not None and Pf is not None and info is not None
    e0 = np.linalg.eigvalsh(_sym_upper(P0))
    la = np.log10(float(info["a0"]))
    lmin, lmax = la + np.log10(e0[0]), la + np.log10(e0[-1])
    rep_of = blocks.representatives
    if "weights" in info:
        logw = np.log10(np.asarray(info["weights"], dtype=float))
    else:
        r = float(info.get("ratio", 1.0)) if blocks.topology == "chain" else 1.0
        logw = None
        n = blocks.n_followers
        wlo, whi = (min(0.0, (n - 1) * np.log10(r)), max(0.0, (n - 1) * np.log10(r)))
    for rep in sorted({int(x) for x in rep_of}):
        ef = np.linalg.eigvalsh(_sym_upper(Pf[rep]))
        if logw is not None:
            sel = logw[rep_of == rep]
            wlo, whi = float(sel.min()), float(sel.max())
        lmin = min(lmin, wlo + np.log10(ef[0]))
        lmax = max(lmax, whi + np.log10(ef[-1]))
    log_c = 0.5 * (lmax - lmin)
    return (float(10 ** log_c) if log_c < 300 else float("inf")), float(log_c)


def with_exact(cert, result: ExactResult, bound: tuple[float, float]):
    """``cert`` with ``verification``, ``exact_reason`` and ``transient_bound`` extras.

    A certified ``cert`` whose exact check *failed* (``verification == "exact"`` and not
    ``ok``) is revoked: the float check passed but the proof did not, so nothing is claimed.
    """
    tb, log_tb = bound
    extras = {"verification": result.verification if result.ok or result.verification ==
              "float" else "exact", "exact_reason": result.reason,
              "transient_bound": None if not math.isfinite(tb) else tb,
              "transient_bound_log10": log_tb}
    if not cert.certified:
        return cert.with_extras(**extras)
    out = cert.with_extras(**extras)
    if result.ok:
        return out.replace(reason=f"{cert.reason}; {result.reason}")
    if result.verification == "float":
        return out.replace(reason=f"{cert.reason}; {result.reason}")
    return out.revoked(f"float check passed but the exact proof failed: {result.reason}")
