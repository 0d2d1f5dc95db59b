"""Decentralized LQR design of a leader-follower fleet (Eq 28 ff.) and its closed loop (Eq 17).

The leader gets an LQR on ``(A_0, B_0)``; every follower an LQR on its
augmented model ``[[A, 0], [D, 0]], [[B], [0]]`` (the coupling ``E zeta_0`` is
ignored, as in the paper). Sign convention: ``mu = K zeta`` with
``K = -R^-1 B^T P``. One continuous algebraic Riccati equation (CARE) is solved
per *distinct* (vehicle, Q, R), so 100,000 identical followers cost one CARE.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping, Sequence
from functools import cached_property
from typing import Any

import numpy as np
import scipy.linalg as la

from symform._checks import check_options, describe, one_line
from symform._format import fmt, fmt_fixed, fmt_fixed_complex
from symform.errors import InputTypeError, SolverError, SpecError
from symform.fleet.assembly import Fleet
from symform.fleet.blocks import VehicleBlock
from symform.fleet.closed_loop import DENSE_MAX_STATES, ClosedLoopFleet
from symform.fleet.linalg import (
    complex_pairs,
    pbh_deficient_modes,
    rounded_matrix,
    scale_of,
    single_threaded_blas,
)

__all__ = ["design", "lqr_gain", "weight_matrix", "Design", "ClosedLoopFleet", "MAX_WEIGHT",
           "MIN_R_EIGENVALUE", "MAX_GAIN", "DENSE_MAX_STATES", "SIGN_CONVENTION"]

#: largest magnitude of a Q or R entry (beyond it the CARE overflows or loses all digits)
MAX_WEIGHT = 1e6
#: smallest eigenvalue of R (R^-1 appears in the gain)
MIN_R_EIGENVALUE = 1e-6
#: largest magnitude of an explicit gain entry
MAX_GAIN = 1e6


# --------------------------------------------------------------------------- weights
def weight_matrix(value, n: int, what: str, *, positive_definite: bool = False,
                  hint: str = "") -> np.ndarray:
    """A weight matrix from ``"identity"``, a diagonal list, a matrix or a scalar.

    Parameters
    ----------
    value : "identity", float, list of float, or list of rows
        The weight.
    n : int
        Required size.
    what : str
        How to name it in an error (``"Q for the leader"``).
    positive_definite : bool
        Require PD (R) rather than PSD (Q).
    hint : str
        Appended to a size error (how to give per-vehicle weights).

    Returns
    -------
    ndarray, shape (n, n)
        Symmetric, finite, entries within +-:data:`MAX_WEIGHT`; PSD, or PD with
        eigenvalues >= :data:`MIN_R_EIGENVALUE` when ``positive_definite``.

    Raises
    ------
    InputTypeError
        Not a string, number or array of numbers.
    SpecError
        Wrong size, not symmetric, not (semi)definite, or out of bounds (one line).
    """
    kind = "positive definite" if positive_definite else "positive semidefinite"
    if isinstance(value, str):
        if value.strip().lower() in ("identity", "i", "eye"):
            return np.eye(n)
        raise SpecError(f"{what} = {value[:40]!r}: use \"identity\", a diagonal list or a "
                        "matrix")
    if isinstance(value, (bool, np.bool_)) or value is None or isinstance(value, Mapping):
        raise InputTypeError(f"{what} = {value!r:.40}: use \"identity\", a diagonal list or a "
                             "matrix")
    if _is_complex(value):
        raise InputTypeError(f"{what} has complex entries; weights are real")
    try:
        W = np.array(value, dtype=float)
    except (TypeError, ValueError):
        ragged = isinstance(value, (list, tuple)) and any(isinstance(r, (list, tuple))
                                                          for r in value)
        problem = "has rows of different lengths" if ragged else (
            f"is not numeric ({type(value).__name__})")
        raise InputTypeError(
            f"{what} {problem}; use \"identity\", a diagonal list or a matrix (list of rows)"
        ) from None
    if W.ndim == 0:
        W = float(W) * np.eye(n)
    elif W.ndim == 1:
        if W.size != n:
            raise SpecError(f"{what} has {W.size} diagonal entries but needs {n}{hint}")
        W = np.diag(W)
    elif W.ndim != 2:
        raise SpecError(f"{what} must be a matrix (list of rows), got {W.ndim} dimensions")
    if W.shape[0] != W.shape[1]:
        raise SpecError(f"{what} is not square (shape {W.shape[0]}x{W.shape[1]}); give {n}x{n}")
    if W.shape[0] != n:
        raise SpecError(
            f"{what} is {W.shape[0]}x{W.shape[0]} but the vehicle needs {n}x{n}{hint}"
        )
    if not np.all(np.isfinite(W)):
        raise SpecError(f"{what} has NaN or infinite entries")
    biggest = float(np.max(np.abs(W))) if W.size else 0.0
    if biggest > MAX_WEIGHT:
        raise SpecError(f"{what} has an entry of magnitude {biggest:.3g}; weights must be "
                        f"within +-{MAX_WEIGHT:g} (scale Q and R together instead)")
    if not np.allclose(W, W.T, rtol=1e-10, atol=1e-12 * scale_of(W)):
        raise SpecError(f"{what} is not symmetric; give a symmetric matrix")
    W = 0.5 * (W + W.T)
    low = float(np.min(np.linalg.eigvalsh(W)))
    tol = 1e-12 * scale_of(W)
    if (positive_definite and low <= tol) or (not positive_definite and low < -tol):
        raise SpecError(
            f"{what} is not {kind} (smallest eigenvalue {low:.3g}); "
            f"give a {kind} matrix"
        )
    if positive_definite and low < MIN_R_EIGENVALUE:
        raise SpecError(f"{what} has the smallest eigenvalue {low:.3g}, below "
                        f"{MIN_R_EIGENVALUE:g}; give a better conditioned weight")
    return W


def _per_vehicle(weights, role: str):
    """Pick the weight for ``role`` ('leader' / 'follower') from a dict or a shared value."""
    if isinstance(weights, Mapping):
        unknown = sorted(set(weights) - {"leader", "follower", "followers"})
        if unknown:
            raise SpecError(
                f"unknown weight key(s) {unknown}; use 'leader' and 'follower'"
            )
        if role in weights:
            return weights[role]
        return "identity"
    return weights


# --------------------------------------------------------------------------- LQR
def lqr_gain(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, vehicle: str
             ) -> tuple[np.ndarray, np.ndarray]:
    """State-feedback LQR gain ``K = -R^-1 B^T P`` (``mu = K zeta``), Eq 28.

    Raises
    ------
    SolverError
        ``(A, B)`` not stabilizable or ``(Q^1/2, A)`` not detectable (the
        offending mode named, from the PBH rank test), or the CARE failing.
    """
    for lam, rank, n in pbh_deficient_modes(A, B):
        raise SolverError(
            f"{vehicle}: (A, B) is not stabilizable: the mode lambda = {fmt_fixed_complex(lam)} "
            f"is uncontrollable (PBH rank [A - lambda I, B] = {rank} < {n}); "
            "actuate that mode or remove it from the model"
        )
    w, V = np.linalg.eigh(Q)
    Qh = (V * np.sqrt(np.clip(w, 0.0, None))) @ V.T
    for lam, rank, n in pbh_deficient_modes(A, Qh, transpose=True):
        raise SolverError(
            f"{vehicle}: (Q^1/2, A) is not detectable: the mode lambda = {fmt_fixed_complex(lam)} "
            f"is not seen by Q (PBH rank [A - lambda I; Q^1/2] = {rank} < {n}); "
            "put weight on the states of that mode"
        )
    # scipy and numpy warn (overflow, ill-conditioning) instead of failing: the warning
    # becomes the reason of the error, never a line on stderr before it.
    with warnings.catch_warnings(record=True) as caught, np.errstate(all="warn"):
        warnings.simplefilter("always")
        try:
            P = la.solve_continuous_are(A, B, Q, R)
            K = -np.linalg.solve(R, B.T @ P)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise SolverError(f"{vehicle}: the Riccati equation (CARE) failed: "
                              f"{one_line(exc, 200)}") from None
    trouble = [w for w in caught if issubclass(w.category, (RuntimeWarning, la.LinAlgWarning))]
    if trouble or not (np.all(np.isfinite(P)) and np.all(np.isfinite(K))):
        reason = one_line(trouble[0].message, 200) if trouble else "non-finite solution"
        raise SolverError(f"{vehicle}: the Riccati equation (CARE) failed numerically "
                          f"({reason}); check that Q and R are well scaled")
    closed = np.linalg.eigvals(A + B @ K)
    if not np.all(closed.real < 0):
        raise SolverError(
            f"{vehicle}: the CARE solution is not stabilizing (max Re lambda = "
            f"{closed.real.max():.3g}); check that Q and R are well scaled"
        )
    return K, P


def _is_complex(value) -> bool:
    try:
        return bool(np.iscomplexobj(value))
    except (TypeError, ValueError):  # ragged: reported by the caller's conversion
        return False


def _gain(value, block: VehicleBlock, n_cols: int, what: str) -> np.ndarray:
    if isinstance(value, (str, bytes, bool, np.bool_, Mapping)) or _is_complex(value):
        raise InputTypeError(f"{what} must be a real matrix (list of rows), mu = K zeta; "
                             f"got {type(value).__name__}")
    try:
        K = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputTypeError(
            f"{what} is not a numeric matrix (rows of equal length); give {block.m}x{n_cols}, "
            "mu = K zeta"
        ) from None
    if K.ndim == 1 and block.m == 1:
        K = K.reshape(1, -1)
    if K.shape != (block.m, n_cols):
        raise SpecError(
            f"{what} has shape {'x'.join(map(str, K.shape))} but must be {block.m}x{n_cols} "
            f"({block.m} inputs by {n_cols} states); mu = K zeta"
        )
    if not np.all(np.isfinite(K)):
        raise SpecError(f"{what} has NaN or infinite entries")
    if K.size and float(np.max(np.abs(K))) > MAX_GAIN:
        raise SpecError(f"{what} has an entry of magnitude {float(np.max(np.abs(K))):.3g}; "
                        f"gain entries must be within +-{MAX_GAIN:g}")
    K.setflags(write=False)
    return K


# --------------------------------------------------------------------------- results
class Design:
    """Decentralized design: ``mu_0 = K_0 zeta_0``, ``mu_i = [K_i1 K_i2] [zeta_i; e_0i]``.

    Attributes
    ----------
    fleet : Fleet
    leader_gain : ndarray, shape (m_0, n_0)
    follower_gains : list of ndarray, shape (m_i, n_i + p_i)
        Shared between identical followers.
    riccati : dict
        ``{"leader": P_0, "follower": [P_i per distinct follower]}`` (None for given gains).
    care_solves : int
        How many Riccati equations were solved.
    """

    def __init__(self, fleet: Fleet, leader_gain: np.ndarray, follower_gains: list[np.ndarray],
                 *, source: Mapping[str, str], care_solves: int,
                 riccati: Mapping[str, Any] | None = None,
                 leader_speed_feedforward: bool = False):
        self.fleet = fleet
        self.leader_gain = leader_gain
        self.follower_gains = follower_gains
        self.source = dict(source)
        self.care_solves = care_solves
        self.riccati = dict(riccati or {})
        self.leader_speed_feedforward = bool(leader_speed_feedforward)

    @cached_property
    def closed_loop(self) -> ClosedLoopFleet:
        """The closed loop F_c (Eq 17); ``K_i`` acts on the outputs ``H``.

        With :attr:`leader_speed_feedforward` the coupling block from each follower's source
        also carries ``-B_i K_i[:, u] e_u^T`` in the follower's own rows: the follower feeds
        back ``u_i - u_source`` instead of ``u_i - u_trim``.
        """
        fleet = self.fleet
        L = fleet.leader
        leader = L.A + L.B @ self.leader_gain @ L.C
        leader.setflags(write=False)
        cache: dict[tuple[int, int], np.ndarray] = {}
        blocks = []
        for block, K in zip(fleet.followers, self.follower_gains):
            key = (id(block), id(K))
            M = cache.get(key)
            if M is None:
                M = block.A_aug + block.B_aug @ K @ block.C
                M.setflags(write=False)
                cache[key] = M
            blocks.append(M)
        couplings = fleet.couplings
        if self.leader_speed_feedforward:
            couplings = self._feedforward_couplings(couplings)
        first = fleet.followers[0]
        return ClosedLoopFleet(leader, blocks, couplings, leader_states=L.states,
                               follower_states=tuple(first.states) + tuple(first.error_names),
                               fleet=fleet)

    def _feedforward_couplings(self, couplings: list[tuple[int, np.ndarray]]
                               ) -> list[tuple[int, np.ndarray]]:
        """The couplings plus the source-speed feedforward ``-B_aug K[:, u] e_u^T``."""
        fleet = self.fleet
        cache: dict[tuple[int, int, int], np.ndarray] = {}
        out = []
        for (src, E), block, K in zip(couplings, fleet.followers, self.follower_gains):
            key = (id(E), id(block), id(K))
            M = cache.get(key)
            if M is None:
                source = fleet.leader if src < 0 else fleet.followers[src]
                names = tuple(source.states) + tuple(getattr(source, "error_names", ()))
                u_own, u_src = _speed_index(block.states, block.name), _speed_index(
                    names, source.name)
                M = np.array(E, dtype=float)
                M[:, u_src] -= block.B_aug @ (K @ block.C)[:, u_own]
                M.setflags(write=False)
                cache[key] = M
            out.append((src, M))
        return out

    def eigenvalues(self) -> np.ndarray:
        """Closed-loop eigenvalues of the fleet (see :meth:`ClosedLoopFleet.eigenvalues`)."""
        return self.closed_loop.eigenvalues()

    def _distinct_followers(self) -> list[tuple[np.ndarray, np.ndarray, list[int]]]:
        groups: dict[tuple[int, int], list[int]] = {}
        first = {}
        for k, (K, M) in enumerate(zip(self.follower_gains, self.closed_loop.follower_blocks)):
            key = (id(K), id(M))
            groups.setdefault(key, []).append(k)
            first.setdefault(key, (K, M))
        return [(*first[key], idx) for key, idx in groups.items()]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``leader`` / ``follower`` (``K``, ``closed_loop_eigenvalues``) and
        ``fleet_max_real_eigenvalue``; ``followers`` lists every distinct follower design
        (``count``, and ``members``, 1-based, for up to 1,000 followers)."""
        cl = self.closed_loop
        distinct = self._distinct_followers()
        followers = []
        for K, M, idx in distinct:
            entry = {
                "K": rounded_matrix(K),
                "closed_loop_eigenvalues": complex_pairs(cl.block_eigenvalues(M)),
                "count": len(idx),
            }
            if len(idx) <= 1000:
                entry["members"] = [k + 1 for k in idx]
            followers.append(entry)
        return {
            "leader": {
                "K": rounded_matrix(self.leader_gain),
                "closed_loop_eigenvalues": complex_pairs(cl.block_eigenvalues(cl.leader_block)),
                "states": list(self.fleet.leader.states),
                "inputs": list(self.fleet.leader.inputs),
                "gain_source": self.source["leader"],
            },
            "follower": {
                "K": followers[0]["K"],
                "closed_loop_eigenvalues": followers[0]["closed_loop_eigenvalues"],
                "states": list(self.fleet.followers[0].states)
                + list(self.fleet.followers[0].error_names),
                "inputs": list(self.fleet.followers[0].inputs),
                "gain_source": self.source["follower"],
            },
            "followers": followers,
            # the full float: a +1e-12 must not round to 0 (its sign is the verdict)
            "fleet_max_real_eigenvalue": float(cl.max_real_eigenvalue()) + 0.0,
            "stable": cl.is_stable(),
            "n_followers": self.fleet.n_followers,
            "measure_distance": self.fleet.measure_distance,
            "topology": self.fleet.topology,
            "care_solves": self.care_solves,
            # only when on, so that the paper's design JSON is unchanged
            **({"leader_speed_feedforward": True} if self.leader_speed_feedforward else {}),
        }

    def format_table(self) -> str:
        """Readable gains (input-name rows, state-name columns), the closed-loop eigenvalues
        and the sign convention (symform ``mu = K zeta``; python-control ``u = -K x``)."""
        cl = self.closed_loop
        lead = self.fleet.leader
        lines = [
            f"decentralized design (Eq 28 ff.), mu = K zeta: 1 leader + "
            f"{self.fleet.n_followers} follower{'s' if self.fleet.n_followers != 1 else ''}, "
            f"{self.care_solves} CARE solve(s)",
        ]
        lines += _gain_lines(f"leader K_0 ({self.source['leader']})", self.leader_gain,
                             lead.inputs, lead.states, computed=self.source["leader"] == "lqr")
        lines.append("  closed-loop eigenvalues (1/s): " + ", ".join(
            fmt_fixed_complex(z) for z in cl.block_eigenvalues(cl.leader_block)))
        for K, M, idx in self._distinct_followers()[:5]:
            block = self.fleet.followers[idx[0]]
            lines += _gain_lines(f"{self._who(idx)}: K = [K_i1 K_i2] ({self.source['follower']})",
                                 K, block.inputs, block.states + block.error_names,
                                 computed=self.source["follower"] == "lqr")
            lines.append("  closed-loop eigenvalues (1/s): "
                         + ", ".join(fmt_fixed_complex(z) for z in cl.block_eigenvalues(M)))
        if self.leader_speed_feedforward:
            lines.append("followers feed back u_i - u_source (leader-speed feedforward in F_c)")
        mx = cl.max_real_eigenvalue()
        verdict = "stable" if mx < 0 else "NOT asymptotically stable"
        lines.append(f"fleet max Re(lambda) = {fmt_fixed(mx)} 1/s ({verdict})")
        lines.append(f"sign convention: {SIGN_CONVENTION}")
        return "\n".join(lines)

    def _who(self, idx: Sequence[int]) -> str:
        if len(idx) == self.fleet.n_followers:
            return "every follower"
        return (f"follower{'s' if len(idx) > 1 else ''} {', '.join(str(k + 1) for k in idx[:8])}"
                + (" ..." if len(idx) > 8 else ""))

    # ------------------------------------------------------------------ interop
    def control_gains(self) -> dict[str, Any]:
        """The gains in python-control's and MATLAB's convention ``u = -K x``.

        symform's law is ``mu = K zeta`` (Eq 28, ``K = -R^-1 B^T P``); ``control.lqr``
        returns ``K_ctrl = R^-1 B^T P`` for ``u = -K_ctrl x``, so ``K_ctrl = -K``. The
        follower's ``x`` is its augmented state ``[zeta_i; e_i]`` (``block.A_aug``,
        ``block.B_aug``), measured through ``block.C``.

        Returns
        -------
        dict
            ``leader`` and ``follower`` (the first distinct follower): ``{"K": K_ctrl,
            "states": [...], "inputs": [...]}``; ``followers``: one such entry per distinct
            follower design with ``members`` (0-based follower indices); ``convention``.
        """
        lead = self.fleet.leader

        def entry(K: np.ndarray, states, inputs) -> dict[str, Any]:
            return {"K": -np.asarray(K, dtype=float) + 0.0, "states": list(states),
                    "inputs": list(inputs)}

        followers = []
        for K, _, idx in self._distinct_followers():
            block = self.fleet.followers[idx[0]]
            followers.append({**entry(K, block.states + block.error_names, block.inputs),
                              "members": list(idx)})
        return {
            "leader": entry(self.leader_gain, lead.states, lead.inputs),
            "follower": {k: v for k, v in followers[0].items() if k != "members"},
            "followers": followers,
            "convention": SIGN_CONVENTION,
        }

    def to_control(self):
        """The closed loop ``zeta_dot = F_c zeta`` as a python-control ``StateSpace`` with
        named states (see :meth:`ClosedLoopFleet.to_control`)."""
        return self.closed_loop.to_control()

    # ------------------------------------------------------------------ save and load
    @classmethod
    def from_dict(cls, data: Mapping[str, Any], fleet: Fleet) -> Design:
        """Rebuild a design from :meth:`to_dict` output and the fleet it was made for.

        Parameters
        ----------
        data : dict
            The output of :meth:`to_dict` (or the CLI's ``design --json``).
        fleet : Fleet
            The same fleet (e.g. rebuilt from the spec); its sizes, names, topology and
            number of followers must match ``data``.

        Returns
        -------
        Design
            With the gains of ``data`` (12 significant digits, as saved) and no Riccati
            solutions.

        Raises
        ------
        InputTypeError
            ``data`` is not a dict or ``fleet`` not a :class:`Fleet`.
        SpecError
            ``data`` lacks a key, or does not fit ``fleet``.
        """
        if not isinstance(data, Mapping):
            raise InputTypeError(f"Design.from_dict needs the dict of Design.to_dict(), got "
                                 f"{type(data).__name__}")
        if not isinstance(fleet, Fleet):
            raise InputTypeError(f"Design.from_dict needs the Fleet the design was made for, "
                                 f"got {type(fleet).__name__}")
        missing = [k for k in ("leader", "followers", "n_followers") if k not in data]
        if missing or not isinstance(data["leader"], Mapping) or "K" not in data["leader"]:
            raise SpecError(f"design dict lacks {', '.join(missing) or 'leader.K'}; pass the "
                            "output of Design.to_dict()")
        lead = fleet.leader
        for key, have in (("n_followers", fleet.n_followers), ("topology", fleet.topology),
                          ("measure_distance", fleet.measure_distance)):
            if key in data and data[key] != have:
                raise SpecError(f"the design has {key} = {data[key]!r} but the fleet has "
                                f"{have!r}; pass the fleet the design was made for")
        for key, have in (("states", lead.states), ("inputs", lead.inputs)):
            saved = data["leader"].get(key)
            if saved is not None and list(saved) != list(have):
                raise SpecError(f"the design's leader {key} {list(saved)} differ from the "
                                f"fleet's {list(have)}; pass the fleet the design was made for")
        K0 = _gain(data["leader"]["K"], lead, lead.n, "the saved leader K")
        entries = data["followers"]
        if not isinstance(entries, (list, tuple)) or not entries:
            raise SpecError("design dict: 'followers' must list the follower designs")
        gains: list[np.ndarray | None] = [None] * fleet.n_followers
        for entry in entries:
            if not isinstance(entry, Mapping) or "K" not in entry:
                raise SpecError("design dict: each 'followers' entry needs a 'K'")
            members = entry.get("members")
            if members is None:
                if len(entries) != 1:
                    raise SpecError("design dict: the follower designs have no 'members' "
                                    "(more than 1,000 followers); cannot assign the gains")
                members = range(1, fleet.n_followers + 1)
            idx = [int(k) - 1 for k in members]
            if any(not 0 <= k < fleet.n_followers for k in idx):
                raise SpecError(f"design dict: follower members {list(members)[:5]} outside "
                                f"1..{fleet.n_followers}")
            block = fleet.followers[idx[0]]
            K = _gain(entry["K"], block, block.size, f"the saved gain of follower {idx[0] + 1}")
            for k in idx:
                if fleet.followers[k].key != block.key:
                    raise SpecError(f"design dict: followers {idx[0] + 1} and {k + 1} share a "
                                    "gain but are different vehicles in this fleet")
                gains[k] = K
        unset = [k + 1 for k, g in enumerate(gains) if g is None]
        if unset:
            raise SpecError(f"design dict has no gain for follower(s) {unset[:8]}")
        source = {"leader": str(data["leader"].get("gain_source", "given")),
                  "follower": str((data.get("follower") or {}).get("gain_source", "given"))}
        return cls(fleet, K0, gains, source=source,
                   care_solves=int(data.get("care_solves", 0)),
                   leader_speed_feedforward=bool(data.get("leader_speed_feedforward", False)))

    @classmethod
    def from_json(cls, text: str | os.PathLike, fleet: Fleet) -> Design:
        """:meth:`from_dict` of JSON text, or of a JSON file when ``text`` is a path."""
        return cls.from_dict(_load_json(text, "design"), fleet)

    def to_json(self) -> str:
        """:meth:`to_dict` as deterministic JSON text."""
        from symform._jsonutil import dumps

        return dumps(self.to_dict())

    # ------------------------------------------------------------------ Jupyter
    def __repr__(self) -> str:
        n = self.fleet.n_followers
        mx = self.closed_loop.max_real_eigenvalue()
        verdict = "stable" if mx < 0 else "NOT asymptotically stable"
        return (f"<Design {n} follower{'s' if n != 1 else ''}, max Re(lambda) = "
                f"{fmt(mx, 3)} 1/s, {verdict}>")

    def _repr_html_(self) -> str:
        """Jupyter: the gains as labelled tables, eigenvalues and the sign convention."""
        from symform._html import html_pairs, html_section, html_table

        cl = self.closed_loop
        lead = self.fleet.leader

        def gain(title: str, K: np.ndarray, rows, cols, M: np.ndarray, source: str) -> str:
            ev = ", ".join(fmt_fixed_complex(z) for z in cl.block_eigenvalues(M))
            tiny = GAIN_PRECISION * float(np.max(np.abs(K))) if source == "lqr" and K.size \
                else 0.0
            cells = [[fmt(v, zero_below=tiny) for v in row] for row in K]
            return html_table(cells, header=["", *cols], row_labels=list(rows),
                              caption=f"{title}; closed-loop eigenvalues (1/s): {ev}")

        parts = [gain(f"leader K_0 ({self.source['leader']})", self.leader_gain, lead.inputs,
                      lead.states, cl.leader_block, self.source["leader"])]
        for K, M, idx in self._distinct_followers()[:5]:
            block = self.fleet.followers[idx[0]]
            parts.append(gain(f"{self._who(idx)}: K = [K_i1 K_i2]", K, block.inputs,
                              block.states + block.error_names, M, self.source["follower"]))
        mx = cl.max_real_eigenvalue()
        parts.insert(0, html_pairs([
            ("followers", str(self.fleet.n_followers)),
            ("fleet max Re(lambda)", f"{fmt_fixed(mx)} 1/s"),
            ("stable", "yes" if mx < 0 else "no"),
            ("sign convention", SIGN_CONVENTION),
        ], caption="decentralized design (Eq 28 ff.)"))
        return html_section(*parts)


#: Relative size below which an LQR gain entry is the CARE's round-off (printed as 0).
GAIN_PRECISION = 1e-12

#: How symform's gains relate to python-control's and MATLAB's (``Design.control_gains``).
SIGN_CONVENTION = ("symform: mu = K zeta (the paper's Eq 28); python-control/MATLAB: "
                   "u = -K x with K_ctrl = -K")


def _gain_lines(title: str, K: np.ndarray, rows: Sequence[str], cols: Sequence[str], *,
                computed: bool) -> list[str]:
    """``title`` and the state-name column headings, then one line per input.

    A ``computed`` (LQR) gain's entries below ``1e-12 max|K|`` are the CARE's round-off and
    print as 0; a given gain prints every nonzero entry (a tiny gain is never shown as 0).
    """
    zero_below = GAIN_PRECISION * float(np.max(np.abs(K))) if computed and K.size else 0.0
    cells = [[_cell(v, zero_below) for v in row] for row in np.atleast_2d(K)]
    width = max([len(c) for c in cols] + [len(c) for r in cells for c in r] + [1])
    label = max([len(r) + 2 for r in rows] + [len(title) if len(title) <= 24 else 0])
    head = "  ".join(f"{c:>{width}}" for c in cols)
    out = ([f"{title:<{label}}  {head}"] if len(title) <= 24
           else [title, f"{'':<{label}}  {head}"])
    out += [f"{'  ' + r:<{label}}  " + "  ".join(f"{c:>{width}}" for c in row)
            for r, row in zip(rows, cells)]
    return out


def _load_json(text, what: str) -> Any:
    """JSON text, or the JSON file at a path, as Python objects (one-line errors)."""
    import json

    from symform._files import read_text_file

    if isinstance(text, os.PathLike):
        text = read_text_file(text, what=f"{what} JSON file", error=SpecError)
    elif not isinstance(text, str):
        raise InputTypeError(f"from_json needs JSON text or a path, got {type(text).__name__}")
    try:
        return json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise SpecError(f"{what} JSON is not valid: {one_line(exc, 120)}") from None


def _speed_index(states: Sequence[str], who: str) -> int:
    try:
        return list(states).index("u")
    except ValueError:
        raise SpecError(f"leader_speed_feedforward needs the surge speed state 'u', but {who} "
                        f"has the states {list(states)}; turn the feedforward off") from None


def _cell(v: float, zero_below: float = 0.0) -> str:
    # Zeros print as 0.0000 (not -0.0000); a tiny nonzero gain in %e, never as 0 (unless it
    # is below the precision it was computed to).
    if v == 0 or abs(v) < zero_below:
        return "0.0000"
    return f"{v:.3e}" if abs(v) < 5e-5 else f"{v:.4f}"


# --------------------------------------------------------------------------- design
def design(
    fleet: Fleet,
    Q: Any = "identity",
    R: Any = "identity",
    *,
    leader_gain: Any = None,
    follower_gain: Any = None,
    leader_speed_feedforward: bool = False,
    **options: Any,
) -> Design:
    """Decentralized LQR design of every vehicle (Eq 28 ff.).

    Parameters
    ----------
    fleet : Fleet
        From :meth:`Fleet.leader_follower`.
    Q, R : "identity", diagonal list, matrix, or dict
        Weights per vehicle. A single value is used for every vehicle (its size
        must fit each); a dict ``{"leader": ..., "follower": ...}`` gives the
        leader's and the followers' weights separately (``"followers"``: a list,
        one per follower). The follower's Q weights ``[zeta_i; e_0i]``.
    leader_gain, follower_gain : matrix, optional
        Explicit gains (``mu = K zeta``) instead of the LQR for that vehicle;
        ``follower_gain`` has shape ``(m_i, n_i + p_i)`` and is used for every follower.
    leader_speed_feedforward : bool
        Off (default): the paper's law, each follower feeds back its speed deviation from
        trim. On: follower ``i`` also feeds back its source's surge-speed deviation with the
        opposite sign of its own speed gain, ``mu_i = K_i [zeta_i; e_i] - K_i[:, u] du_src``
        (its speed error is ``u_i - u_src``). This is part of the designed closed loop: the
        coupling block of F_c from the source gains ``-B_i K_i[:, u] e_u^T``, which the
        certificates and the L2 gain see; the eigenvalues do not change (off-diagonal only).

    Returns
    -------
    Design

    Raises
    ------
    InputTypeError
        ``fleet`` is not a :class:`Fleet`, a weight or gain has the wrong type,
        ``leader_speed_feedforward`` is not a bool, or an unknown option was given.
    SpecError
        A weight or gain of the wrong size, not symmetric (semi)definite or out of
        bounds (:data:`MAX_WEIGHT`, :data:`MIN_R_EIGENVALUE`, :data:`MAX_GAIN`).
    SolverError
        A vehicle is not stabilizable or detectable, or its CARE fails.
    """
    check_options(options, (), "design()")
    if not isinstance(fleet, Fleet):
        raise InputTypeError(f"design() needs a Fleet, got {type(fleet).__name__}")
    if not isinstance(leader_speed_feedforward, (bool, np.bool_)):
        raise InputTypeError(f"leader_speed_feedforward must be true or false, got "
                             f"{describe(leader_speed_feedforward)}")
    with single_threaded_blas():
        out = _design(fleet, Q, R, leader_gain, follower_gain)
    if leader_speed_feedforward:
        out.leader_speed_feedforward = True
        # fail now (not on first use of closed_loop) when a vehicle has no surge speed
        out.closed_loop  # noqa: B018
    return out


def _design(fleet: Fleet, Q, R, leader_gain, follower_gain) -> Design:
    lead = fleet.leader
    care = 0
    riccati: dict[str, Any] = {}
    if leader_gain is not None:
        K0 = _gain(leader_gain, lead, lead.n, "leader_gain")
        P0 = None
    else:
        Q0 = weight_matrix(_per_vehicle(Q, "leader"), lead.n, "Q for the leader",
                           hint=_hint(Q))
        R0 = weight_matrix(_per_vehicle(R, "leader"), lead.m, "R for the leader", hint=_hint(R),
                           positive_definite=True)
        K0, P0 = lqr_gain(lead.A, lead.B, Q0, R0, "leader")
        care += 1
        K0.setflags(write=False)
    riccati["leader"] = P0

    followers_Q = _follower_weights(Q, fleet.n_followers, "Q")
    followers_R = _follower_weights(R, fleet.n_followers, "R")
    cache: dict[tuple, np.ndarray] = {}
    gains: list[np.ndarray] = []
    ps: list[np.ndarray] = []
    given = None
    for k, block in enumerate(fleet.followers):
        if follower_gain is not None:
            if given is None or given[0] is not block:
                given = (block, _gain(follower_gain, block, block.size, "follower_gain"))
            gains.append(given[1])
            continue
        q, r = followers_Q[k], followers_R[k]
        key = (id(block), id(q), id(r))
        K = cache.get(key)
        if K is None:
            name = "follower" if fleet.n_followers == len(fleet.members(block)) else block.name
            who = "the follower" if name == "follower" else name
            Qi = weight_matrix(q, block.size, f"Q for {who}", hint=_hint(Q))
            Ri = weight_matrix(r, block.m, f"R for {who}", positive_definite=True, hint=_hint(R))
            K, P = lqr_gain(block.A_aug, block.B_aug, Qi, Ri, name)
            care += 1
            K.setflags(write=False)
            cache[key] = K
            ps.append(P)
        gains.append(K)
    riccati["follower"] = ps or None
    source = {
        "leader": "given" if leader_gain is not None else "lqr",
        "follower": "given" if follower_gain is not None else "lqr",
    }
    return Design(fleet, K0, gains, source=source, care_solves=care, riccati=riccati)


def _hint(weights) -> str:
    if isinstance(weights, Mapping):
        return ""
    return ("; one weight is shared by every vehicle, give {leader = ..., follower = ...} "
            "for vehicles of different sizes")


def _follower_weights(W, n: int, name: str) -> list:
    """One weight object per follower (the same object when shared, so it is cached)."""
    if isinstance(W, Mapping):
        if "followers" in W:
            per = W["followers"]
            if not isinstance(per, (list, tuple)) or len(per) != n:
                raise SpecError(
                    f"{name}['followers'] must list one weight per follower ({n})"
                )
            return list(per)
        shared = W.get("follower", "identity")
    else:
        shared = W
    return [shared] * n

