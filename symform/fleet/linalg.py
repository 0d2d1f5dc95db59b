"""Small dense linear-algebra tools of the fleet layer.

Everything here works on one vehicle's matrices (a handful to a few dozen
states); the fleet-sized work is done by exploiting the block structure
(Eq 14, 17) so that these routines are called once per *distinct* vehicle.
"""

from __future__ import annotations

from collections.abc import Iterable
from contextlib import AbstractContextManager, nullcontext

import numpy as np

from symform._format import fmt_fixed, fmt_fixed_complex
from symform.errors import ModelError

__all__ = [
    "single_threaded_blas",
    "as_matrix",
    "scale_of",
    "orthonormal_range",
    "controllable_basis",
    "kalman_fixed_modes",
    "pbh_deficient_modes",
    "cluster_eigenvalues",
    "clean_complex",
    "sorted_eigenvalues",
    "complex_pairs",
    "format_complex",
    "format_real",
]

#: relative tolerance of the numerical rank decisions (staircase, PBH)
RANK_RTOL = 1e-9
#: relative tolerance below which two eigenvalues are treated as one
CLUSTER_RTOL = 1e-5


def single_threaded_blas() -> AbstractContextManager:
    """Context limiting BLAS to one thread, for loops over small per-vehicle matrices.

    Multi-threaded OpenBLAS spends more time synchronising threads than computing
    on a 6x6 triangular solve (scipy's CARE does several), which dominates a design
    of many distinct followers on a loaded machine. Uses ``threadpoolctl`` when it
    is installed and is a no-op otherwise.
    """
    global _CONTROLLER
    if _CONTROLLER is None:
        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:  # pragma: no cover - optional speed-up
            _CONTROLLER = False
        else:
            _CONTROLLER = ThreadpoolController()  # inspects the loaded libraries once
    if _CONTROLLER is False:  # pragma: no cover
        return nullcontext()
    return _CONTROLLER.limit(limits=1, user_api="blas")


_CONTROLLER = None


def as_matrix(value, what: str, *, rows: int | None = None, cols: int | None = None) -> np.ndarray:
    """``value`` as a finite 2-D float array, else a one-line :class:`ModelError`.

    Parameters
    ----------
    value : array-like
        The matrix.
    what : str
        How to name it in an error (``"leader A"``).
    rows, cols : int, optional
        Required shape.
    """
    try:
        M = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"{what} must be a numeric matrix, got {type(value).__name__}") from None
    if M.ndim == 1 and M.size == 0:
        M = M.reshape(rows or 0, cols or 0)
    if M.ndim != 2:
        raise ModelError(f"{what} must be a 2-D matrix (list of rows), got {M.ndim} dimension(s)")
    if not np.all(np.isfinite(M)):
        raise ModelError(f"{what} has NaN or infinite entries; give finite numbers")
    if rows is not None and M.shape[0] != rows:
        raise ModelError(f"{what} has {M.shape[0]} rows, expected {rows} (shape {M.shape})")
    if cols is not None and M.shape[1] != cols:
        raise ModelError(f"{what} has {M.shape[1]} columns, expected {cols} (shape {M.shape})")
    return M


def scale_of(*matrices: np.ndarray) -> float:
    """A magnitude for relative tolerances: the largest max-abs entry, at least 1."""
    return max([1.0] + [float(np.max(np.abs(M))) for M in matrices if M.size])


def orthonormal_range(M: np.ndarray, tol: float) -> np.ndarray:
    """Orthonormal basis of ``range(M)`` with singular values above ``tol``."""
    if M.size == 0:
        return np.zeros((M.shape[0], 0))
    U, s, _ = np.linalg.svd(M, full_matrices=False)
    return U[:, s > tol]


def controllable_basis(A: np.ndarray, B: np.ndarray, tol: float | None = None) -> np.ndarray:
    """Orthonormal basis of the controllable subspace of ``(A, B)``.

    Orthogonal staircase on the Krylov sequence ``B, AB, A^2 B, ...``: every new
    block is projected off the basis found so far before its rank is decided,
    which is the numerically sound way to grow ``range [B AB ... A^{n-1}B]``.
    """
    n = A.shape[0]
    if tol is None:
        tol = RANK_RTOL * scale_of(A, B) * max(n, 1)
    V = orthonormal_range(B, tol)
    new = V
    while new.shape[1] and V.shape[1] < n:
        W = A @ new
        W = W - V @ (V.T @ W)
        W = W - V @ (V.T @ W)  # re-orthogonalize once (classical Gram-Schmidt twice)
        new = orthonormal_range(W, tol)
        V = np.hstack([V, new])
    return V


def _complement(V: np.ndarray) -> np.ndarray:
    """Orthonormal basis of the orthogonal complement of ``range(V)`` (V orthonormal)."""
    n, r = V.shape
    if r == 0:
        return np.eye(n)
    if r == n:
        return np.zeros((n, 0))
    Q, _ = np.linalg.qr(np.hstack([V, np.eye(n)]), mode="complete")
    # The first r columns of Q span range(V); the remaining ones its complement.
    return Q[:, r:n]


def kalman_fixed_modes(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Modes of ``(A, B, C)`` that no output feedback moves, with multiplicity.

    These are the centralized fixed modes: the eigenvalues of ``A`` outside the
    controllable-and-observable part of the Kalman decomposition, i.e. the
    uncontrollable modes together with the unobservable modes of the
    controllable part (counted with algebraic multiplicity).
    """
    tol = RANK_RTOL * scale_of(A, B, C) * max(A.shape[0], 1)
    Vc = controllable_basis(A, B, tol)
    Wc = _complement(Vc)
    uncontrollable = np.linalg.eigvals(Wc.T @ A @ Wc) if Wc.shape[1] else np.zeros(0)
    Acc = Vc.T @ A @ Vc
    Ccc = C @ Vc
    Vo = controllable_basis(Acc.T, Ccc.T, tol)
    Wo = _complement(Vo)
    unobservable = np.linalg.eigvals(Wo.T @ Acc @ Wo) if Wo.shape[1] else np.zeros(0)
    modes = np.concatenate([uncontrollable, unobservable]).astype(complex)
    return clean_complex(modes, scale=scale_of(A))


def pbh_deficient_modes(
    A: np.ndarray, B: np.ndarray, *, transpose: bool = False, only_unstable: bool = True
) -> list[tuple[complex, int, int]]:
    """Eigenvalues failing the PBH rank test, as ``(lambda, rank, n)``.

    Parameters
    ----------
    A, B : ndarray
        The pair. With ``transpose=True`` ``B`` is an output matrix ``C`` and the
        test is ``rank [A - lambda I; C] < n`` (observability / detectability).
    only_unstable : bool
        Test only eigenvalues with real part >= 0 (stabilizability/detectability).
    """
    n = A.shape[0]
    scale = scale_of(A, B)
    out = []
    for lam, _mult in cluster_eigenvalues(np.linalg.eigvals(A), scale=scale):
        if only_unstable and lam.real < -CLUSTER_RTOL * scale:
            continue
        shifted = A - lam * np.eye(n)
        M = np.vstack([shifted, B]) if transpose else np.hstack([shifted, B])
        s = np.linalg.svd(M, compute_uv=False)
        rank = int(np.sum(s > 1e-8 * scale * max(n, 1)))
        if rank < n:
            out.append((complex(lam), rank, n))
    return out


def cluster_eigenvalues(
    eigs: Iterable[complex], *, scale: float = 1.0, rtol: float = CLUSTER_RTOL
) -> list[tuple[complex, int]]:
    """Group numerically equal eigenvalues: ``[(mean, multiplicity), ...]``.

    A defective eigenvalue of multiplicity k comes out of an eigen-solver as a
    ring of radius ~ eps^(1/k); the mean of the ring is accurate to ~eps, so
    clusters are represented by their mean (snapped to 0 / to the real axis
    when within tolerance).
    """
    eigs = np.asarray(list(eigs), dtype=complex)
    tol = rtol * max(scale, 1.0)
    order = np.lexsort((eigs.imag, eigs.real))
    clusters: list[list[complex]] = []
    centers: list[complex] = []
    for z in eigs[order]:
        for k, c in enumerate(centers):
            if abs(z - c) <= tol:
                clusters[k].append(z)
                centers[k] = complex(np.mean(clusters[k]))
                break
        else:
            clusters.append([z])
            centers.append(complex(z))
    out = []
    for c, members in zip(centers, clusters):
        re = 0.0 if abs(c.real) <= tol else c.real
        im = 0.0 if abs(c.imag) <= tol else c.imag
        out.append((complex(re, im), len(members)))
    return out


def clean_complex(z: np.ndarray, *, scale: float = 1.0, rtol: float = 1e-11,
                  keep_positive: bool = False) -> np.ndarray:
    """Snap round-off: parts smaller than ``rtol * scale`` become exactly 0.

    With ``keep_positive`` a positive real part is kept as it is (closed-loop
    eigenvalues: a tiny positive real part must not look marginal).
    """
    z = np.asarray(z, dtype=complex).copy()
    tol = rtol * max(scale, 1.0)
    re, im = z.real.copy(), z.imag.copy()
    snap = np.abs(re) <= tol
    if keep_positive:
        snap &= re <= 0
    re[snap] = 0.0
    im[np.abs(im) <= tol] = 0.0
    return re + 1j * im


def sorted_eigenvalues(z: np.ndarray) -> np.ndarray:
    """Eigenvalues in a deterministic order: by real part, then imaginary part."""
    z = np.asarray(z, dtype=complex)
    return z[np.lexsort((z.imag, z.real))]


def _sig(x: float, digits: int = 12) -> float:
    return float(f"{x:.{digits}g}")


def complex_pairs(z: Iterable[complex], digits: int = 12) -> list[list[float]]:
    """``[[re, im], ...]`` rounded to ``digits`` significant digits (stable JSON)."""
    return [[_sig(c.real, digits) + 0.0, _sig(c.imag, digits) + 0.0] for c in z]


def rounded_matrix(M: np.ndarray, digits: int = 12) -> list[list[float]]:
    """A matrix as a list of rows rounded to ``digits`` significant digits."""
    return [[_sig(float(v), digits) + 0.0 for v in row] for row in np.asarray(M)]


#: table formatting lives in symform._format (kept importable under the old names)
format_real = fmt_fixed
format_complex = fmt_fixed_complex
