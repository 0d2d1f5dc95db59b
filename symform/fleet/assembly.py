"""The n-vehicle leader-follower system ``zeta_dot = F zeta + G mu``, ``y = H zeta`` (Eq 14).

State ordering is the paper's ``[x0, x1, e01, x2, e02, ..., xn, e0n]``; inputs
``[u0, u1, ..., un]``; outputs ``[y0, y1, ..., yn]`` with ``y_i = [C_i1 x_i; C_i2 e_0i]``.
F, G and H are assembled directly in COO form from the distinct vehicle blocks
(identical followers share one block), so building a fleet of 100,000 followers
costs a few vectorised array operations, not 100,000 matrix copies.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cached_property
from typing import Any

import numpy as np
import scipy.sparse as sp

from symform._checks import describe
from symform.errors import InputTypeError, ResourceLimitError, SpecError
from symform.fleet.blocks import FollowerBlock, VehicleBlock, follower_block, leader_block
from symform.limits import check_memory

__all__ = ["Fleet", "TOPOLOGIES", "MAX_FOLLOWERS", "MAX_CONTROL_STATES", "assemble_block_lower",
           "estimate_bytes"]

TOPOLOGIES = ("star", "chain")

#: most followers in one fleet: the assembly keeps per-follower Python bookkeeping
#: (block lists, index lists, names), so beyond this the time, not only the memory, explodes
MAX_FOLLOWERS = 1_000_000

#: most states of :meth:`Fleet.to_control`: python-control's StateSpace is dense, and its
#: poles, zeros and simulations cost O(n^3); beyond this use the sparse F, G, H
MAX_CONTROL_STATES = 2000
#: dense copies of F and H (n x n) and of G and D (n x m) that python-control holds at once
_CONTROL_COPIES = 3

# Planning figures of estimate_bytes (measured on the paper's fleet, with margin):
#: per nonzero of F, G, H: COO triplets (24 B), their concatenation (24 B), CSR (16 B)
_BYTES_PER_NONZERO = 64
#: per state: its name and output name as Python strings, offsets, closed-loop eigenvalue
_BYTES_PER_STATE = 160
#: per follower: list slots, index lists of Python ints, sources, sizes
_BYTES_PER_FOLLOWER = 400


def _check_count(n_followers) -> int:
    if isinstance(n_followers, (bool, np.bool_)) or not isinstance(n_followers,
                                                                  (int, np.integer)):
        raise InputTypeError(
            f"followers must be a positive integer, got {describe(n_followers)}; give 1 or more"
        )
    if n_followers <= 0:
        raise SpecError(f"followers = {n_followers}: a fleet needs at least one follower")
    if n_followers > MAX_FOLLOWERS:
        raise ResourceLimitError(
            f"followers = {describe(int(n_followers))}: more than the {MAX_FOLLOWERS:,} "
            "followers a fleet may have; give fewer followers"
        )
    return int(n_followers)


def estimate_bytes(leader: VehicleBlock, followers: Sequence[tuple[FollowerBlock, int]]
                   ) -> float:
    """Planned peak memory of a fleet's arrays (F, G, H, names, bookkeeping), in bytes.

    Parameters
    ----------
    leader : VehicleBlock
    followers : sequence of (FollowerBlock, count)
        Each distinct follower block and how many followers use it.
    """
    n_max = max([leader.n] + [b.n for b, _ in followers])

    def per_vehicle(b: VehicleBlock, coupling: int) -> float:
        nnz = (np.count_nonzero(b.block_A) + np.count_nonzero(b.block_B)
               + np.count_nonzero(b.block_C) + coupling)
        return nnz * _BYTES_PER_NONZERO + b.size * _BYTES_PER_STATE

    total = per_vehicle(leader, 0)
    for block, count in followers:
        total += float(count) * (per_vehicle(block, block.p * n_max) + _BYTES_PER_FOLLOWER)
    return total


def _check_fleet_memory(leader: VehicleBlock, followers: Sequence[tuple[FollowerBlock, int]],
                        n: int) -> None:
    check_memory(estimate_bytes(leader, followers),
                 f"a fleet of {n:,} followers (F, G, H and their names)",
                 hint="give fewer followers")


def _sources(topology, n: int) -> tuple[str, np.ndarray]:
    """Source vehicle of each follower's error (-1 = leader, k = follower k, 0-based)."""
    if isinstance(topology, str):
        if topology == "star":
            return "star", np.full(n, -1, dtype=np.int64)
        if topology == "chain":
            return "chain", np.arange(-1, n - 1, dtype=np.int64)
        raise SpecError(
            f"unknown topology {describe(topology)}; use one of {', '.join(TOPOLOGIES)} "
            "(or a list of source indices, -1 = leader)"
        )
    try:
        src = np.array(list(topology), dtype=np.int64)
    except (TypeError, ValueError):
        raise SpecError(
            f"unknown topology {describe(topology)}; use 'star', 'chain' or a list of source "
            "indices"
        ) from None
    if src.shape != (n,):
        raise SpecError(f"topology lists {src.size} sources for {n} followers; give one each")
    bad = [(k, int(s)) for k, s in enumerate(src) if s < -1 or s >= n or s == k]
    if bad:
        k, s = bad[0]
        raise SpecError(
            f"topology: follower {k} has source {s}; sources are -1 (leader) or another "
            f"follower's index 0..{n - 1}"
        )
    return "custom", src


def assemble_block_lower(
    sizes: np.ndarray,
    diagonal: Sequence[tuple[np.ndarray, np.ndarray]],
    off_diagonal: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]] = (),
    col_sizes: np.ndarray | None = None,
) -> sp.csr_matrix:
    """Sparse block matrix from repeated dense blocks.

    Parameters
    ----------
    sizes : ndarray of int
        Row-block sizes (one per vehicle).
    diagonal : sequence of (block, vehicles)
        Dense ``block`` placed at block position ``(k, k)`` for every ``k`` in ``vehicles``.
    off_diagonal : sequence of (block, row_vehicles, col_vehicles)
        Dense ``block`` at ``(r, c)`` for every pair.
    col_sizes : ndarray of int, optional
        Column-block sizes (default ``sizes``).
    """
    col_sizes = sizes if col_sizes is None else col_sizes
    roff = np.concatenate([[0], np.cumsum(sizes)])
    coff = np.concatenate([[0], np.cumsum(col_sizes)])
    rows, cols, vals = [], [], []

    def place(block, rv, cv):
        r, c = np.nonzero(block)
        if r.size == 0 or len(rv) == 0:
            return
        rows.append((roff[rv][:, None] + r[None, :]).ravel())
        cols.append((coff[cv][:, None] + c[None, :]).ravel())
        vals.append(np.tile(block[r, c], len(rv)))

    for block, vehicles in diagonal:
        vehicles = np.asarray(vehicles, dtype=np.int64)
        place(block, vehicles, vehicles)
    for block, rv, cv in off_diagonal:
        place(block, np.asarray(rv, dtype=np.int64), np.asarray(cv, dtype=np.int64))
    shape = (int(roff[-1]), int(coff[-1]))
    if not rows:
        return sp.csr_matrix(shape)
    M = sp.coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=shape
    )
    return M.tocsr()


class Fleet:
    """An n-vehicle leader-follower system in the paper's input-output LBT form (Eq 14).

    Build one with :meth:`leader_follower`. Attributes: ``leader``
    (:class:`VehicleBlock`), ``followers`` (list of :class:`FollowerBlock`,
    identical followers are the same object), ``sources`` (each follower's
    reference vehicle, -1 = leader), ``topology``, ``measure_distance``; the
    sparse ``F, G, H`` and the names are computed on first use.
    """

    def __init__(
        self,
        leader: VehicleBlock,
        followers: Sequence[FollowerBlock],
        sources: np.ndarray,
        topology: str,
        measure_distance: bool,
    ):
        self.leader = leader
        self.followers = list(followers)
        self.sources = np.asarray(sources, dtype=np.int64)
        self.topology = topology
        self.measure_distance = bool(measure_distance)
        # Distinct follower blocks and which followers use each (0-based indices).
        groups: dict[int, list[int]] = {}
        self._distinct: list[FollowerBlock] = []
        for k, block in enumerate(self.followers):
            if id(block) not in groups:
                groups[id(block)] = []
                self._distinct.append(block)
            groups[id(block)].append(k)
        self._members = {key: np.array(v, dtype=np.int64) for key, v in groups.items()}

    # ------------------------------------------------------------------ construction
    @classmethod
    def leader_follower(
        cls,
        leader,
        follower,
        n_followers: int | None = None,
        measure_distance: bool = True,
        topology: str | Sequence[int] = "star",
    ) -> Fleet:
        """Assemble a leader and ``n_followers`` followers (Eq 12-14).

        Parameters
        ----------
        leader : object with ``A, B`` (and ``states``, ``inputs``)
            The leader's linear model (Eq 24).
        follower : object with ``A, B`` (optionally ``D, E``), or a list of them
            The followers' model (Eq 26-27), shared by all followers, or one model
            per follower for a heterogeneous fleet. Without ``D, E`` the 3-axis
            error of Eq 13 is built on the ``u v w`` states.
        n_followers : int
            Number of followers (with a list, optional; must match its length).
        measure_distance : bool
            ``C_i2 = I`` (true) or ``C_i2 = 0`` (false, Section III's remark).
        topology : {"star", "chain"} or sequence of int
            ``star``: every follower regulates its distance to the leader (the
            paper). ``chain``: follower i to follower i-1, follower 1 to the
            leader. A sequence gives each follower's source (-1 = leader,
            k = follower k, 0-based).

        Returns
        -------
        Fleet
        """
        if not isinstance(measure_distance, (bool, np.bool_)):
            raise InputTypeError(f"measure_distance must be true or false, got "
                                 f"{describe(measure_distance)}")
        lead = leader_block(leader)
        if isinstance(follower, (list, tuple)):
            models = list(follower)
            if not models:
                raise SpecError("the follower list is empty; give at least one follower model")
            if n_followers is None:
                n_followers = len(models)
            n = _check_count(n_followers)
            if n != len(models):
                raise SpecError(
                    f"n_followers = {n} but {len(models)} follower models were given; "
                    "give one model per follower or a single shared model"
                )
        else:
            if n_followers is None:
                raise SpecError("n_followers is required with a single follower model")
            n = _check_count(n_followers)
            models = None
        topo, sources = _sources(topology, n)

        if models is None:
            block = follower_block(follower, lead, measure_distance=measure_distance)
            _check_fleet_memory(lead, [(block, n)], n)
            blocks = [block] * n
        else:
            by_object: dict[int, FollowerBlock] = {}
            by_content: dict[str, FollowerBlock] = {}
            counts: dict[int, list] = {}
            blocks = []
            for k, model in enumerate(models):
                block = by_object.get(id(model))
                if block is None:
                    block = follower_block(
                        model, lead, measure_distance=measure_distance, name=f"follower {k + 1}"
                    )
                    block = by_content.setdefault(block.key, block)
                    by_object[id(model)] = block
                counts.setdefault(id(block), [block, 0])[1] += 1
                blocks.append(block)
            _check_fleet_memory(lead, [tuple(c) for c in counts.values()], n)
        fleet = cls(lead, blocks, sources, topo, measure_distance)
        fleet._check_couplings()
        return fleet

    def _check_couplings(self) -> None:
        # Building each distinct coupling once validates every source/target pair.
        self.coupling_groups  # noqa: B018

    # ------------------------------------------------------------------ structure
    @property
    def n_followers(self) -> int:
        """Number of followers n."""
        return len(self.followers)

    @property
    def distinct_followers(self) -> list[FollowerBlock]:
        """The distinct follower blocks, in order of first use."""
        return list(self._distinct)

    def members(self, block: FollowerBlock) -> np.ndarray:
        """0-based indices of the followers that use ``block``."""
        return self._members[id(block)]

    def describe_members(self, block: FollowerBlock, limit: int = 8) -> str:
        """``follower 3`` or ``followers 2, 4, 5 (+ 10 more)``: who uses ``block`` (1-based)."""
        members = self.members(block)
        shown = ", ".join(str(k + 1) for k in members[:limit])
        more = f" (+ {len(members) - limit} more)" if len(members) > limit else ""
        return f"follower{'s' if len(members) > 1 else ''} {shown}{more}"

    def block(self, vehicle: int) -> VehicleBlock:
        """Block of vehicle ``vehicle`` (-1 = leader, k = follower k, 0-based)."""
        return self.leader if vehicle < 0 else self.followers[vehicle]

    @cached_property
    def state_sizes(self) -> np.ndarray:
        """Rows of each vehicle's block in F: ``[n_0, n_1 + p_1, ...]``."""
        sizes = np.empty(self.n_followers + 1, dtype=np.int64)
        sizes[0] = self.leader.size
        for block in self._distinct:
            sizes[1 + self.members(block)] = block.size
        return sizes

    @cached_property
    def input_sizes(self) -> np.ndarray:
        """Columns of each vehicle's block in G: ``[m_0, m_1, ...]``."""
        sizes = np.empty(self.n_followers + 1, dtype=np.int64)
        sizes[0] = self.leader.m
        for block in self._distinct:
            sizes[1 + self.members(block)] = block.m
        return sizes

    @cached_property
    def state_offsets(self) -> np.ndarray:
        """First state index of each vehicle's block (length n + 2, last = n_states)."""
        return np.concatenate([[0], np.cumsum(self.state_sizes)])

    @cached_property
    def input_offsets(self) -> np.ndarray:
        """First input index of each vehicle (length n + 2, last = n_inputs)."""
        return np.concatenate([[0], np.cumsum(self.input_sizes)])

    @cached_property
    def coupling_groups(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """``(block, target_vehicles, source_vehicles)`` for the off-diagonal blocks of F.

        ``block`` is the full ``(size_i, size_source)`` block ``[[0], [E]]``; vehicle
        indices are block positions (0 = leader, k = follower k, 1-based).
        """
        groups: dict[tuple[int, int], list] = {}
        for k, (block, src) in enumerate(zip(self.followers, self.sources)):
            source = self.block(int(src))
            key = (id(block), id(source))
            if key not in groups:
                E = block.coupling(source, source_is_leader=src < 0)
                full = np.zeros((block.size, source.size))
                full[block.n :, : source.n] = E
                full.setflags(write=False)
                groups[key] = [full, [], []]
            groups[key][1].append(k + 1)
            groups[key][2].append(int(src) + 1)
        return [(g[0], np.array(g[1]), np.array(g[2])) for g in groups.values()]

    @property
    def couplings(self) -> list[tuple[int, np.ndarray]]:
        """For each follower ``(source_index, block)``: its off-diagonal block of F.

        ``source_index`` is -1 for the leader, else the source follower's 0-based
        index; ``block`` maps the source's block of states into this follower's
        (only the error rows are nonzero: ``E``). Shared between identical pairs.
        """
        out: list[tuple[int, np.ndarray] | None] = [None] * self.n_followers
        for full, targets, sources in self.coupling_groups:
            for t, s in zip(targets, sources):
                out[t - 1] = (int(s) - 1, full)
        return out  # type: ignore[return-value]

    # ------------------------------------------------------------------ matrices
    def _diagonal(self, attr: str) -> list[tuple[np.ndarray, np.ndarray]]:
        parts = [(getattr(self.leader, attr), np.array([0]))]
        for block in self._distinct:
            parts.append((getattr(block, attr), 1 + self.members(block)))
        return parts

    @cached_property
    def F(self) -> sp.csr_matrix:
        """State matrix of Eq 14: diagonal blocks ``A_0``, ``[[A_i, 0], [D_i, 0]]``, E below."""
        return assemble_block_lower(self.state_sizes, self._diagonal("block_A"),
                                    self.coupling_groups)

    @cached_property
    def G(self) -> sp.csr_matrix:
        """Input matrix of Eq 14: block diagonal ``B_0``, ``[[B_i], [0]]``."""
        return assemble_block_lower(self.state_sizes, self._diagonal("block_B"),
                                    col_sizes=self.input_sizes)

    @cached_property
    def H(self) -> sp.csr_matrix:
        """Output matrix of Eq 14: block diagonal ``C_0 = I``, ``blockdiag(C_i1, C_i2)``."""
        return assemble_block_lower(self.state_sizes, self._diagonal("block_C"))

    @property
    def n_states(self) -> int:
        return int(self.state_offsets[-1])

    @property
    def n_inputs(self) -> int:
        return int(self.input_offsets[-1])

    @property
    def n_outputs(self) -> int:
        return int(self.state_offsets[-1])

    @cached_property
    def lower_block_triangular(self) -> bool:
        """Whether (F, G, H) is in input-output LBT form, checked from the sparsity.

        F must have no entry above the vehicle-block diagonal, and G and H none
        off it (the partition is the paper's: vehicle i's block is
        ``[x_i, e_0i]`` with inputs ``u_i`` and outputs ``y_i``).
        """
        vs = np.repeat(np.arange(self.n_followers + 1), self.state_sizes)
        vi = np.repeat(np.arange(self.n_followers + 1), self.input_sizes)
        F, G, H = self.F.tocoo(), self.G.tocoo(), self.H.tocoo()
        return bool(
            np.all(vs[F.row] >= vs[F.col])
            and np.all(vs[G.row] == vi[G.col])
            and np.all(vs[H.row] == vs[H.col])
        )

    @cached_property
    def acyclic(self) -> bool:
        """Whether no follower depends on itself through its sources (no cycle).

        Then F is block lower triangular after reordering the vehicles, and its
        spectrum (and F_c's) is the union of the diagonal blocks' (Eq 18). A cycle
        of followers regulating to one another couples their blocks.
        """
        if self.topology in TOPOLOGIES:
            return True
        state = np.zeros(self.n_followers, dtype=np.int8)  # 0 new, 1 on the path, 2 done
        for start in range(self.n_followers):
            path = []
            k = start
            while k >= 0 and state[k] == 0:
                state[k] = 1
                path.append(k)
                k = int(self.sources[k])
            if k >= 0 and state[k] == 1:
                return False
            state[path] = 2
        return True

    # ------------------------------------------------------------------ names
    @property
    def state_names(self) -> list[str]:
        """``u_0 ... d_perp_0, u_1 ... e_x_1, ...``; ``e_x_i`` is follower i's error
        with respect to its source (the leader in ``star``, follower i-1 in ``chain``)."""
        out = [f"{s}_0" for s in self.leader.states]
        for k, b in enumerate(self.followers, start=1):
            out.extend(f"{s}_{k}" for s in b.states)
            out.extend(f"{e}_{k}" for e in b.error_names)
        return out

    @property
    def input_names(self) -> list[str]:
        """``u_prop_0, delta_r_0, u_prop_1, ...``."""
        out = [f"{s}_0" for s in self.leader.inputs]
        for k, b in enumerate(self.followers, start=1):
            out.extend(f"{s}_{k}" for s in b.inputs)
        return out

    @property
    def output_names(self) -> list[str]:
        """``y_<state>``: what each row of H measures (zero rows when C_i2 = 0)."""
        return [f"y_{s}" for s in self.state_names]

    # ------------------------------------------------------------------ reports
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary with the contract keys (``sources`` for up to 1,000 followers)."""
        out = {
            "n_states": self.n_states,
            "n_inputs": self.n_inputs,
            "n_outputs": self.n_outputs,
            "lower_block_triangular": self.lower_block_triangular,
            "state_names": self.state_names,
            "input_names": self.input_names,
            "n_followers": self.n_followers,
            "distinct_followers": len(self._distinct),
            "topology": self.topology,
            "measure_distance": self.measure_distance,
            "nnz": {"F": int(self.F.nnz), "G": int(self.G.nnz), "H": int(self.H.nnz)},
        }
        if self.n_followers <= 1000:
            out["sources"] = self.sources.tolist()
        if self.n_states <= 100:
            out.update(F=self.F.toarray(), G=self.G.toarray(), H=self.H.toarray())
        return out

    def to_control(self, *, max_states: int = MAX_CONTROL_STATES):
        """The open-loop fleet (Eq 14) as a python-control ``StateSpace``.

        ``zeta_dot = F zeta + G mu``, ``y = H zeta`` with named signals: states
        :attr:`state_names`, inputs :attr:`input_names`, outputs :attr:`output_names`.
        The sparse matrices are made dense, so the size is checked first.

        Parameters
        ----------
        max_states : int
            Most states allowed (default :data:`MAX_CONTROL_STATES`).

        Returns
        -------
        control.StateSpace

        Raises
        ------
        ResourceLimitError
            More than ``max_states`` states, or the dense matrices would not fit in the
            memory limit (:func:`symform.limits.check_memory`).
        InputTypeError, SpecError
            ``max_states`` is not an integer, or is below 1.
        """
        from symform._checks import as_int
        from symform.limits import check_count

        max_states = as_int(max_states, "Fleet.to_control() max_states", minimum=1)
        n, m = self.n_states, self.n_inputs
        hint = ("use the sparse fleet.F, fleet.G, fleet.H, fewer followers, or a larger "
                "max_states")
        check_count(n, max_states, "the fleet's state count for the dense Fleet.to_control()",
                    hint=hint)
        check_memory(_CONTROL_COPIES * 8.0 * (2 * n * n + 2 * n * m),
                     f"the dense {n}-state python-control model of the fleet", hint=hint)
        import control

        return control.ss(self.F.toarray(), self.G.toarray(), self.H.toarray(),
                          np.zeros((self.n_outputs, m)), states=self.state_names,
                          inputs=self.input_names, outputs=self.output_names,
                          name=f"fleet_{self.n_followers}_followers")

    def block_pattern(self) -> list[str]:
        """Vehicle-block sparsity of F: ``A`` diagonal block, ``E`` coupling, ``.`` zero."""
        nv = self.n_followers + 1
        vs = np.repeat(np.arange(nv), self.state_sizes)
        F = self.F.tocoo()
        grid = [["."] * nv for _ in range(nv)]
        for r, c in set(zip(vs[F.row].tolist(), vs[F.col].tolist())):
            grid[r][c] = "A" if r == c else "E"
        return ["".join(row) for row in grid]

    def format_table(self) -> str:
        """Readable summary of the assembly."""
        distance = "measured" if self.measure_distance else "NOT measured (C_i2 = 0)"
        lbt = "yes" if self.lower_block_triangular else "no"
        lead = self.leader
        lines = [
            f"leader-follower fleet (Eq 14): 1 leader + {self.n_followers} "
            f"follower{'s' if self.n_followers != 1 else ''}, "
            f"topology {self.topology}, distance {distance}",
            f"  F: {self.n_states} x {self.n_states} ({self.F.nnz} nonzeros)   "
            f"G: {self.n_states} x {self.n_inputs}   H: {self.n_outputs} x {self.n_states}",
            f"  input-output lower block triangular: {lbt}",
            f"  leader: states {' '.join(lead.states)}; inputs {' '.join(lead.inputs)}",
        ]
        for block in self._distinct:
            members = self.members(block)
            who = "every follower" if len(members) == self.n_followers else \
                self.describe_members(block)
            lines.append(
                f"  {who}: states {' '.join(block.states)} + error {' '.join(block.error_names)}; "
                f"inputs {' '.join(block.inputs)}"
            )
        if self.n_states <= 60:
            lines.append("  state ordering: " + " ".join(self.state_names))
        if self.n_followers <= 12:
            lines.append("  block pattern of F (rows: vehicle 0 = leader, 1..n; "
                         "A = diagonal block, E = coupling):")
            lines.extend(f"    {k:>2} {row}" for k, row in enumerate(self.block_pattern()))
        return "\n".join(lines)

    def __repr__(self) -> str:
        return (f"Fleet(n_followers={self.n_followers}, topology={self.topology!r}, "
                f"measure_distance={self.measure_distance})")

    def _repr_html_(self) -> str:
        """Jupyter: the assembly's sizes, then one row per vehicle type (states, inputs)."""
        from symform._html import html_pairs, html_section, html_table

        distance = "measured" if self.measure_distance else "not measured (C_i2 = 0)"
        summary = [
            ("followers", str(self.n_followers)),
            ("topology", self.topology),
            ("distance", distance),
            ("F", f"{self.n_states} x {self.n_states} ({self.F.nnz} nonzeros)"),
            ("G", f"{self.n_states} x {self.n_inputs}"),
            ("H", f"{self.n_outputs} x {self.n_states}"),
            ("lower block triangular", "yes" if self.lower_block_triangular else "no"),
        ]
        lead = self.leader
        rows = [["leader", " ".join(lead.states), " ".join(lead.inputs)]]
        for block in self._distinct:
            who = ("every follower" if len(self.members(block)) == self.n_followers
                   else self.describe_members(block))
            rows.append([who, " ".join(block.states) + " + error " + " ".join(block.error_names),
                         " ".join(block.inputs)])
        return html_section(
            html_pairs(summary, caption="leader-follower fleet (Eq 14)"),
            html_table(rows, header=["vehicle", "states", "inputs"]),
        )
