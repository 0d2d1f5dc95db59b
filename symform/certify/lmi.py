"""The Lyapunov LMIs solved with cvxpy (clarabel by default, SCS on request).

For a set of closed-loop matrices ``F_k`` (one for a nominal certificate, several for a
common Lyapunov function over an operating envelope) and a decay rate ``alpha``::

    minimize   trace(P)
    subject to P >= I,   F_k^T P + P F_k + 2 alpha P <= -I   for every k.

The LMI is homogeneous in ``P``, so the normalisation ``P >= I`` / ``<= -I`` loses nothing
(any strict solution can be scaled into it) and makes the problem well-posed; minimising
the trace keeps ``P`` bounded and as well-conditioned as the constraints allow. ``alpha``
is a cvxpy ``Parameter`` so the bisection compiles the problem once and re-solves it.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from symform.certify._args import CertifySpecError, check_name, one_line

__all__ = ["SOLVERS", "LyapunovLMI", "LMIResult", "solver_name", "solve_quietly"]

SOLVERS = {"clarabel": cp.CLARABEL, "scs": cp.SCS}

#: Iteration cap of one SCS solve (every LMI of symform.certify): SCS is a first-order
#: method, and near the feasibility boundary it crawls (200,000 iterations, 16 s per solve
#: for the paper's 17 states); a level it cannot settle within the cap is not certified.
SCS_MAX_ITERS = 20_000

#: statuses accepted as a solution (``optimal_inaccurate`` is not: it is reported).
OPTIMAL = {cp.OPTIMAL}


def solve_quietly(problem: cp.Problem, solver: str, **options) -> str:
    """Solve and return the status; no warning reaches stderr.

    Any status but ``optimal`` is reported as not certified, so cvxpy's "may be inaccurate"
    warning adds nothing; other warnings are folded into the status (``"<status> (warning:
    ...)"``). An exception inside cvxpy or the solver becomes the status ``"solver error:
    <message>"`` (never a certificate).
    """
    key = SOLVERS[solver_name(solver)]
    if key == cp.SCS:
        options.setdefault("max_iters", SCS_MAX_ITERS)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            problem.solve(solver=key, **options)
        except (KeyboardInterrupt, SystemExit):
            raise
        except Exception as exc:  # noqa: BLE001 - any solver failure is "not certified"
            return f"solver error: {type(exc).__name__}: {one_line(exc)}"
    status = str(problem.status)
    notes = list(dict.fromkeys(one_line(w.message) for w in caught
                               if "Solution may be inaccurate" not in str(w.message)))
    if notes and status not in OPTIMAL:
        status = f"{status} (warning: {'; '.join(notes)})"
    return status


def solver_name(solver: str) -> str:
    """Validate a solver name (``"clarabel"`` or ``"scs"``)."""
    return check_name(solver, "LMI solver", tuple(SOLVERS))


@dataclass
class LMIResult:
    """Solver status and the Lyapunov matrix it returned (None unless optimal)."""

    status: str
    P: np.ndarray | None
    solve_time: float


class LyapunovLMI:
    """``P >= I, F_k^T P + P F_k + 2 alpha P <= -I`` for all ``k``; compiled once.

    Parameters
    ----------
    matrices : sequence of (n, n) arrays
        The closed-loop matrices ``F_k`` sharing one Lyapunov matrix.
    solver : {"clarabel", "scs"}
    """

    def __init__(self, matrices: Sequence[np.ndarray], solver: str = "clarabel") -> None:
        mats = [np.asarray(F, dtype=float) for F in matrices]
        if not mats:
            raise CertifySpecError("no closed-loop matrices to certify; pass at least one")
        n = mats[0].shape[0]
        if any(F.shape != (n, n) for F in mats):
            raise CertifySpecError("all matrices of a common Lyapunov LMI must have one shape")
        self.n = n
        self.solver = solver_name(solver)
        self.alpha = cp.Parameter(nonneg=False, value=0.0)
        self.P = cp.Variable((n, n), symmetric=True)
        eye = np.eye(n)
        cons = [self.P >> eye]
        for F in mats:
            R = F.T @ self.P + self.P @ F + 2 * self.alpha * self.P
            cons.append(0.5 * (R + R.T) << -eye)
        self.problem = cp.Problem(cp.Minimize(cp.trace(self.P)), cons)

    def solve(self, alpha: float) -> LMIResult:
        """Solve at decay rate ``alpha``; ``P`` is returned only for status ``optimal``."""
        self.alpha.value = float(alpha)
        opts = {"eps_abs": 1e-7, "eps_rel": 1e-7} if self.solver == "scs" else {}
        status = solve_quietly(self.problem, self.solver, **opts)
        if status.startswith("solver error"):
            return LMIResult(status, None, 0.0)
        stats = self.problem.solver_stats
        t = float(stats.solve_time) if stats is not None and stats.solve_time else 0.0
        if status in OPTIMAL and self.P.value is not None:
            P = np.asarray(self.P.value, dtype=float)
            if np.all(np.isfinite(P)):
                return LMIResult(status, 0.5 * (P + P.T), t)
            status = "optimal but P has non-finite entries"
        return LMIResult(status, None, t)
