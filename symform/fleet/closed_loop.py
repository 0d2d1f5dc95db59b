"""The closed-loop fleet ``zeta_dot = F_c zeta`` (Eq 17) in block form: the one closed-loop type.

``F_c`` is lower block triangular for the star and chain topologies: the leader block
``A_0 + B_0 K_0`` on top, then for each follower its augmented closed-loop block
``[[A_i, 0], [D_i, 0]] + [[B_i], [0]] K_i C_i`` and one coupling block (the ``E`` of
Eq 13/27, plus the leader-speed feedforward when the design uses it) from its source: the
leader (source ``-1``) or an earlier follower. :class:`ClosedLoopFleet` holds exactly that;
the design (:attr:`symform.fleet.lqr.Design.closed_loop`) builds it from a fleet, and
:meth:`ClosedLoopFleet.from_blocks` / :meth:`ClosedLoopFleet.identical` from plain numpy
matrices (validated). The certificates (:mod:`symform.certify`) consume it directly.

Identical followers share one block object, so a fleet of 100,000 followers holds one
follower matrix; :attr:`ClosedLoopFleet.groups` finds the followers with identical
``(block, coupling)`` pairs once.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp

from symform._checks import as_int, as_real_array
from symform.errors import CertificateError, InputTypeError, SpecError
from symform.fleet.assembly import assemble_block_lower
from symform.fleet.linalg import clean_complex, scale_of, single_threaded_blas, sorted_eigenvalues
from symform.limits import check_memory

__all__ = ["ClosedLoopFleet", "FollowerGroup", "BlockSpecError", "BlockTypeError",
           "DENSE_MAX_STATES"]

#: largest F_c whose eigenvalues are solved densely (cyclic custom topologies only)
DENSE_MAX_STATES = 4000


class BlockSpecError(SpecError, CertificateError):
    """Closed-loop blocks with bad values or inconsistent shapes (also a CertificateError)."""


class BlockTypeError(InputTypeError, CertificateError):
    """A closed-loop block of the wrong type (complex, strings; also a CertificateError)."""


@dataclass(frozen=True)
class FollowerGroup:
    """Followers with identical closed-loop blocks and couplings.

    Attributes
    ----------
    block : ndarray
        The followers' closed-loop diagonal block (shared).
    coupling : ndarray
        Their off-diagonal block of F_c from the source (shared).
    from_leader : bool
        The source is the leader (else an earlier follower).
    members : ndarray of int
        0-based follower indices, ascending.
    """

    block: np.ndarray
    coupling: np.ndarray
    from_leader: bool
    members: np.ndarray

    @property
    def representative(self) -> int:
        """The first member (its index addresses the group in per-follower dicts)."""
        return int(self.members[0])

    @property
    def count(self) -> int:
        """Number of followers in the group."""
        return int(self.members.size)


def _square(name: str, M: Any) -> np.ndarray:
    M = M.toarray() if sp.issparse(M) else M
    try:
        out = as_real_array(M, name, shape=None, error=BlockSpecError)
    except InputTypeError as exc:
        if isinstance(exc, CertificateError):
            raise
        raise BlockTypeError(str(exc)) from None
    if out.ndim != 2 or out.shape[0] != out.shape[1] or out.shape[0] == 0:
        raise BlockSpecError(f"{name} must be a non-empty square matrix, got shape "
                             f"{tuple(out.shape)}; pass the closed-loop matrix A + B K")
    return np.asarray(out, dtype=float)


def _real(name: str, M: Any) -> np.ndarray:
    M = M.toarray() if sp.issparse(M) else M
    try:
        return np.asarray(as_real_array(M, name, shape=None, error=BlockSpecError), dtype=float)
    except InputTypeError as exc:
        if isinstance(exc, CertificateError):
            raise
        raise BlockTypeError(str(exc)) from None


def _names(value: Sequence[str] | None) -> tuple[str, ...] | None:
    return None if value is None else tuple(str(s) for s in value)


class ClosedLoopFleet:
    """The closed-loop fleet ``zeta_dot = F_c zeta`` (Eq 17) in block form.

    Build it with :attr:`symform.fleet.lqr.Design.closed_loop`, or from numpy matrices with
    :meth:`from_blocks` / :meth:`identical`. The constructor itself trusts its arguments
    (shapes and sources already consistent).

    Parameters
    ----------
    leader_block : (n0, n0) ndarray
        ``A_0 + B_0 K_0``.
    follower_blocks : sequence of ndarray
        Each follower's closed-loop block (identical followers share one object).
    couplings : sequence of (int, ndarray)
        For each follower, its source (-1 = leader, else the 0-based index of an earlier
        follower) and its off-diagonal block of F_c, shape (size_i, size_source).
    leader_states, follower_states : sequence of str, optional
        State names of the leader block and of the (first) follower block.
    fleet : symform.fleet.Fleet, optional
        The open-loop fleet the design closed (None for blocks given as matrices).
    """

    def __init__(self, leader_block: np.ndarray, follower_blocks: Sequence[np.ndarray],
                 couplings: Sequence[tuple[int, np.ndarray]], *,
                 leader_states: Sequence[str] | None = None,
                 follower_states: Sequence[str] | None = None, fleet: Any = None,
                 _groups: list[FollowerGroup] | None = None):
        self.leader_block = leader_block
        self.follower_blocks = list(follower_blocks)
        self.couplings = [(int(s), E) for s, E in couplings]
        self.sources = np.fromiter((s for s, _ in self.couplings), dtype=np.int64,
                                   count=len(self.couplings))
        self.leader_states = _names(leader_states)
        self.follower_states = _names(follower_states)
        self.fleet = fleet
        self._eig_cache: dict[int, np.ndarray] = {}
        if _groups is not None:
            self.__dict__["groups"] = _groups

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_blocks(cls, leader: Any, followers: Sequence[Any],
                    couplings: Sequence[tuple[int, Any]], *,
                    leader_states: Sequence[str] | None = None,
                    follower_states: Sequence[str] | None = None) -> ClosedLoopFleet:
        """A closed loop from numpy (or scipy.sparse) blocks, validated.

        Parameters
        ----------
        leader : (n0, n0) array
            ``A0 + B0 K0``.
        followers : sequence of (ni, ni) arrays
            Augmented closed-loop follower blocks; identical followers may share one object
            (each distinct object is validated once).
        couplings : sequence of (int, array)
            For follower ``i``: ``(source, E_i)`` with ``source = -1`` for the leader or the
            index of an earlier follower; ``E_i`` maps the source's state into follower
            ``i``'s state derivative, shape ``(n_i, n_source)``.
        leader_states, follower_states : sequence of str, optional
            State names (the L2 gain finds the formation error ``e_...`` by name).

        Raises
        ------
        BlockTypeError
            Complex or non-numeric blocks (an InputTypeError and a CertificateError).
        BlockSpecError
            Non-square, non-finite or mis-shaped blocks, one coupling per follower missing, or
            a source that is not the leader or an earlier follower (one line).
        """
        lead = _square("leader block", leader)
        followers = list(followers)
        couplings = list(couplings)
        if len(couplings) != len(followers):
            raise BlockSpecError(
                f"{len(couplings)} couplings for {len(followers)} followers; "
                "give one (source, E) pair per follower")
        fcache: dict[int, np.ndarray] = {}
        for i, F in enumerate(followers):
            if id(F) not in fcache:
                fcache[id(F)] = _square(f"follower block {i}", F)
        blocks = [fcache[id(F)] for F in followers]
        sources = np.fromiter((int(s) for s, _ in couplings), dtype=np.int64,
                              count=len(couplings))
        bad = np.nonzero((sources < -1) | (sources >= np.arange(len(sources))))[0]
        if bad.size:
            i = int(bad[0])
            raise BlockSpecError(
                f"follower {i} is coupled to source {int(sources[i])}; a lower-block-triangular "
                "fleet needs source -1 (leader) or an earlier follower")
        ccache: dict[int, np.ndarray] = {}
        seen: set[tuple[int, int, int]] = set()
        out = []
        for i, (src, E) in enumerate(couplings):
            src = int(src)
            if id(E) not in ccache:
                ccache[id(E)] = _real(f"coupling of follower {i}", E)
            Ec = ccache[id(E)]
            n_src = lead.shape[0] if src < 0 else blocks[src].shape[0]
            key = (id(Ec), id(blocks[i]), n_src)
            if key not in seen:
                if Ec.shape != (blocks[i].shape[0], n_src):
                    raise BlockSpecError(
                        f"coupling of follower {i} has shape {Ec.shape}, expected "
                        f"{(blocks[i].shape[0], n_src)}; E maps the source state into "
                        "the follower state")
                seen.add(key)
            out.append((src, Ec))
        return cls(lead, blocks, out, leader_states=leader_states,
                   follower_states=follower_states)

    @classmethod
    def identical(cls, leader: Any, follower: Any, leader_coupling: Any, n_followers: int,
                  topology: str = "star", follower_coupling: Any = None,
                  leader_states: Sequence[str] | None = None,
                  follower_states: Sequence[str] | None = None) -> ClosedLoopFleet:
        """``n_followers`` identical followers sharing one block (validated once).

        ``topology="chain"`` couples follower ``i`` to ``i - 1`` through
        ``follower_coupling``; the first follower measures the leader.
        """
        try:
            n = as_int(n_followers, "n_followers", error=BlockSpecError)
        except InputTypeError as exc:
            if isinstance(exc, CertificateError):
                raise
            raise BlockTypeError(str(exc)) from None
        if n < 1:
            raise BlockSpecError(f"need at least one follower, got {n_followers}")
        if topology not in ("star", "chain"):
            raise BlockSpecError(f"topology must be 'star' or 'chain', got {topology!r}")
        chain = topology == "chain" and n > 1
        if chain and follower_coupling is None:
            raise BlockSpecError("a chain needs follower_coupling (follower i-1 -> i)")
        # Validate a two-follower template, then replicate the validated objects.
        m = 2 if chain else 1
        tmpl = cls.from_blocks(leader, [follower] * m,
                               [(-1, leader_coupling)] + [(0, follower_coupling)] * (m - 1))
        F, E0 = tmpl.follower_blocks[0], tmpl.couplings[0][1]
        if chain:
            Ef = tmpl.couplings[1][1]
            couplings = [(-1, E0)] + [(i - 1, Ef) for i in range(1, n)]
            groups = [FollowerGroup(F, E0, True, np.array([0], dtype=np.int64)),
                      FollowerGroup(F, Ef, False, np.arange(1, n, dtype=np.int64))]
        else:
            couplings = [(-1, E0)] * n
            groups = [FollowerGroup(F, E0, True, np.arange(n, dtype=np.int64))]
        return cls(tmpl.leader_block, [F] * n, couplings, leader_states=leader_states,
                   follower_states=follower_states, _groups=groups)

    def with_couplings(self, couplings: Sequence[tuple[int, np.ndarray]]) -> ClosedLoopFleet:
        """The same blocks with other coupling blocks (same sources and shapes, trusted)."""
        return ClosedLoopFleet(self.leader_block, self.follower_blocks, couplings,
                               leader_states=self.leader_states,
                               follower_states=self.follower_states, fleet=self.fleet)

    # ------------------------------------------------------------------ structure
    @property
    def n_followers(self) -> int:
        """Number of followers."""
        return len(self.follower_blocks)

    @cached_property
    def state_sizes(self) -> np.ndarray:
        """Rows of each vehicle's block in F_c (leader first)."""
        sizes = np.empty(self.n_followers + 1, dtype=np.int64)
        sizes[0] = self.leader_block.shape[0]
        for g in self.groups:
            sizes[1 + g.members] = g.block.shape[0]
        return sizes

    @cached_property
    def state_offsets(self) -> np.ndarray:
        """First state index of each vehicle (length n + 2, the last is :attr:`n_states`)."""
        return np.concatenate([[0], np.cumsum(self.state_sizes)])

    @property
    def n_states(self) -> int:
        """Number of states of F_c."""
        return int(self.state_offsets[-1])

    @cached_property
    def topology(self) -> str:
        """``"star"`` (all from the leader), ``"chain"`` (i from i-1) or ``"general"``."""
        if np.all(self.sources == -1):
            return "star"
        if np.array_equal(self.sources, np.arange(len(self.sources)) - 1):
            return "chain"
        return "general"

    @property
    def acyclic(self) -> bool:
        """No follower depends on itself through its sources (F_c block triangular)."""
        if self.fleet is not None:
            return bool(self.fleet.acyclic)
        return bool(np.all(self.sources < np.arange(len(self.sources))))

    @cached_property
    def groups(self) -> list[FollowerGroup]:
        """Followers with identical ``(block, coupling, source kind)``, by first member.

        Identity of the shared objects is tried first (the design shares one object per
        identical follower), then equality of the bytes; one dictionary pass over the
        followers, computed once.
        """
        by_id: dict[tuple[int, int, bool], int] = {}
        by_bytes: dict[tuple[bytes, bytes, bool], int] = {}
        members: dict[int, list[int]] = {}
        for i, (F, (src, E)) in enumerate(zip(self.follower_blocks, self.couplings)):
            kind = src < 0
            kid = (id(F), id(E), kind)
            rep = by_id.get(kid)
            if rep is None:
                kb = (F.tobytes() + repr(F.shape).encode(), E.tobytes() + repr(E.shape).encode(),
                      kind)
                rep = by_bytes.setdefault(kb, i)
                by_id[kid] = rep
            members.setdefault(rep, []).append(i)
        return [FollowerGroup(self.follower_blocks[r], self.couplings[r][1],
                              self.couplings[r][0] < 0, np.array(m, dtype=np.int64))
                for r, m in sorted(members.items())]

    @cached_property
    def representatives(self) -> np.ndarray:
        """For each follower, the representative (first member) of its group."""
        rep = np.empty(self.n_followers, dtype=np.int64)
        for g in self.groups:
            rep[g.members] = g.representative
        return rep

    def follower_state_names(self, i: int) -> tuple[str, ...] | None:
        """State names of follower ``i``'s block (own states, then its formation errors)."""
        if self.fleet is not None:
            block = self.fleet.followers[i]
            return tuple(block.states) + tuple(block.error_names)
        names = self.follower_states
        if names is not None and len(names) == self.follower_blocks[i].shape[0]:
            return names
        return None

    @cached_property
    def state_names(self) -> list[str] | None:
        """Names of every state of F_c (the fleet's, Eq 14 ordering), when known."""
        if self.fleet is not None:
            return list(self.fleet.state_names)
        if self.leader_states is None or self.follower_states is None:
            return None
        out = list(self.leader_states)
        for i in range(self.n_followers):
            names = self.follower_state_names(i)
            if names is None:
                return None
            out += [f"{s}_{i + 1}" for s in names]
        return out

    # ------------------------------------------------------------------ matrices
    @cached_property
    def Fc(self) -> sp.csr_matrix:
        """Sparse closed-loop matrix of Eq 17 in the ordering of Eq 14."""
        diagonal = [(self.leader_block, np.array([0]))]
        diagonal += [(g.block, 1 + g.members) for g in self.groups]
        off = [(g.coupling, 1 + g.members, 1 + self.sources[g.members]) for g in self.groups]
        return assemble_block_lower(self.state_sizes, diagonal, off)

    def dense(self) -> np.ndarray:
        """The dense F_c (small fleets: refused above the memory budget)."""
        n = self.n_states
        check_memory(8.0 * n * n, f"the dense F_c ({n:,} states)",
                     hint="use the block form (Fc is sparse) for large fleets")
        return self.Fc.toarray()

    def to_control(self):
        """``zeta_dot = F_c zeta`` as a python-control ``StateSpace`` (no inputs, every state
        an output, named by :attr:`state_names`; small fleets, like :meth:`dense`)."""
        import control

        n = self.n_states
        names = self.state_names or [f"x{k + 1}" for k in range(n)]
        return control.ss(self.dense(), np.zeros((n, 0)), np.eye(n), np.zeros((n, 0)),
                          states=list(names), outputs=list(names), name="closed_loop_fleet")

    def block_decay_rates(self) -> dict[str, float]:
        """``-max Re(eig)`` of the leader block and of each group's block (``follower<rep>``)."""
        rates = {"leader": -float(np.max(np.linalg.eigvals(self.leader_block).real))}
        for g in self.groups:
            rates[f"follower{g.representative}"] = -float(
                np.max(np.linalg.eigvals(g.block).real))
        return rates

    # ------------------------------------------------------------------ eigenvalues
    def block_eigenvalues(self, M: np.ndarray) -> np.ndarray:
        """Eigenvalues of one diagonal block (cached per block object)."""
        ev = self._eig_cache.get(id(M))
        if ev is None:
            ev = sorted_eigenvalues(clean_complex(np.linalg.eigvals(M), scale=scale_of(M),
                                                  keep_positive=True))
            self._eig_cache[id(M)] = ev
        return ev

    def _diagonal_blocks(self) -> list[np.ndarray]:
        return [self.leader_block] + [g.block for g in self.groups]

    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of F_c with multiplicity: the union of the diagonal blocks' spectra.

        Eq 18's factorization: F_c is lower block triangular, so
        ``det(lambda I - F_c)`` is the product of the diagonal blocks' determinants.
        Each distinct block is solved once. Order: leader, then followers 1..n.
        A custom topology with a cycle of followers is not block triangular in any
        vehicle order; its eigenvalues come from a dense solve of F_c (sorted).
        """
        if not self.acyclic:
            return self._dense_eigenvalues()
        self._solve_blocks(self._diagonal_blocks())
        out = np.empty(self.n_states, dtype=complex)
        n0 = self.leader_block.shape[0]
        out[:n0] = self.block_eigenvalues(self.leader_block)
        offs = self.state_offsets
        for g in self.groups:
            ev = self.block_eigenvalues(g.block)
            pos = (offs[1 + g.members][:, None] + np.arange(ev.size)[None, :]).ravel()
            out[pos] = np.tile(ev, g.count)
        return out

    def _solve_blocks(self, blocks: Sequence[np.ndarray]) -> None:
        """Eigenvalues of the blocks not solved yet: one batched LAPACK call per block size."""
        todo: dict[tuple[int, int], list[np.ndarray]] = {}
        seen = set(self._eig_cache)
        for M in blocks:
            if id(M) not in seen:
                seen.add(id(M))
                todo.setdefault(M.shape, []).append(M)
        with single_threaded_blas():
            for group in todo.values():
                stack = np.stack(group)
                ev = np.linalg.eigvals(stack).astype(complex)
                scale = np.maximum(np.abs(stack).max(axis=(1, 2)), 1.0)[:, None]
                tol = 1e-11 * scale
                # A positive real part is never snapped to 0: its sign is the verdict.
                ev = np.where((ev.real <= 0) & (ev.real >= -tol), 0.0, ev.real) + 1j * np.where(
                    np.abs(ev.imag) <= tol, 0.0, ev.imag)
                order = np.lexsort((ev.imag, ev.real), axis=-1)
                ev = np.take_along_axis(ev, order, axis=-1)
                for M, row in zip(group, ev):
                    self._eig_cache[id(M)] = row

    def _dense_eigenvalues(self) -> np.ndarray:
        if self.n_states > DENSE_MAX_STATES:
            raise SpecError(
                f"the topology has a cycle of followers, so F_c is not block triangular and its "
                f"eigenvalues need a dense solve, limited to {DENSE_MAX_STATES} states (got "
                f"{self.n_states}); use an acyclic topology or fewer followers"
            )
        Fc = self.Fc.toarray()
        return sorted_eigenvalues(clean_complex(la.eigvals(Fc), scale=scale_of(Fc),
                                                keep_positive=True))

    def max_real_eigenvalue(self) -> float:
        """Largest real part over the fleet (stable iff negative)."""
        if not self.acyclic:
            return float(np.max(self.eigenvalues().real))
        blocks = self._diagonal_blocks()
        self._solve_blocks(blocks)
        return max(float(np.max(self.block_eigenvalues(M).real)) for M in blocks)

    def is_stable(self) -> bool:
        """All closed-loop eigenvalues in the open left half plane."""
        return self.max_real_eigenvalue() < 0.0

    def __repr__(self) -> str:
        return (f"ClosedLoopFleet({self.n_followers} followers, {self.n_states} states, "
                f"{self.topology}, {len(self.groups)} follower group(s))")
