"""The block structure of the closed-loop fleet matrix ``F_c`` (Eq 17) that the certificates use.

``F_c`` is lower block triangular: the leader block ``A0 + B0 K0`` on top, then for each
follower its augmented closed-loop block ``[[A + B K1, B K2], [D, 0]]`` and one coupling
block (the ``E`` of Eq 13/27) from its source: the leader (star topology, source ``-1``)
or the previous follower (chain topology). :class:`FleetBlocks` holds exactly that and is
built either from the fleet layer's ``ClosedLoopFleet`` or from plain numpy matrices.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sps

from symform._checks import as_real_array
from symform.certify._args import CertifySpecError, CertifyTypeError, check_matrix
from symform.errors import CertificateError, InputTypeError

__all__ = ["FleetBlocks", "as_blocks"]


def _real(name: str, M) -> np.ndarray:
    try:
        return as_real_array(M, name, shape=None, error=CertifySpecError)
    except InputTypeError as exc:
        raise CertifyTypeError(str(exc)) from None


def _square(name: str, M) -> np.ndarray:
    M = check_matrix(M.toarray() if sps.issparse(M) else M, name)
    return np.asarray(M, dtype=float)


@dataclass
class FleetBlocks:
    """Leader block, follower blocks and couplings of a lower-block-triangular fleet.

    Parameters
    ----------
    leader : (n0, n0) array
        ``A0 + B0 K0``.
    followers : sequence of (ni, ni) arrays
        Augmented closed-loop follower blocks; identical followers may share one object.
    couplings : sequence of (int, array)
        For follower ``i``: ``(source, E_i)`` with ``source = -1`` for the leader or the
        index of the follower it measures its distance to; ``E_i`` maps the source's state
        into follower ``i``'s state derivative.
    leader_states, follower_states : sequence of str, optional
        State names (used to find ``u`` and ``e_x`` for the L2 gain).
    """

    leader: np.ndarray
    followers: list[np.ndarray]
    couplings: list[tuple[int, np.ndarray]]
    leader_states: tuple[str, ...] | None = None
    follower_states: tuple[str, ...] | None = None
    _groups: list[tuple[int, list[int]]] | None = field(default=None, repr=False)
    _sources: np.ndarray | None = field(default=None, repr=False)
    _rep: np.ndarray | None = field(default=None, repr=False)
    _n_states: int | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        # Work per distinct object (id), so 100,000 shared followers cost a dict pass.
        self.leader = _square("leader block", self.leader)
        followers = list(self.followers)
        couplings = list(self.couplings)
        if len(couplings) != len(followers):
            raise CertificateError(
                f"{len(couplings)} couplings for {len(followers)} followers; "
                "give one (source, E) pair per follower")
        fcache: dict[int, np.ndarray] = {}
        for i, F in enumerate(followers):
            if id(F) not in fcache:
                fcache[id(F)] = _square(f"follower block {i}", F)
        self.followers = [fcache[id(F)] for F in followers]
        sources = np.fromiter((int(s) for s, _ in couplings), dtype=np.int64,
                              count=len(couplings))
        bad = np.nonzero((sources < -1) | (sources >= np.arange(len(sources))))[0]
        if bad.size:
            i = int(bad[0])
            raise CertificateError(
                f"follower {i} is coupled to source {int(sources[i])}; a lower-block-triangular "
                "fleet needs source -1 (leader) or an earlier follower")
        ccache: dict[int, np.ndarray] = {}
        seen: set[tuple[int, int, int]] = set()
        out = []
        for i, (src, E) in enumerate(couplings):
            src = int(src)
            if id(E) not in ccache:
                ccache[id(E)] = _real(f"coupling of follower {i}",
                                      E.toarray() if sps.issparse(E) else E)
            Ec = ccache[id(E)]
            n_src = self.leader.shape[0] if src < 0 else self.followers[src].shape[0]
            key = (id(Ec), id(self.followers[i]), n_src)
            if key not in seen:
                if Ec.shape != (self.followers[i].shape[0], n_src):
                    raise CertificateError(
                        f"coupling of follower {i} has shape {Ec.shape}, expected "
                        f"{(self.followers[i].shape[0], n_src)}; E maps the source state into "
                        "the follower state")
                seen.add(key)
            out.append((src, Ec))
        self.couplings = out
        self._sources = sources

    @classmethod
    def identical(cls, leader, follower, leader_coupling, n_followers: int,
                  topology: str = "star", follower_coupling=None,
                  leader_states: tuple[str, ...] | None = None,
                  follower_states: tuple[str, ...] | None = None) -> FleetBlocks:
        """``n_followers`` identical followers sharing one block (validated once).

        ``topology="chain"`` couples follower ``i`` to ``i - 1`` through
        ``follower_coupling``; the first follower measures the leader.
        """
        n = int(n_followers)
        if n < 1:
            raise CertificateError(f"need at least one follower, got {n_followers}")
        if topology not in ("star", "chain"):
            raise CertificateError(f"topology must be 'star' or 'chain', got {topology!r}")
        if topology == "chain" and n > 1 and follower_coupling is None:
            raise CertificateError("a chain needs follower_coupling (follower i-1 -> i)")
        # Validate a two-follower template, then replicate the validated objects.
        m = 2 if topology == "chain" and n > 1 else 1
        tmpl_c = [(-1, leader_coupling)] + [(0, follower_coupling)] * (m - 1)
        t = cls(leader, [follower] * m, tmpl_c, leader_states, follower_states)
        F, E0 = t.followers[0], t.couplings[0][1]
        if topology == "chain" and n > 1:
            Ef = t.couplings[1][1]
            couplings = [(-1, E0)] + [(i - 1, Ef) for i in range(1, n)]
            sources = np.arange(n, dtype=np.int64) - 1
            groups = [(0, [0]), (1, list(range(1, n)))]
        else:
            couplings = [(-1, E0)] * n
            sources = np.full(n, -1, dtype=np.int64)
            groups = [(0, list(range(n)))]
        out = cls.__new__(cls)
        out.leader, out.followers, out.couplings = t.leader, [F] * n, couplings
        out.leader_states, out.follower_states = leader_states, follower_states
        out._sources, out._groups = sources, groups
        out._rep = np.zeros(n, dtype=np.int64)
        if topology == "chain" and n > 1:
            out._rep[1:] = 1
        out._n_states = t.leader.shape[0] + n * F.shape[0]
        return out

    # ------------------------------------------------------------------ structure
    @property
    def n_followers(self) -> int:
        return len(self.followers)

    @property
    def n_states(self) -> int:
        if self._n_states is None:
            sizes = {id(F): F.shape[0] for F in self.followers}
            counts: dict[int, int] = {}
            for F in self.followers:
                counts[id(F)] = counts.get(id(F), 0) + 1
            self._n_states = self.leader.shape[0] + sum(sizes[k] * c for k, c in counts.items())
        return self._n_states

    def representatives(self) -> np.ndarray:
        """For each follower, the index of its group's representative (see :meth:`groups`)."""
        if self._rep is None:
            rep = np.empty(self.n_followers, dtype=np.int64)
            for r, members in self.groups():
                rep[members] = r
            self._rep = rep
        return self._rep

    @property
    def topology(self) -> str:
        """``"star"`` (all from leader), ``"chain"`` (i from i-1) or ``"general"``."""
        sources = self._sources
        if np.all(sources == -1):
            return "star"
        if np.array_equal(sources, np.arange(len(sources)) - 1):
            return "chain"
        return "general"

    def groups(self) -> list[tuple[int, list[int]]]:
        """Followers with identical (block, coupling) pairs, as ``(representative, members)``.

        Identity of the shared objects is tried first (the fleet layer shares one object per
        identical follower), then equality of the bytes, so 100,000 followers group in
        milliseconds.
        """
        if self._groups is None:
            by_id: dict[tuple[int, int, int], int] = {}
            by_bytes: dict[tuple[bytes, bytes, int], int] = {}
            members: dict[int, list[int]] = {}
            for i, (F, (src, E)) in enumerate(zip(self.followers, self.couplings)):
                kind = -1 if src < 0 else 0
                kid = (id(F), id(E), kind)
                rep = by_id.get(kid)
                if rep is None:
                    kb = (F.tobytes() + repr(F.shape).encode(), E.tobytes() +
                          repr(E.shape).encode(), kind)
                    rep = by_bytes.setdefault(kb, i)
                    by_id[kid] = rep
                members.setdefault(rep, []).append(i)
            self._groups = sorted(members.items())
        return self._groups

    def dense(self) -> np.ndarray:
        """The dense ``F_c`` of Eq 17 (state order: leader, follower 1, ..., follower n)."""
        offsets = self.offsets()
        N = self.n_states
        Fc = np.zeros((N, N))
        n0 = self.leader.shape[0]
        Fc[:n0, :n0] = self.leader
        for i, (F, (src, E)) in enumerate(zip(self.followers, self.couplings)):
            a, b = offsets[i + 1], offsets[i + 2]
            Fc[a:b, a:b] = F
            sa, sb = offsets[src + 1], offsets[src + 2]
            Fc[a:b, sa:sb] = E
        return Fc

    def offsets(self) -> list[int]:
        """Start index of each vehicle's states (leader first) plus the total."""
        out = [0, self.leader.shape[0]]
        for F in self.followers:
            out.append(out[-1] + F.shape[0])
        return out

    def block_decay_rates(self) -> dict[str, float]:
        """``-max Re(eig)`` of the leader block and of each distinct follower block."""
        rates = {"leader": -float(np.max(np.linalg.eigvals(self.leader).real))}
        for rep, _ in self.groups():
            rates[f"follower{rep}"] = -float(np.max(np.linalg.eigvals(self.followers[rep]).real))
        return rates


def _from_closed_loop(cl) -> FleetBlocks:
    leader = cl.leader_block
    followers = list(cl.follower_blocks)
    couplings = [(int(s), E) for s, E in cl.couplings]
    leader_states = follower_states = None
    fleet = getattr(cl, "fleet", None)
    if fleet is not None:
        lead = getattr(fleet, "leader", None)
        if getattr(lead, "states", None) is not None:
            leader_states = tuple(str(s) for s in lead.states)
        fol = list(getattr(fleet, "followers", []) or [])
        if fol and getattr(fol[0], "states", None) is not None:
            follower_states = tuple(str(s) for s in fol[0].states) + tuple(
                str(s) for s in (getattr(fol[0], "error_names", None) or ()))
    return FleetBlocks(leader, followers, couplings, leader_states, follower_states)


def as_blocks(closed_loop, *, followers: Sequence | None = None,
              couplings: Sequence | None = None) -> FleetBlocks:
    """Normalise the input of :func:`symform.certify.certify` into :class:`FleetBlocks`.

    Accepts a :class:`FleetBlocks`, the fleet layer's ``ClosedLoopFleet`` (``leader_block``,
    ``follower_blocks``, ``couplings``), a ``Design`` (its ``closed_loop``), or a leader block
    with ``followers=`` and ``couplings=``.
    """
    if isinstance(closed_loop, FleetBlocks):
        return closed_loop
    if hasattr(closed_loop, "closed_loop") and not hasattr(closed_loop, "leader_block"):
        closed_loop = closed_loop.closed_loop
    if hasattr(closed_loop, "leader_block"):
        return _from_closed_loop(closed_loop)
    if followers is not None and couplings is not None:
        return FleetBlocks(closed_loop, list(followers), list(couplings))
    raise CertifyTypeError(
        f"cannot certify a {type(closed_loop).__name__}; pass a ClosedLoopFleet "
        "(design(fleet).closed_loop), a FleetBlocks, or a matrix with method='monolithic'")
