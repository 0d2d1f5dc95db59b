"""Decentralized fixed modes of a leader-follower fleet (Eq 18), three independent ways.

A mode ``lambda`` of F is a *decentralized fixed mode* if it is an eigenvalue of
``F + G K H`` for every block-diagonal ``K = blockdiag(K_0, K_1, ..., K_n)`` (one
block per vehicle: inputs ``u_i``, outputs ``y_i``). The fleet can be formation
stabilized by decentralized feedback iff every fixed mode is in the open left
half plane.

* ``structured``: for an input-output LBT fleet ``F + G K H`` is LBT with
  diagonal blocks ``A_ii + B_i K_i C_i`` (Eq 18's factorization), so the fixed
  modes are the union of each vehicle's centralized fixed modes (its
  uncontrollable or unobservable modes, from a Kalman decomposition), with
  multiplicity. One decomposition per distinct vehicle: linear in n.
* ``rank``: Anderson-Clements / Davison test on the full F, G, H:
  ``lambda`` is fixed iff for some partition of the channels into S and its
  complement ``rank [[F - lambda I, G_S], [H_Sc, 0]] < N``. 2^(n+1) partitions,
  so small fleets only. Multiplicity: the rank deficiency alone counts
  eigenvectors (geometric multiplicity) and misses Jordan chains, so the test
  is repeated on the k-fold Jordan lift ``T_k = I_k (x) (F - lambda I) - N_k (x) I``
  (``N_k`` the upper shift), with ``G_S``, ``H_Sc`` repeated block-diagonally:
  ``kN - rank`` counts the chains of length <= k, which for the centralized
  partitions is exactly ``dim ker (A_u - lambda I)^k`` of the uncontrollable
  (or unobservable) part, i.e. the algebraic multiplicity once k reaches the
  index. k grows while some partition's deficiency still grows. (For mixed
  partitions the lift is this module's extension of the test; the tests check
  it against ``structured`` and ``random`` on fleets with Jordan blocks.)
* ``random``: Wang-Davison: the eigenvalues of F that stay eigenvalues of
  ``F + G K H`` for several random decentralized K, counted with the smallest
  multiplicity seen (dense eigen-solves; small and medium fleets).
"""

from __future__ import annotations

from itertools import product
from typing import Any

import numpy as np
import scipy.linalg as la

from symform._checks import as_int, check_options, describe
from symform._format import fmt_fixed_complex
from symform.errors import InputTypeError, SpecError
from symform.fleet.assembly import Fleet
from symform.fleet.linalg import (
    CLUSTER_RTOL,
    clean_complex,
    cluster_eigenvalues,
    complex_pairs,
    kalman_fixed_modes,
    scale_of,
    single_threaded_blas,
    sorted_eigenvalues,
)

__all__ = ["fixed_modes", "FixedModes", "METHODS", "RANK_MAX_FOLLOWERS", "DENSE_MAX_STATES"]

METHODS = ("auto", "structured", "rank", "random")
#: the rank test enumerates 2^(n+1) channel partitions
RANK_MAX_FOLLOWERS = 10
#: the random method works on dense F (eigen-solves of size n_states)
DENSE_MAX_STATES = 4000


class FixedModes:
    """Fixed modes of a fleet with multiplicity.

    Attributes
    ----------
    modes : ndarray of complex
        Every fixed mode, repeated by multiplicity, sorted (real, then imag).
    method : str
        ``structured``, ``rank`` or ``random`` (the one actually used).
    stable, unstable : ndarray
        The split by real part (``unstable`` includes the imaginary axis: such a
        mode blocks asymptotic stabilization).
    per_vehicle : dict, optional
        ``structured`` only: ``{"leader": modes, "follower": modes}``.
    """

    def __init__(self, modes: np.ndarray, method: str, *, tol: float,
                 per_vehicle: dict[str, np.ndarray] | None = None, n_followers: int = 0):
        self.modes = sorted_eigenvalues(np.asarray(modes, dtype=complex))
        self.method = method
        self.tol = tol
        self.per_vehicle = per_vehicle or {}
        self.n_followers = n_followers

    @property
    def stable(self) -> np.ndarray:
        """Fixed modes with real part < 0 (harmless to decentralized stabilization)."""
        return self.modes[self.modes.real < -self.tol]

    @property
    def unstable(self) -> np.ndarray:
        """Fixed modes with real part >= 0: no decentralized controller moves them."""
        return self.modes[self.modes.real >= -self.tol]

    @property
    def formation_stabilizable(self) -> bool:
        """True iff no fixed mode is in the closed right half plane."""
        return self.unstable.size == 0

    def __len__(self) -> int:
        return int(self.modes.size)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``fixed_modes`` (``[re, im]``, with multiplicity), ``method``, split."""
        return {
            "fixed_modes": complex_pairs(self.modes),
            "method": self.method,
            "n_fixed_modes": int(self.modes.size),
            "stable_fixed_modes": complex_pairs(self.stable),
            "unstable_fixed_modes": complex_pairs(self.unstable),
            "formation_stabilizable": self.formation_stabilizable,
            "n_followers": self.n_followers,
        }

    def format_table(self) -> str:
        """Readable list of the distinct fixed modes with multiplicities."""
        lines = [f"decentralized fixed modes (Eq 18), method {self.method}: "
                 f"{self.modes.size} with multiplicity"]
        if self.modes.size == 0:
            lines.append("  none: every mode can be moved by decentralized feedback")
        for lam, mult in cluster_eigenvalues(self.modes, scale=1.0):
            kind = "stable" if lam.real < -self.tol else "UNSTABLE / marginal"
            lines.append(f"  lambda = {fmt_fixed_complex(lam):>18}  x {mult:<7d} {kind}")
        for who, modes in self.per_vehicle.items():
            shown = ", ".join(fmt_fixed_complex(z) for z in modes) or "none"
            lines.append(f"  {who}: {shown}")
        verdict = (
            "formation stabilizable by decentralized feedback" if self.formation_stabilizable
            else "NOT formation stabilizable: a fixed mode is not in the open left half plane"
        )
        lines.append(f"  {verdict}")
        return "\n".join(lines)


# --------------------------------------------------------------------------- methods
def _structured(fleet: Fleet) -> FixedModes:
    # An acyclic custom topology is LBT after reordering the vehicles (G, H stay block
    # diagonal), and the union of the per-vehicle fixed modes does not depend on the order.
    if not (fleet.lower_block_triangular or fleet.acyclic):
        raise SpecError(
            "method 'structured' needs an input-output lower-block-triangular fleet (up to "
            "reordering); this topology has a cycle of followers, use method 'rank' or 'random'"
        )
    lead = fleet.leader
    leader_modes = kalman_fixed_modes(lead.A, lead.B, lead.C)
    parts = [leader_modes]
    per_vehicle = {"leader": sorted_eigenvalues(leader_modes)}
    distinct = fleet.distinct_followers
    for block in distinct:
        modes = kalman_fixed_modes(block.A_aug, block.B_aug, block.C)
        count = len(fleet.members(block))
        parts.append(np.tile(modes, count))
        label = "follower" if len(distinct) == 1 else fleet.describe_members(block)
        per_vehicle[label] = sorted_eigenvalues(modes)
    scale = scale_of(lead.A, *(b.A_aug for b in distinct))
    return FixedModes(np.concatenate(parts), "structured", tol=CLUSTER_RTOL * scale,
                      per_vehicle=per_vehicle, n_followers=fleet.n_followers)


def _dense(fleet: Fleet) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if fleet.n_states > DENSE_MAX_STATES:
        raise SpecError(
            f"the fleet has {fleet.n_states} states, too many for a dense fixed-mode method "
            f"(limit {DENSE_MAX_STATES}); use method 'structured'"
        )
    return fleet.F.toarray(), fleet.G.toarray(), fleet.H.toarray()


def _channels(fleet: Fleet) -> list[tuple[slice, slice]]:
    """(input columns, output rows) of each vehicle's channel."""
    io, so = fleet.input_offsets, fleet.state_offsets
    return [(slice(io[k], io[k + 1]), slice(so[k], so[k + 1]))
            for k in range(fleet.n_followers + 1)]


def _rank_deficiency(shifted: np.ndarray, G: np.ndarray, H: np.ndarray,
                     channels: list[tuple[slice, slice]], in_S: tuple[bool, ...], k: int,
                     tol: float) -> int:
    """``kN - rank [[T_k, I_k (x) G_S], [I_k (x) H_Sc, 0]]`` (k = 1: Anderson-Clements)."""
    N = shifted.shape[0]
    Ik = np.eye(k)
    T = np.kron(Ik, shifted) - np.kron(np.eye(k, k=1), np.eye(N)) if k > 1 else shifted
    cols = [np.kron(Ik, G[:, c]) for (c, _), s in zip(channels, in_S) if s]
    rows = [np.kron(Ik, H[r, :]) for (_, r), s in zip(channels, in_S) if not s]
    top = np.hstack([T, *cols]) if cols else T
    if rows:
        C = np.vstack(rows)
        top = np.vstack([top, np.hstack([C, np.zeros((C.shape[0], top.shape[1] - k * N))])])
    s = np.linalg.svd(top, compute_uv=False)
    return k * N - int(np.sum(s > tol * k))


def _rank(fleet: Fleet) -> FixedModes:
    if fleet.n_followers > RANK_MAX_FOLLOWERS:
        raise SpecError(
            f"method 'rank' enumerates 2^(n+1) channel partitions and is limited to "
            f"{RANK_MAX_FOLLOWERS} followers (got {fleet.n_followers}); "
            "use 'structured' or 'random'"
        )
    F, G, H = _dense(fleet)
    N = F.shape[0]
    scale = scale_of(F, G, H)
    channels = _channels(fleet)
    rank_tol = 1e-8 * scale * N
    partitions = list(product((False, True), repeat=len(channels)))
    modes = []
    for lam, mult in cluster_eigenvalues(la.eigvals(F), scale=scale):
        shifted = F - lam * np.eye(N)
        # k = 1: the plain test; stop early once a partition shows the full multiplicity.
        deficiency: dict[tuple[bool, ...], int] = {}
        for in_S in partitions:
            deficiency[in_S] = _rank_deficiency(shifted, G, H, channels, in_S, 1, rank_tol)
            if deficiency[in_S] >= mult:
                break
        growing = {S: d for S, d in deficiency.items() if d > 0}
        worst = max(deficiency.values())
        k = 1
        # Jordan chains: lift while some deficient partition still gains (Weyr
        # characteristic: the gains never increase with k, so a zero gain is final).
        while growing and worst < mult and k < mult:
            k += 1
            nxt = {}
            for S, d in growing.items():
                d_k = _rank_deficiency(shifted, G, H, channels, S, k, rank_tol)
                worst = max(worst, d_k)
                if d_k > d:
                    nxt[S] = d_k
            growing = nxt
        modes.extend([lam] * min(worst, mult))
    return FixedModes(np.array(modes, dtype=complex), "rank", tol=CLUSTER_RTOL * scale,
                      n_followers=fleet.n_followers)


def _random(fleet: Fleet, trials: int = 3, seed: int = 0) -> FixedModes:
    F, G, H = _dense(fleet)
    scale = scale_of(F, G, H)
    channels = _channels(fleet)
    rng = np.random.default_rng(seed)
    gain_scale = scale / max(scale_of(G) * scale_of(H), 1e-12)
    tol = CLUSTER_RTOL * scale
    open_loop = cluster_eigenvalues(la.eigvals(F), scale=scale)
    counts = np.array([mult for _, mult in open_loop])
    centers = np.array([lam for lam, _ in open_loop], dtype=complex)
    for _ in range(trials):
        K = np.zeros((G.shape[1], H.shape[0]))
        for cols, rows in channels:
            block = rng.standard_normal((cols.stop - cols.start, rows.stop - rows.start))
            K[cols, rows] = gain_scale * block
        closed = la.eigvals(F + G @ K @ H)
        dist = np.abs(closed[None, :] - centers[:, None])
        seen = np.sum(dist <= tol, axis=1)
        counts = np.minimum(counts, seen)
    modes = np.repeat(centers, counts)
    return FixedModes(clean_complex(modes, scale=scale), "random", tol=tol,
                      n_followers=fleet.n_followers)


def fixed_modes(fleet: Fleet, method: str = "auto", *, seed: int = 0,
                **options: Any) -> FixedModes:
    """Decentralized fixed modes of ``fleet`` (Eq 18).

    Parameters
    ----------
    fleet : Fleet
    method : {"auto", "structured", "rank", "random"}
        ``auto`` is ``structured`` for an LBT fleet (up to reordering the
        vehicles: no cycle of followers), else ``rank`` for up to
        :data:`RANK_MAX_FOLLOWERS` followers, else ``random``.
    seed : int
        Seed of the random gains (``random``).

    Returns
    -------
    FixedModes

    Raises
    ------
    InputTypeError
        ``fleet`` is not a :class:`Fleet`, ``method`` not a string, ``seed`` not an
        integer, or an unknown option was given.
    SpecError
        An unknown method, or a method the fleet is too large or not LBT for.
    """
    check_options(options, ("seed",), "fixed_modes()")
    if not isinstance(fleet, Fleet):
        raise InputTypeError(f"fixed_modes() needs a Fleet, got {type(fleet).__name__}")
    if not isinstance(method, str):
        raise InputTypeError(f"fixed_modes() method must be a string, one of "
                             f"{', '.join(METHODS)}; got {describe(method)}")
    if method not in METHODS:
        raise SpecError(f"unknown fixed-mode method {describe(method)}; use one of "
                        f"{', '.join(METHODS)}")
    seed = as_int(seed, "fixed_modes() seed", minimum=0)
    if method == "auto":
        if fleet.lower_block_triangular or fleet.acyclic:
            method = "structured"
        elif fleet.n_followers <= RANK_MAX_FOLLOWERS:
            method = "rank"
        else:
            method = "random"
    if method == "structured":
        with single_threaded_blas():
            return _structured(fleet)
    if method == "rank":
        with single_threaded_blas():  # many small SVDs: thread start-up would dominate
            return _rank(fleet)
    return _random(fleet, seed=seed)
