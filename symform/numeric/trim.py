"""Trim (equilibrium) points of a numeric model: ``f(x, u) = x_dot_desired``.

Which derivative is constrained follows the state-naming convention of
``docs/architecture.md``:

=====================  ===========================================================
state                  trim condition on its derivative
=====================  ===========================================================
``u v w p q r``        0 (steady body velocities; the paper's Eq 1 at rest)
``phi theta``          0 (constant attitude)
``psi``, ``theta_p``   ``yaw_rate`` (straight run: 0; steady turn: the turn rate)
``z`` (down)           ``V sin(dive_angle)``, ``V = sqrt(u^2 + v^2 + w^2)``; a
                       positive ``dive_angle`` is a descending (diving) path;
                       free with ``dive_angle=None`` (see below)
``d_perp``             0 on a straight run (on the path); free in a turn
``x y e_x e_y e_z``    free: position-like states are ignored (held at 0 or fixed)
any other state        0
=====================  ===========================================================

``speed`` is the **surge velocity** ``u`` (body x-axis), the paper's operating
condition ``x_o = [1.5 0 0 0]`` (Sec IV); the state ``u`` is fixed to it. A state
or input named in ``**fixed`` is held at the given value. The unknowns are the
remaining states and inputs that the constrained derivatives depend on (e.g.
``psi`` is not, so it stays 0). A square system is solved by CasADi's Newton
``rootfinder``; when that fails, leaves an input bound, or the system is not square,
IPOPT (``nlpsol``) minimises the squared residual with the input bounds as simple
bounds. A result with a remaining residual above the tolerance raises
:class:`~symform.errors.TrimError` naming the active bounds and the largest residual.

``dive_angle=None`` asks for a *straight* (steady, not necessarily level) trim: the
flight-path angle is chosen by the solver. The level trim is returned when it exists
within the bounds; otherwise the steady climb or dive closest to level, i.e. the
solution of ``f = x_dot_desired`` (without the ``z`` condition) that minimises
``sin^2(gamma) = (z_dot / V)^2``, solved by IPOPT with the equations as equality
constraints and polished by Newton with the inputs it leaves at a bound held there.
With one more name fixed (e.g. ``stern_plane=0``) the system is square and Newton
gives the flight path that setting produces. ``Trim.dive_angle`` is then the angle
found, ``asin(z_dot / V)``. This is what a positively buoyant vehicle needs below the
speed at which its fins can hold depth (remus100 below about 1.17 m/s).
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import math
import os
import re
import sys
import tempfile
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np

from symform._checks import as_real, as_real_array, describe
from symform._format import fmt, fmt_quantity
from symform.errors import GimbalLockError, InputTypeError, SpecError, TrimError
from symform.numeric.units import PITCH_STATES, input_unit, quantity
from symform.symbolic.kinematics import GIMBAL_LOCK_TOLERANCE as _SYMBOLIC_TOLERANCE

__all__ = ["Trim", "TrimBatch", "TrimSolver", "GIMBAL_LOCK_TOLERANCE", "check_gimbal_lock",
           "captured_c_output", "TRIM_OPTIONS", "TRIM_RANGES", "MAX_SPEED", "MAX_YAW_RATE",
           "MAX_ANGLE", "MAX_VALUE"]

#: The advice of a failed level trim whose residual is in the vertical plane, in Python
#: and on the command line (:meth:`symform.errors.TrimError.cli_message`).
_DIVE_HINT = ", or let the solver choose a steady climb/dive with dive_angle=None"
_DIVE_HINT_CLI = ", or let the solver choose a steady climb/dive with --dive-angle free"
#: |cos(theta)| below this is gimbal lock (J2 of Eq 4 singular); the symbolic layer's value.
GIMBAL_LOCK_TOLERANCE = _SYMBOLIC_TOLERANCE
_THETA_LIMIT = math.radians(89.0)
_VELOCITIES = ("u", "v", "w", "p", "q", "r")
_ANGLES = ("phi", "theta", "psi", "theta_p")

#: Largest |speed| (surge velocity, m/s) and |u|, |v|, |w| a trim accepts.
MAX_SPEED = 100.0
#: Largest |yaw_rate| (rad/s): one full turn per second.
MAX_YAW_RATE = 2 * math.pi
#: Largest |angle| (rad) of a fixed attitude or heading state.
MAX_ANGLE = 2 * math.pi
#: Largest |value| of any other fixed state or input.
MAX_VALUE = 1e6
#: Keyword options of ``NumericModel.trim`` besides the state/input names.
TRIM_OPTIONS = ("speed", "yaw_rate", "dive_angle", "guess", "tol")
#: The documented ranges, for messages and the CLI.
TRIM_RANGES = {
    "speed": f"[-{MAX_SPEED:g}, {MAX_SPEED:g}] m/s",
    "yaw_rate": f"[-2 pi, 2 pi] rad/s ({MAX_YAW_RATE:.4g})",
    "dive_angle": "(-pi/2, pi/2) rad, or None",
    "tol": "(0, 1]",
    "angles (phi, theta, psi, theta_p)": "[-2 pi, 2 pi] rad",
    "other fixed values": f"|value| <= {MAX_VALUE:g}",
}
_CAPTURE_LOCK = threading.Lock()


@contextlib.contextmanager
def captured_c_output(sink: list[str]):
    """Send what CasADi prints during the block into ``sink``.

    CasADi and IPOPT write their warnings (``NaN detected``, ``Failed to calculate
    multipliers``) either through Python's ``sys.stdout``/``sys.stderr`` (CasADi's
    Python logger) or straight to the C-level file descriptors 1 and 2 (IPOPT, C
    code); both are redirected, and a failed trim reports what was said in its
    :class:`TrimError` instead. Without usable file descriptors only the Python
    streams are captured.
    """
    with _CAPTURE_LOCK:
        python_out, python_err = io.StringIO(), io.StringIO()
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (AttributeError, OSError, ValueError):
                pass
        try:
            saved = [os.dup(1), os.dup(2)]
        except OSError:
            saved = None
        with tempfile.TemporaryFile() as tmp, contextlib.redirect_stdout(python_out), \
                contextlib.redirect_stderr(python_err):
            try:
                if saved is not None:
                    os.dup2(tmp.fileno(), 1)
                    os.dup2(tmp.fileno(), 2)
                yield
            finally:
                if saved is not None:
                    _flush_c_streams()
                    os.dup2(saved[0], 1)
                    os.dup2(saved[1], 2)
                    os.close(saved[0])
                    os.close(saved[1])
                tmp.seek(0)
                sink.append(tmp.read(64 * 1024).decode("utf-8", errors="replace"))
                sink.append(python_out.getvalue()[: 64 * 1024])
                sink.append(python_err.getvalue()[: 64 * 1024])


def _flush_c_streams() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError, TypeError):
        pass


def _bound_texts(bounds: list[dict]) -> list[str]:
    """``['thrust at its upper bound 20 N', ...]`` from the structured active bounds."""
    return [f"{b['name']} at its {b['side']} bound {quantity(b['value'], b['unit'])}"
            for b in bounds]


def _casadi_reason(output: list[str]) -> str:
    """A short clause for a TrimError from what CasADi printed, or ''."""
    text = " ".join(output)
    messages = [m for m in re.findall(r'WARNING\("(.*?)"\)', text)
                if not m.startswith("Failed to calculate multipliers")]  # follows any failure
    if any("NaN detected" in m or "Inf detected" in m for m in messages):
        return ("; the model's equations or their derivatives are NaN or inf at this condition "
                "(CasADi reported NaN/inf, e.g. from a speed of 0 or an extreme value)")
    if messages:
        first = messages[0] if len(messages[0]) <= 100 else messages[0][:97] + "..."
        return f"; CasADi: {first}"
    return ""
_FREE = ("x", "y", "e_x", "e_y", "e_z")


def check_gimbal_lock(states: Sequence[str], X: np.ndarray, what: str = "point") -> None:
    """Raise :class:`GimbalLockError` if pitch ``theta`` is near +-90 deg in any row of ``X``.

    Parameters
    ----------
    states : sequence of str
        State names; only a state named ``theta`` (pitch) is checked.
    X : numpy.ndarray, shape (nx,) or (N, nx)
    what : str
        Word used in the message (``"point"``, ``"batch"``).
    """
    if "theta" not in states:
        return
    X = np.atleast_2d(X)
    theta = X[:, list(states).index("theta")]
    bad = np.flatnonzero(np.abs(np.cos(theta)) < GIMBAL_LOCK_TOLERANCE)
    if bad.size:
        i = int(bad[0])
        where = f" at index {i} of the {what}" if X.shape[0] > 1 or what == "batch" else ""
        raise GimbalLockError(
            f"gimbal lock{where}: pitch theta = {math.degrees(theta[i]):.6g} deg is at +-90 deg "
            f"where the Euler-angle rates of Eq 4 are undefined ({bad.size} such point(s)); "
            "use operating points with |theta| < 90 deg"
        )


def row_marker(nx: int, nu: int) -> int:
    """Bits of the float64 that ends a :class:`Trim`'s private row of ``nx`` + ``nu`` values.

    A quiet NaN whose payload holds a tag, ``nx`` and ``nu``: no finite state or input
    has these bits, which is what lets a list of rows be checked as a whole
    (:func:`symform.numeric.batch.batch_points`).
    """
    return 0x7FF8_0000_0000_0000 | (0x53F << 40) | (nx << 20) | nu


@dataclass(frozen=True)
class Trim:
    """A trim point ``(x, u)`` with ``f(x, u)`` equal to the desired derivatives.

    Attributes
    ----------
    x : numpy.ndarray
        Full state vector (order of ``states``).
    u : numpy.ndarray
        Input vector (order of ``inputs``).
    residual : float
        Largest absolute error of the constrained derivatives at ``(x, u)``.
    x_dot : numpy.ndarray
        ``f(x, u)`` (position-like entries such as ``x_dot`` are not constrained).
    speed, yaw_rate, dive_angle : float
        The condition (speed = surge velocity ``u`` in m/s, rad/s, rad); with
        ``dive_angle=None`` requested, ``dive_angle`` is the flight-path angle found.
    dive_angle_free : bool
        Whether the flight-path angle was left to the solver (``dive_angle=None``).
    free, fixed : list of str, dict
        Names solved for, and names held at given values.
    equations : list of str
        States whose derivative was constrained.
    solver : str
        ``"newton"``, ``"ipopt"`` or ``"none"`` (nothing to solve).
    active_bounds : list of str
        Inputs at a bound at the solution.
    tol : float
        The residual tolerance the trim was solved to; :meth:`format_table` prints
        values smaller than it as 0 (0: print every digit).
    """

    model: str
    states: list[str]
    inputs: list[str]
    x: np.ndarray
    u: np.ndarray
    x_dot: np.ndarray
    residual: float
    speed: float
    yaw_rate: float
    dive_angle: float
    free: list[str]
    fixed: dict[str, float]
    equations: list[str]
    solver: str
    iterations: int = 0
    active_bounds: list[str] = field(default_factory=list)
    dive_angle_free: bool = False
    tol: float = 0.0
    # The private row (see __post_init__) is a slot, not a field: read straight from the
    # object, without the instance dictionary (one memory access less per Trim when a
    # list of 10,000 is stacked). Unset when x, u are not float64 vectors.
    __slots__ = ("_row", "__dict__", "__weakref__")

    def __post_init__(self) -> None:
        # ``x`` and ``u`` become views of one private float64 row ``[x, u, marker]`` (a
        # bytearray: joining many is cheaper than joining arrays) so that a list of Trims
        # stacks into (X, U) in one pass (``NumericModel.linearize_batch``); writes
        # through ``x`` or ``u`` stay visible in the row. Other inputs are left as given.
        x, u = self.x, self.u
        if (type(x) is np.ndarray and type(u) is np.ndarray and x.ndim == 1 and u.ndim == 1
                and x.dtype == np.float64 and u.dtype == np.float64
                and max(x.size, u.size) < 1 << 20):
            row = bytearray(x.tobytes() + u.tobytes()
                            + np.uint64(row_marker(x.size, u.size)).tobytes())
            object.__setattr__(self, "x", np.frombuffer(row, dtype=np.float64, count=x.size))
            object.__setattr__(self, "u", np.frombuffer(row, dtype=np.float64, count=u.size,
                                                        offset=8 * x.size))
            object.__setattr__(self, "_row", row)

    def __getstate__(self) -> dict[str, Any]:
        return dict(self.__dict__)  # the fields; the row is rebuilt on load

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.__post_init__()

    def state(self, name: str) -> float:
        """Value of the state ``name``."""
        return float(self.x[self.states.index(name)])

    def input(self, name: str) -> float:
        """Value of the input ``name``."""
        return float(self.u[self.inputs.index(name)])

    def to_dict(self) -> dict[str, Any]:
        return {
            "model": self.model,
            "states": list(self.states),
            "inputs": list(self.inputs),
            "x": self.x.tolist(),
            "u": self.u.tolist(),
            "x_dot": self.x_dot.tolist(),
            "residual": float(self.residual),
            "speed": float(self.speed),
            "yaw_rate": float(self.yaw_rate),
            "dive_angle": float(self.dive_angle),
            "dive_angle_free": bool(self.dive_angle_free),
            "free": list(self.free),
            "fixed": {k: float(v) for k, v in sorted(self.fixed.items())},
            "solver": self.solver,
            "active_bounds": list(self.active_bounds),
        }

    def format_table(self) -> str:
        """The condition and every state and input (values below :attr:`tol` as 0)."""
        head = (
            f"trim of {self.model}: speed u = {fmt_quantity(self.speed, 'm/s')}, yaw rate = "
            f"{fmt_quantity(self.yaw_rate, 'rad/s')}, dive angle = "
            f"{fmt_quantity(self.dive_angle, 'rad', zero_below=self.tol)} "
            f"{'(chosen by the solver) ' if self.dive_angle_free else ''}"
            f"(residual {fmt(self.residual, 3)} within tolerance {fmt(self.tol, 3)}, "
            f"{self.solver})"
        )
        width = max(len(n) for n in self.states + self.inputs)

        def value(v: float) -> str:
            text = fmt(v, 9, zero_below=self.tol)
            return text if text.startswith("-") else " " + text

        rows = [f"  {n:<{width}} = {value(v)}" for n, v in zip(self.states, self.x)]
        rows += [f"  {n:<{width}} = {value(v)}  (input)" for n, v in zip(self.inputs, self.u)]
        if self.active_bounds:
            rows.append(f"  at bound: {', '.join(self.active_bounds)}")
        return "\n".join([head, *rows])

    def __repr__(self) -> str:
        free = ", dive angle chosen by the solver" if self.dive_angle_free else ""
        return (f"<Trim {self.model} u={fmt(self.speed, 4)} m/s residual "
                f"{fmt(self.residual, 2)}{free}>")

    def _repr_html_(self) -> str:
        """Jupyter: the condition, then every state and input (values below :attr:`tol` as 0)."""
        from symform._html import html_pairs, html_section, html_table

        condition = [
            ("speed u", fmt_quantity(self.speed, "m/s")),
            ("yaw rate", fmt_quantity(self.yaw_rate, "rad/s")),
            ("dive angle", fmt_quantity(self.dive_angle, "rad", zero_below=self.tol)
             + (" (chosen by the solver)" if self.dive_angle_free else "")),
            ("residual", f"{fmt(self.residual, 3)} (tolerance {fmt(self.tol, 3)})"),
            ("solver", self.solver),
        ]
        if self.active_bounds:
            condition.append(("at bound", ", ".join(self.active_bounds)))
        values = [[fmt(v, 9, zero_below=self.tol), "state"] for v in self.x]
        values += [[fmt(v, 9, zero_below=self.tol), "input"] for v in self.u]
        return html_section(
            html_pairs(condition, caption=f"trim of {self.model}"),
            html_table(values, header=["name", "value", "kind"],
                       row_labels=self.states + self.inputs),
        )


@dataclass(frozen=True)
class TrimBatch:
    """Trims along a grid of operating conditions (see :meth:`NumericModel.trim_batch`).

    Attributes
    ----------
    points : list of dict
        The conditions, in order.
    trims : list of Trim or None
        ``None`` where the trim failed (then ``errors[i]`` says why).
    X, U : numpy.ndarray, shapes (N, nx), (N, nu)
        Stacked trims (NaN rows where it failed).
    converged : numpy.ndarray of bool
    residual : numpy.ndarray
    errors : list of str or None
    """

    points: list[dict[str, Any]]
    trims: list[Trim | None]
    X: np.ndarray
    U: np.ndarray
    converged: np.ndarray
    residual: np.ndarray
    errors: list[str | None]
    states: list[str]
    inputs: list[str]

    def __len__(self) -> int:
        return len(self.trims)

    def __getitem__(self, i: int) -> Trim | None:
        return self.trims[i]

    def __iter__(self):
        return iter(self.trims)

    @property
    def fraction_converged(self) -> float:
        return float(np.mean(self.converged)) if len(self) else 1.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "states": list(self.states),
            "inputs": list(self.inputs),
            "points": self.points,
            "X": self.X.tolist(),
            "U": self.U.tolist(),
            "converged": self.converged.tolist(),
            "residual": self.residual.tolist(),
            "errors": list(self.errors),
        }

    def format_table(self) -> str:
        return (
            f"{len(self)} trims, {int(self.converged.sum())} converged "
            f"(max residual {np.nanmax(self.residual) if len(self) else 0.0:.2e})"
        )


@dataclass
class _Problem:
    """The compiled trim problem for one structure (which names are free/constrained)."""

    unknowns: list[tuple[str, int]]  # ("x" | "u", index)
    equations: list[int]
    residual: ca.Function  # (z, p) -> r
    lbz: np.ndarray
    ubz: np.ndarray
    newton: ca.Function | None
    ipopt: ca.Function | None = None
    nlp: dict | None = None
    path_nlp: dict | None = None  # free flight path: min sin^2(gamma) s.t. r = 0
    path_ipopt: ca.Function | None = None
    sin_gamma: ca.Function | None = None  # (z, p) -> z_dot / V


class TrimSolver:
    """Builds and caches trim problems for one model (see the module docstring).

    Parameters
    ----------
    name : str
        Model name (for messages).
    states, inputs : list of str
    rhs : casadi.Function
        ``(x, u) -> x_dot``.
    dependency : numpy.ndarray of bool, shape (nx, nx + nu)
        Structural dependency of each derivative on each state and input.
    input_bounds : mapping name -> (lo, hi)
    reference_speed : float or None
        Default ``speed`` (model metadata).
    """

    def __init__(self, name, states, inputs, rhs, dependency, input_bounds, reference_speed):
        self.name = name
        self.states = list(states)
        self.inputs = list(inputs)
        self.rhs = rhs
        self.dependency = dependency
        self.input_bounds = dict(input_bounds)
        self.reference_speed = reference_speed
        self._problems: dict[tuple, _Problem] = {}

    # ----------------------------------------------------------- structure
    def _targets(
        self, yaw_rate: float, fixed_states: set[str], free_path: bool = False
    ) -> dict[str, str]:
        """State -> kind of target for each constrained derivative."""
        names = self.states
        heading = [n for n in ("psi", "theta_p") if n in names]
        targets: dict[str, str] = {}
        for n in names:
            if n in _FREE:
                continue
            if n == "d_perp":
                if yaw_rate == 0.0:
                    targets[n] = "zero"
                continue
            if n in heading:
                targets[n] = "yaw"
            elif n == "z":
                if not free_path:
                    targets[n] = "dive"
            else:
                targets[n] = "zero"
        return targets

    def _problem(self, targets: dict[str, str], fixed_names: frozenset[str]) -> _Problem:
        key = (tuple(sorted(targets.items())), fixed_names)
        if key in self._problems:
            return self._problems[key]
        nx, nu = len(self.states), len(self.inputs)
        eq_idx = [i for i, n in enumerate(self.states) if n in targets]
        dep = self.dependency[eq_idx].any(axis=0) if eq_idx else np.zeros(nx + nu, bool)
        unknowns: list[tuple[str, int]] = []
        for i, n in enumerate(self.states):
            if n not in fixed_names and dep[i]:
                unknowns.append(("x", i))
        for j, n in enumerate(self.inputs):
            if n not in fixed_names and dep[nx + j]:
                unknowns.append(("u", j))

        z = ca.SX.sym("z", len(unknowns))
        p = ca.SX.sym("p", nx + nu + 2)  # x_base, u_base, yaw_rate, sin(dive_angle)
        x_entries = [p[i] for i in range(nx)]
        u_entries = [p[nx + j] for j in range(nu)]
        for k, (kind, i) in enumerate(unknowns):
            (x_entries if kind == "x" else u_entries)[i] = z[k]
        x = ca.vertcat(*x_entries)
        u = ca.vertcat(*u_entries)
        f = self.rhs(x, u)
        yaw, sin_dive = p[nx + nu], p[nx + nu + 1]
        speed_sq = sum(
            (x[self.states.index(n)] ** 2 for n in ("u", "v", "w") if n in self.states),
            ca.SX(0),
        )
        res = []
        for i in eq_idx:
            kind = targets[self.states[i]]
            if kind == "zero":
                res.append(f[i])
            elif kind == "yaw":
                res.append(f[i] - yaw)
            else:
                res.append(f[i] - ca.sqrt(speed_sq) * sin_dive)
        r = ca.vertcat(*res) if res else ca.SX(0, 1)
        residual = ca.Function("trim_residual", [z, p], [r])

        lbz = np.full(len(unknowns), -np.inf)
        ubz = np.full(len(unknowns), np.inf)
        for k, (kind, i) in enumerate(unknowns):
            if kind == "u" and self.inputs[i] in self.input_bounds:
                lbz[k], ubz[k] = self.input_bounds[self.inputs[i]]
            elif kind == "x" and self.states[i] == "theta":
                lbz[k], ubz[k] = -_THETA_LIMIT, _THETA_LIMIT
        newton = None
        if len(unknowns) == len(eq_idx) and unknowns:
            newton = ca.rootfinder(
                "trim_newton", "newton", residual,
                {"abstol": 1e-13, "abstolStep": 1e-15, "max_iter": 60, "error_on_fail": False},
            )
        nlp = {"x": z, "p": p, "f": 0.5 * ca.sumsqr(r)}
        prob = _Problem(unknowns, eq_idx, residual, lbz, ubz, newton, None, nlp)
        if "z" in self.states and "z" not in targets:
            sin_gamma = f[self.states.index("z")] / ca.sqrt(speed_sq + 1e-300)
            prob.sin_gamma = ca.Function("sin_gamma", [z, p], [sin_gamma])
            prob.path_nlp = {"x": z, "p": p, "f": sin_gamma**2, "g": r}
        self._problems[key] = prob
        return prob

    def _path_ipopt(self, prob: _Problem) -> ca.Function:
        if prob.path_ipopt is None:
            prob.path_ipopt = _quiet_ipopt("trim_path_ipopt", prob.path_nlp, tol=1e-12,
                                           constr_viol_tol=1e-12, max_iter=500)
        return prob.path_ipopt

    def _ipopt(self, prob: _Problem) -> ca.Function:
        if prob.ipopt is None:
            prob.ipopt = _quiet_ipopt("trim_ipopt", prob.nlp, tol=1e-16, acceptable_tol=1e-14,
                                      max_iter=300)
        return prob.ipopt

    # ------------------------------------------------------------------ solve
    def solve(
        self,
        speed: float | None = None,
        yaw_rate: float = 0.0,
        dive_angle: float | None = 0.0,
        fixed: Mapping[str, float] | None = None,
        guess: Any = None,
        tol: float = 1e-9,
    ) -> Trim:
        speed, yaw_rate, dive_angle, fixed, guess, tol = self._checked_arguments(
            speed, yaw_rate, dive_angle, fixed, guess, tol
        )
        if dive_angle is None:
            return self._solve_straight(speed, yaw_rate, fixed, guess, tol)
        return self._solve_condition(speed, yaw_rate, dive_angle, fixed, guess, tol, False)

    def _checked_arguments(self, speed, yaw_rate, dive_angle, fixed, guess, tol):
        """Types and documented ranges of the trim arguments (see :data:`TRIM_RANGES`)."""
        where = f"trim of {self.name!r}:"
        fixed = {} if fixed is None else fixed
        if not isinstance(fixed, Mapping):
            raise InputTypeError(f"{where} fixed values must be a mapping name -> number")
        known = set(self.states) | set(self.inputs)
        unknown = sorted(str(k) for k in fixed if k not in known)
        if unknown:
            raise InputTypeError(
                f"{where} cannot fix unknown name {unknown[0]!r}; known options are "
                f"{', '.join(TRIM_OPTIONS)} and the state/input names to hold fixed: "
                f"{', '.join(self.states + self.inputs)}"
            )

        def real(value, label, bound, text, open_=False):
            try:
                value = as_real(value, label)
            except InputTypeError:
                raise InputTypeError(
                    f"{where} {label} must be a finite number, got {describe(value)}"
                ) from None
            except SpecError:
                wording = "finite" if label.startswith("fixed") else "a finite number"
                raise SpecError(f"{where} {label} must be {wording}, got {value!r}") from None
            if abs(value) > bound or (open_ and abs(value) == bound):
                raise SpecError(f"{where} {label} = {value:g} must lie {text}")
            return value

        if speed is not None:
            speed = real(speed, "speed", MAX_SPEED, f"in [-{MAX_SPEED:g}, {MAX_SPEED:g}] m/s")
        yaw_rate = real(yaw_rate, "yaw_rate", MAX_YAW_RATE, "in [-2 pi, 2 pi] rad/s")
        if dive_angle is not None:
            dive_angle = real(dive_angle, "dive_angle", math.pi / 2,
                              "strictly between -pi/2 and pi/2 rad", open_=True)
        tol = real(tol, "tol", 1.0, "in (0, 1]")
        if tol <= 0:
            raise SpecError(f"{where} tol = {tol:g} must lie in (0, 1]")
        checked = {}
        for name, value in fixed.items():
            label = f"fixed value of {name!r}"
            if name in _ANGLES:
                checked[name] = real(value, label, MAX_ANGLE, "in [-2 pi, 2 pi] rad")
            elif name in ("u", "v", "w"):
                checked[name] = real(value, label, MAX_SPEED,
                                     f"in [-{MAX_SPEED:g}, {MAX_SPEED:g}] m/s")
            else:
                checked[name] = real(value, label, MAX_VALUE, f"in [-{MAX_VALUE:g}, {MAX_VALUE:g}]")
        if guess is not None:
            if hasattr(guess, "x") and hasattr(guess, "u"):
                gx, gu = guess.x, guess.u
            elif isinstance(guess, (tuple, list)) and len(guess) == 2:
                gx, gu = guess
            else:
                raise InputTypeError(
                    f"{where} guess must be a Trim or an (x, u) pair, got {type(guess).__name__}"
                )
            guess = (as_real_array(gx, f"{where} guess x", shape=(None,)),
                     as_real_array(gu, f"{where} guess u", shape=(None,)))
        return speed, yaw_rate, dive_angle, checked, guess, tol

    def _solve_straight(self, speed, yaw_rate, fixed, guess, tol) -> Trim:
        """``dive_angle=None``: level if possible, else the steady path closest to level."""
        if "z" not in self.states:
            raise SpecError(
                f"trim of {self.name!r}: dive_angle=None (free flight-path angle) needs a "
                f"depth state 'z'; this model has {self.states}; use dive_angle=0"
            )
        try:
            level_trim = self._solve_condition(speed, yaw_rate, 0.0, fixed, guess, tol, False)
            return replace(level_trim, dive_angle_free=True)
        except TrimError as level:
            try:
                return self._solve_condition(speed, yaw_rate, 0.0, fixed, guess, tol, True)
            except TrimError as free:
                raise TrimError(
                    f"{free} (with the flight-path angle free; the level trim fails too: "
                    f"{str(level).replace(_DIVE_HINT, '')})", bounds=free.bounds,
                ) from None

    def _solve_condition(
        self, speed, yaw_rate, dive_angle, fixed, guess, tol, free_path
    ) -> Trim:
        """One trim: check the condition, set up the problem, solve, check the residual."""
        speed, yaw_rate, dive_angle, fixed = self._condition(speed, yaw_rate, dive_angle, fixed)
        x_base, u_base, fixed = self._base_point(fixed)
        check_gimbal_lock(self.states, x_base)
        targets = self._targets(yaw_rate, set(fixed), free_path)
        prob = self._problem(targets, frozenset(fixed))
        p = np.concatenate([x_base, u_base, [yaw_rate, math.sin(dive_angle)]])
        z0 = self._initial(prob, guess, x_base, u_base)

        held: dict[str, float] = {}
        casadi_output: list[str] = []
        with captured_c_output(casadi_output):  # CasADi/IPOPT print on fd 1/2
            if free_path and prob.newton is None:
                z, solver, iters, prob, x_base, u_base, p, held = self._solve_path(
                    prob, targets, fixed, z0, x_base, u_base, p, tol
                )
            else:
                z, solver, iters = self._solve(prob, z0, p, tol)
        if free_path and prob.sin_gamma is not None:
            dive_angle = math.asin(max(-1.0, min(1.0, float(prob.sin_gamma(z, p)))))
        x, u = self._assemble(prob, z, x_base, u_base)
        r = np.asarray(prob.residual(z, p)).ravel()
        residual = float(np.max(np.abs(r))) if r.size else 0.0
        bounds = self._active(prob, z) + [
            {"name": name, "side": "lower" if b == self.input_bounds[name][0] else "upper",
             "value": b, "unit": input_unit(name)} for name, b in held.items()
        ]
        if not residual <= tol:
            raise self._failure(prob, r, residual, bounds, casadi_output,
                                speed, yaw_rate, dive_angle, free_path)
        active = _bound_texts(bounds)
        check_gimbal_lock(self.states, x)
        x_dot = np.asarray(self.rhs(x, u)).ravel()
        return Trim(
            model=self.name, states=list(self.states), inputs=list(self.inputs),
            x=x, u=u, x_dot=x_dot, residual=residual, speed=speed, yaw_rate=yaw_rate,
            dive_angle=dive_angle,
            free=[(self.states if k == "x" else self.inputs)[i] for k, i in prob.unknowns],
            fixed=fixed, equations=[self.states[i] for i in prob.equations], solver=solver,
            iterations=iters, active_bounds=active, dive_angle_free=free_path, tol=tol,
        )

    def _condition(self, speed, yaw_rate, dive_angle, fixed):
        """The checked condition: ``speed`` resolved (argument, fixed ``u`` or the model's
        reference speed) and held as ``u``; a yaw rate without a heading state fixes ``r``."""
        fixed = dict(fixed or {})
        if speed is None:
            if "u" in fixed:
                speed = float(fixed["u"])
            elif self.reference_speed is not None:
                speed = float(self.reference_speed)
            else:
                raise SpecError(
                    f"trim of {self.name!r}: no speed given and the model has no reference "
                    "speed; pass speed=<surge velocity in m/s>"
                )
        for label, value in (("speed", speed), ("yaw_rate", yaw_rate), ("dive_angle", dive_angle)):
            if not isinstance(value, (int, float, np.floating, np.integer)) or not math.isfinite(
                float(value)
            ):
                raise SpecError(
                    f"trim of {self.name!r}: {label} must be a finite number, got {value!r}"
                )
        speed, yaw_rate, dive_angle = float(speed), float(yaw_rate), float(dive_angle)
        if "u" not in self.states:
            raise SpecError(
                f"trim of {self.name!r}: the model has no surge-velocity state 'u' to set the "
                f"speed with; states are {self.states}"
            )
        if "u" in fixed and float(fixed["u"]) != speed:
            raise SpecError(
                f"trim of {self.name!r}: speed={speed} conflicts with fixed u={fixed['u']}; "
                "give one of them"
            )
        fixed["u"] = speed
        if dive_angle != 0.0 and "z" not in self.states:
            raise SpecError(
                f"trim of {self.name!r}: dive_angle needs a depth state 'z'; this model has "
                f"{self.states}; use dive_angle=0"
            )
        if abs(dive_angle) >= math.pi / 2:
            raise SpecError(
                f"trim of {self.name!r}: dive_angle {dive_angle} rad must lie strictly between "
                "-pi/2 and pi/2"
            )
        heading = any(n in self.states for n in ("psi", "theta_p"))
        if yaw_rate != 0.0 and not heading:
            if "r" not in self.states:
                raise SpecError(
                    f"trim of {self.name!r}: yaw_rate needs a heading state (psi or theta_p) or "
                    "a yaw-rate state r; use yaw_rate=0"
                )
            fixed.setdefault("r", yaw_rate)
        return speed, yaw_rate, dive_angle, fixed

    def _base_point(self, fixed):
        """``(x_base, u_base, fixed)``: zeros with the fixed values set (inputs in bounds)."""
        x_base = np.zeros(len(self.states))
        u_base = np.zeros(len(self.inputs))
        for name, value in fixed.items():
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise SpecError(
                    f"trim of {self.name!r}: fixed value of {name!r} must be a number, "
                    f"got {value!r}"
                ) from None
            if not math.isfinite(value):
                raise SpecError(
                    f"trim of {self.name!r}: fixed value of {name!r} must be finite, got {value}"
                )
            if name in self.states:
                x_base[self.states.index(name)] = value
            elif name in self.inputs:
                lo, hi = self.input_bounds.get(name, (-np.inf, np.inf))
                if not lo <= value <= hi:
                    raise TrimError(
                        f"trim of {self.name!r}: fixed input {name}={value} is outside its "
                        f"bounds [{lo}, {hi}]; choose a value within them"
                    )
                u_base[self.inputs.index(name)] = value
            else:
                raise SpecError(
                    f"trim of {self.name!r}: cannot fix unknown name {name!r}; states are "
                    f"{self.states}, inputs are {self.inputs}"
                )
        return x_base, u_base, {k: float(v) for k, v in fixed.items()}

    def _failure(self, prob, r, residual, bounds, casadi_output, speed, yaw_rate, dive_angle,
                 free_path) -> TrimError:
        """The error of a trim whose residual stays above the tolerance (names the worst
        equation, the active bounds with their units and what CasADi reported)."""
        condition = f"speed={speed:g} m/s, yaw_rate={yaw_rate:g} rad/s, " + (
            "dive_angle free" if free_path else f"dive_angle={dive_angle:g} rad"
        )
        worst = self.states[prob.equations[int(np.nanargmax(np.where(
            np.isfinite(r), np.abs(r), np.inf)))]]
        active = _bound_texts(bounds)
        bound_text = (f"active bound(s): {', '.join(active)}" if active
                      else "no input bound is active")
        # A free flight-path angle only helps the vertical-plane balance (stern plane,
        # pitch), not a surge residual such as thrust at its bound.
        hint = (_DIVE_HINT if "z" in self.states and not free_path and dive_angle == 0.0
                and worst in PITCH_STATES else "")
        return TrimError(
            f"trim of {self.name!r} at {condition} failed: residual {residual:.3g} remains "
            f"(largest in d{worst}/dt); {bound_text}{_casadi_reason(casadi_output)}; widen "
            "the bounds, change the condition or fix fewer states" + hint,
            bounds=bounds, hint_python=hint or None,
            hint_cli=_DIVE_HINT_CLI if hint else None,
        )

    def _solve_path(self, prob, targets, fixed, z0, x_base, u_base, p, tol):
        """Free flight path, non-square: IPOPT minimises sin^2(gamma) subject to r = 0;
        then Newton polishes with the inputs IPOPT left at a bound held there."""
        solver = self._path_ipopt(prob)
        sol = solver(x0=z0, p=p, lbx=prob.lbz, ubx=prob.ubz, lbg=0.0, ubg=0.0)
        z = np.asarray(sol["x"]).ravel()
        iters = int(solver.stats().get("iter_count", 0))
        if not np.all(np.isfinite(z)):
            z = z0  # reported as a residual by the caller
        at_bound = {}
        for k, (kind, i) in enumerate(prob.unknowns):
            for b in (prob.lbz[k], prob.ubz[k]):
                if kind == "u" and np.isfinite(b) and abs(z[k] - b) <= 1e-6 * (1 + abs(b)):
                    at_bound[self.inputs[i]] = float(b)
        if at_bound:
            held = self._problem(targets, frozenset(fixed) | frozenset(at_bound))
            if held.newton is not None:
                xb, ub = x_base.copy(), u_base.copy()
                for name, b in at_bound.items():
                    ub[self.inputs.index(name)] = b
                x_full, u_full = self._assemble(prob, z, x_base, u_base)
                zh0 = np.array(
                    [x_full[i] if k == "x" else u_full[i] for k, i in held.unknowns], float
                )
                ph = np.concatenate([xb, ub, p[-2:]])
                zh = np.asarray(held.newton(zh0, ph)).ravel()
                if self._acceptable(held, zh, ph, tol):
                    return zh, "ipopt", iters, held, xb, ub, ph, at_bound
        return z, "ipopt", iters, prob, x_base, u_base, p, {}

    def _initial(self, prob, guess, x_base, u_base) -> np.ndarray:
        x0, u0 = x_base.copy(), u_base.copy()
        if guess is not None:
            gx, gu = (guess.x, guess.u) if hasattr(guess, "x") else guess
            gx, gu = np.asarray(gx, float).ravel(), np.asarray(gu, float).ravel()
            if gx.shape != x0.shape or gu.shape != u0.shape:
                raise SpecError(
                    f"trim of {self.name!r}: guess must have {x0.size} states and {u0.size} "
                    f"inputs, got {gx.size} and {gu.size}"
                )
            if np.all(np.isfinite(gx)) and np.all(np.isfinite(gu)):
                x0, u0 = gx, gu
        z0 = np.array([x0[i] if k == "x" else u0[i] for k, i in prob.unknowns], float)
        return np.clip(z0, prob.lbz, prob.ubz)

    def _solve(self, prob: _Problem, z0, p, tol) -> tuple[np.ndarray, str, int]:
        if not prob.unknowns:
            return z0, "none", 0
        if prob.newton is not None:
            z = np.asarray(prob.newton(z0, p)).ravel()
            stats = prob.newton.stats()
            if self._acceptable(prob, z, p, tol):
                return z, "newton", int(stats.get("iter_count", 0))
        solver = self._ipopt(prob)
        sol = solver(x0=z0, p=p, lbx=prob.lbz, ubx=prob.ubz)
        z = np.asarray(sol["x"]).ravel()
        iters = int(solver.stats().get("iter_count", 0))
        if prob.newton is not None and not self._acceptable(prob, z, p, tol):
            # IPOPT's least-squares stops at ~sqrt(machine eps) in the residual; polish.
            zp = np.asarray(prob.newton(z, p)).ravel()
            if self._acceptable(prob, zp, p, tol):
                return zp, "ipopt", iters
        return z, "ipopt", iters

    @staticmethod
    def _acceptable(prob, z, p, tol) -> bool:
        if not np.all(np.isfinite(z)):
            return False
        if np.any(z < prob.lbz - 1e-12) or np.any(z > prob.ubz + 1e-12):
            return False
        r = np.asarray(prob.residual(z, p)).ravel()
        return bool(np.all(np.abs(r) <= tol))

    def _active(self, prob, z) -> list[dict]:
        out = []
        for k, (kind, i) in enumerate(prob.unknowns):
            name = (self.states if kind == "x" else self.inputs)[i]
            for side, b in (("lower", prob.lbz[k]), ("upper", prob.ubz[k])):
                if np.isfinite(b) and abs(z[k] - b) <= 1e-7 * (1 + abs(b)):
                    out.append({"name": name, "side": side, "value": float(b),
                                "unit": input_unit(name) if kind == "u" else ""})
        return out

    @staticmethod
    def _assemble(prob, z, x_base, u_base):
        x, u = x_base.copy(), u_base.copy()
        for k, (kind, i) in enumerate(prob.unknowns):
            (x if kind == "x" else u)[i] = z[k]
        return x, u


def _quiet_ipopt(name: str, nlp: dict, **ipopt_options) -> ca.Function:
    """An IPOPT ``nlpsol`` that prints nothing and reports failure by status, not raising."""
    return ca.nlpsol(name, "ipopt", nlp, {
        "print_time": False,
        "error_on_fail": False,
        "ipopt": {"print_level": 0, "sb": "yes", **ipopt_options},
    })
