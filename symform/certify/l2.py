r"""L2 gain from the leader's speed to the formation errors, and string stability.

Each follower block of Eq 17 is driven by its source only through the coupling ``E``
(Eq 13/27), which is rank one for the paper's along-track error: ``E = b c^T`` with ``b`` the
formation-error row and ``c^T x_src`` the source's surge speed (``u_0`` for the leader: the
"E zeta_0 = u_0" input). So, with ``z' = F z + b w``:

* ``G(s) = c_e (sI - F)^{-1} b``: the source's speed ``w`` to the follower's error ``e``;
* ``H(s) = c (sI - F)^{-1} b``: the source's speed to the follower's own speed, i.e. what the
  next follower of a chain sees. Along a chain ``e_k = G H^{k-1} u_0`` and
  ``e_{k+1} = H e_k``, so ``||H||_inf <= 1`` means errors cannot grow along the chain (string
  stability); ``> 1`` means some frequency is amplified from follower to follower.

Gains are computed with the bounded-real lemma LMI (cvxpy + clarabel)::

    minimize g  s.t.  [[F^T P + P F + c^T c, P b], [b^T P, -g]] <= 0,  P >= 0,   gamma = sqrt(g)

and verified independently: ``gamma`` must bound the H-infinity norm by the Hamiltonian test
(no imaginary-axis eigenvalues of ``[[F, b b^T / gamma^2], [-c^T c, -F^T]]`` at
``gamma (1 + 1e-6)``), and must agree with the norm from Hamiltonian bisection.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np

from symform._format import fmt, fmt_quantity, format_pairs
from symform.certify._args import CertifySpecError, as_closed_loop, captured_warnings
from symform.certify._blas import small_blas
from symform.certify.lmi import solve_quietly, solver_name
from symform.fleet.closed_loop import ClosedLoopFleet

__all__ = ["hinf_norm", "brl_gain", "L2GainResult", "l2_gain", "string_stability"]


def _hamiltonian_has_imag(A, b, c, gamma: float) -> bool:
    n = A.shape[0]
    Hm = np.block([[A, (b @ b.T) / gamma**2], [-(c.T @ c), -A.T]])
    w = np.linalg.eigvals(Hm)
    scale = max(1.0, float(np.max(np.abs(w))))
    return bool(np.any(np.abs(w.real) < 1e-9 * scale)) and n > 0


def hinf_norm(A: np.ndarray, b: np.ndarray, c: np.ndarray, rel_tol: float = 1e-9) -> float:
    """H-infinity norm of ``c (sI - A)^{-1} b`` (stable ``A``) by Hamiltonian bisection."""
    A, b, c = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (A, b, c))
    b = b.reshape(A.shape[0], -1)
    c = c.reshape(-1, A.shape[0])
    if np.max(np.linalg.eigvals(A).real) >= 0:
        return float("inf")
    ev = np.linalg.eigvals(A)
    freqs = np.concatenate([[0.0], np.abs(ev.imag), np.abs(ev)])
    try:
        lo = max(np.linalg.norm(c @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, b), 2)
                 for w in freqs)
    except np.linalg.LinAlgError:  # a pole on the imaginary axis (round-off said "stable")
        return float("inf")
    if lo == 0:
        return 0.0
    hi = 2.0 * lo
    while _hamiltonian_has_imag(A, b, c, hi):
        hi *= 2.0
    while hi - lo > rel_tol * hi:
        mid = 0.5 * (lo + hi)
        if _hamiltonian_has_imag(A, b, c, mid):
            lo = mid
        else:
            hi = mid
    return float(hi)


def brl_gain(A: np.ndarray, b: np.ndarray, c: np.ndarray, solver: str = "clarabel"
             ) -> dict[str, Any]:
    """Bounded-real-lemma LMI for ``||c (sI - A)^{-1} b||_inf``, verified independently.

    Returns a dict with ``gamma`` (None if not verified), ``status``, ``verified``,
    ``hinf_hamiltonian`` (the independent norm) and ``reason``.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    b = np.asarray(b, dtype=float).reshape(n, 1)
    c = np.asarray(c, dtype=float).reshape(1, n)
    P = cp.Variable((n, n), symmetric=True)
    g = cp.Variable(nonneg=True)
    top = A.T @ P + P @ A + c.T @ c
    M = cp.bmat([[0.5 * (top + top.T), P @ b], [b.T @ P, -g * np.ones((1, 1))]])
    prob = cp.Problem(cp.Minimize(g), [P >> 0, 0.5 * (M + M.T) << 0])
    key = solver_name(solver)
    status = solve_quietly(prob, key)
    if status.startswith("solver error"):
        return {"gamma": None, "status": "solver error", "verified": False,
                "hinf_hamiltonian": hinf_norm(A, b, c), "reason": status}
    ref = hinf_norm(A, b, c)
    out: dict[str, Any] = {"status": status, "hinf_hamiltonian": ref, "solver": key}
    if status != cp.OPTIMAL or g.value is None:
        out.update(gamma=None, verified=False, reason=f"BRL LMI solver status {status}")
        return out
    gamma = float(np.sqrt(max(float(g.value), 0.0)))
    bound = gamma * (1 + 1e-6) + 1e-12
    stable = np.max(np.linalg.eigvals(A).real) < 0
    holds = stable and not _hamiltonian_has_imag(A, b, c, bound)
    agrees = abs(gamma - ref) <= 1e-4 * max(ref, 1e-12) + 1e-9
    out["gamma_lmi"] = gamma
    if holds and agrees:
        out.update(gamma=gamma, verified=True,
                   reason="BRL bound re-checked by the Hamiltonian test and bisection")
    else:
        out.update(gamma=None, verified=False,
                   reason=(f"BRL gamma {gamma:.6g} not confirmed (Hamiltonian norm {ref:.6g}, "
                           f"bound holds: {holds})"))
    return out


def _rank_one(E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``E = b c^T`` with ``b`` a unit-norm column and ``c`` carrying the scale."""
    U, s, Vt = np.linalg.svd(E)
    if s.size == 0 or s[0] == 0:
        raise CertifySpecError("a follower is not coupled to its source (E = 0); the L2 gain "
                               "from the leader's speed is zero")
    if s.size > 1 and s[1] > 1e-12 * s[0]:
        raise CertifySpecError("the L2 gain needs a rank-one coupling E (one formation error "
                               "axis, as in Eq 26); got a multi-axis coupling")
    b, c = U[:, 0], s[0] * Vt[0]
    k = int(np.argmax(np.abs(b)))
    if b[k] < 0:
        b, c = -b, -c
    return b, c


def _error_row(blocks: ClosedLoopFleet, rep: int, b: np.ndarray) -> np.ndarray:
    """Output row picking the formation error (``e_x``; else the state ``b`` drives)."""
    n = blocks.follower_blocks[rep].shape[0]
    row = np.zeros(n)
    names = blocks.follower_state_names(rep)
    if names and len(names) == n:
        errs = [k for k, s in enumerate(names) if str(s).startswith("e_")]
        if len(errs) == 1:
            row[errs[0]] = 1.0
            return row
    row[int(np.argmax(np.abs(b)))] = 1.0
    return row


@dataclass
class L2GainResult:
    """L2 gains from the leader's speed to the formation errors and the chain propagation."""

    topology: str
    n_followers: int
    error_gain: float | None
    propagation_gain: float | None
    per_follower: list[float]
    string_stable: bool | None
    verified: bool
    reason: str
    details: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "topology": self.topology,
            "n_followers": self.n_followers,
            "l2_gain_leader_speed_to_error": self.error_gain,
            "string_propagation_gain": self.propagation_gain,
            "per_follower_error_gain": list(self.per_follower),
            "string_stable": self.string_stable,
            "verified": self.verified,
            "reason": self.reason,
            "details": self.details,
        }

    def format_table(self) -> str:
        """Readable summary with units (the BRL details are in :meth:`to_dict`)."""
        rows = [
            ("L2 gain, leader speed -> formation error",
             fmt_quantity(self.error_gain, "m per m/s")),
            ("speed propagation gain ||H||_inf", fmt_quantity(self.propagation_gain, "")),
            ("string stable", "-" if self.string_stable is None else
             ("yes" if self.string_stable else "no")),
            ("verified", "yes" if self.verified else "no"),
            ("reason", self.reason),
        ]
        if self.per_follower:
            rows.append(("per-follower gains (m per m/s)",
                         ", ".join(fmt(g, 5) for g in self.per_follower)))
        return format_pairs(rows, title=f"L2 gains ({self.topology}, {self.n_followers} "
                                        "followers)")


def _cascade(F: np.ndarray, b: np.ndarray, c: np.ndarray, ce: np.ndarray, k: int):
    """State space of ``G H^{k-1}``: k followers in a chain driven by ``w``."""
    n = F.shape[0]
    A = np.zeros((n * k, n * k))
    for j in range(k):
        A[j * n:(j + 1) * n, j * n:(j + 1) * n] = F
        if j:
            A[j * n:(j + 1) * n, (j - 1) * n:j * n] = np.outer(b, c)
    B = np.zeros(n * k)
    B[:n] = b
    C = np.zeros(n * k)
    C[(k - 1) * n:] = ce
    return A, B, C


@captured_warnings
@small_blas
def l2_gain(closed_loop, *, solver: str = "clarabel", max_listed: int = 10) -> L2GainResult:
    """L2 gains from the leader's speed ``u_0`` to each follower's formation error.

    Star: every follower sees ``u_0`` directly, so its gain is the BRL gain of its block
    (identical followers share it). Chain: follower ``k`` sees ``G H^{k-1} u_0``; the gains of
    the first ``max_listed`` followers are the H-infinity norms of the cascades, and the
    propagation gain ``||H||_inf`` (BRL) decides string stability.
    """
    blocks = as_closed_loop(closed_loop)
    topo = blocks.topology
    if topo == "general":
        raise CertifySpecError("l2_gain handles star and chain topologies")
    if topo == "star":
        gains = {rep: brl_gain(blocks.follower_blocks[rep], *_bc(blocks, rep), solver)
                 for rep in (g.representative for g in blocks.groups)}
        ok = all(g["verified"] for g in gains.values())
        values = [gains[g.representative]["gamma"] for g in blocks.groups
                  for _ in range(g.count)]
        worst = max((v for v in values if v is not None), default=None) if ok else None
        return L2GainResult("star", blocks.n_followers, worst, None,
                            values[:max_listed] if ok else [], None, ok,
                            "BRL gains verified" if ok else "a BRL gain was not verified",
                            {"per_group": {str(k): v for k, v in gains.items()}})
    return string_stability(blocks, solver=solver, max_listed=max_listed)


def _bc(blocks: ClosedLoopFleet, rep: int):
    b, _ = _rank_one(blocks.couplings[rep][1])
    return b, _error_row(blocks, rep, b)


@captured_warnings
@small_blas
def string_stability(closed_loop, *, solver: str = "clarabel", max_listed: int = 10
                     ) -> L2GainResult:
    """Whether formation errors grow along a chain of identical followers.

    Uses the follower-to-follower coupling ``E = b c^T``: ``||H||_inf`` with
    ``H = c (sI - F)^{-1} b`` from the BRL LMI (verified by the Hamiltonian test);
    ``<= 1`` is string stable. Also lists ``||G H^{k-1}||_inf`` for the first followers.
    """
    blocks = as_closed_loop(closed_loop)
    n = blocks.n_followers
    F = blocks.follower_blocks[0]
    b, _ = _rank_one(blocks.couplings[0][1])
    ce = _error_row(blocks, 0, b)
    if n >= 2 and blocks.topology == "chain":
        _, c = _rank_one(blocks.couplings[1][1])
        if not np.array_equal(blocks.follower_blocks[1], F):
            raise CertifySpecError("string_stability needs identical followers")
    else:
        # A chain successor would measure this follower's speed state like it measures
        # the leader's: same coupling row padded with the error state.
        _, c0 = _rank_one(blocks.couplings[0][1])
        c = np.concatenate([c0, np.zeros(F.shape[0] - c0.size)])
    worst = float(np.max(np.linalg.eigvals(F).real))
    if not worst < 0:
        # An unstable or marginal follower block has no finite L2 gain (and -F may be
        # singular): answer honestly instead of solving.
        return L2GainResult("chain", n, None, None, [], None, False,
                            f"not verified: the follower block is not stable (max Re(lambda) "
                            f"= {fmt(worst)} 1/s), so its L2 gains are infinite", {})
    err = brl_gain(F, b, ce, solver)
    prop = brl_gain(F, b, c, solver)
    k_max = min(max(n, 1), max_listed)
    per = [hinf_norm(*_cascade(F, b, c, ce, k), rel_tol=1e-6) for k in range(1, k_max + 1)]
    verified = bool(err["verified"] and prop["verified"])
    gamma_h = prop["gamma"]
    # H(0) = 1 whenever the follower holds the source's speed, so the verdict is about the
    # peak above DC; judged on the Hamiltonian norm with a relative tolerance of 1e-6.
    stable = None if gamma_h is None else bool(prop["hinf_hamiltonian"] <= 1.0 + 1e-6)
    if verified:
        grows = "do not grow" if stable else "grow"
        reason = (f"||H||_inf = {gamma_h:.6g} (BRL, verified): errors {grows} along the chain")
    else:
        reason = f"not verified: {err['reason']}; {prop['reason']}"
    try:
        dc: float | None = float(abs(c @ np.linalg.solve(-F, b)))
    except np.linalg.LinAlgError:  # an eigenvalue at 0: no finite DC gain
        dc = None
    return L2GainResult("chain", n, err["gamma"], gamma_h, per, stable, verified, reason,
                        {"error_brl": err, "propagation_brl": prop,
                         "dc_propagation_gain": dc})
