"""The linear vehicles of a fleet: path following and formation error (Eq 20-27).

The *symbolic* augmentation stays symbolic: :func:`symform.symbolic.path_following.
augment_path_following_symbolic` replaces heading and inertial position by the heading
relative to the path ``theta_p`` and the cross-track distance ``d_perp`` (Eq 20-22).
Every number then comes from the numeric layer: :func:`augment_path_following` compiles
that model with :class:`~symform.numeric.NumericModel`, trims it at the straight run
(``.trim(speed=...)``) and linearizes it there by automatic differentiation
(``.linearize``, Eq 23-24). The result is the numeric layer's
:class:`~symform.numeric.LinearModel` (``A, B, states, inputs, trim``): the one
linear-vehicle protocol the fleet consumes. :func:`augment_formation_error` adds the
along-track formation error of Eq 11 (``e_dot = u_0 - u_i`` on parallel paths, Eq
26-27) as the fleet's follower augmentation ``D, E``.

6DOF vehicles follow straight level paths in 3D: :func:`path_following_model_3d`
compiles :func:`symform.symbolic.path_following.augment_path_following_3d_symbolic`
(states ``u v w p q r phi theta theta_p d_perp d_z``) and
:func:`augment_path_following_3d` trims and linearizes it; its linear model carries the
along-track speed ``s_dot`` as an extra output, so that :func:`augment_formation_error`
builds the paper's along-track error from Eq 11 projected on the path (``u_0 - u_i``
at a body-level trim). :func:`path_coordinates` maps the 12 plant states to those
path states (for the simulation). :func:`six_dof_linearization` is the plain 6DOF
linearization with the pure-integrator position states dropped (no path).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from symform._checks import as_real, as_real_array, describe
from symform._format import format_matrix
from symform.errors import InputTypeError, ModelError

if TYPE_CHECKING:
    from symform.numeric import LinearModel, NumericModel
    from symform.symbolic import SymbolicModel

__all__ = [
    "FollowerModel",
    "path_following_model",
    "augment_path_following",
    "augment_formation_error",
    "paper_leader_follower",
    "six_dof_linearization",
    "path_following_model_3d",
    "augment_path_following_3d",
    "StraightPath",
    "path_coordinates",
    "ALONG_TRACK_OUTPUT",
    "INTEGRATOR_STATES",
    "MAX_SPEED",
]

#: velocity state whose difference is the formation error along each axis (Eq 11)
_AXIS_VELOCITY = {"x": "u", "y": "v", "z": "w"}
#: 6DOF position/heading states that are pure integrators at a straight-line trim
INTEGRATOR_STATES = ("x", "y", "z", "psi")
#: Largest trim speed (m/s) accepted here; the numeric trim's own limit.
MAX_SPEED = 100.0
#: Output of a 3D path-following linear model: the along-track speed (path-frame x rate).
ALONG_TRACK_OUTPUT = "s_dot"
#: Deepest path accepted (m, z down); a bound on typos, not on vehicles.
MAX_DEPTH = 1e4


def _symbolic(model: Any, what: str) -> SymbolicModel:
    from symform.symbolic import SymbolicModel

    if not isinstance(model, SymbolicModel):
        raise InputTypeError(
            f"{what} needs a symform.symbolic.SymbolicModel (e.g. symform.vehicles.load(name)), "
            f"got {type(model).__name__}"
        )
    return model


def _speed(speed: Any) -> float:
    return as_real(speed, "speed (m/s)", lo=0.0, lo_open=True, hi=MAX_SPEED, error=ModelError)


def path_following_model(model: SymbolicModel) -> NumericModel:
    """The path-following model of a horizontal-plane vehicle (Eq 20-23), compiled.

    Parameters
    ----------
    model : SymbolicModel
        A horizontal-plane vehicle with states ``u v r psi x y`` (e.g.
        ``symform.vehicles.load("paper-remus-3dof")``).

    Returns
    -------
    NumericModel
        States ``u v r theta_p d_perp``, the vehicle's inputs and bounds.

    Raises
    ------
    InputTypeError
        ``model`` is not a :class:`~symform.symbolic.SymbolicModel`.
    ModelError
        A 6DOF model (its path model is :func:`path_following_model_3d`), or a model
        without the states the augmentation replaces.
    """
    from symform.numeric import NumericModel
    from symform.symbolic.path_following import augment_path_following_symbolic
    from symform.vehicles.kind import is_six_dof

    model = _symbolic(model, "augment_path_following()")
    if is_six_dof(model):
        raise ModelError(
            f"model {model.name!r} is a 6DOF model; the path-following linearization of Eq "
            "20-24 needs a horizontal-plane model such as remus100-3dof (a 6DOF vehicle uses "
            "augment_path_following_3d)"
        )
    return NumericModel(augment_path_following_symbolic(model, beta=0))


def augment_path_following(model: SymbolicModel, speed: float) -> LinearModel:
    """Path-following model linearized at the straight trim at ``speed`` (Eq 20-24).

    Parameters
    ----------
    model : SymbolicModel
        A horizontal-plane vehicle with states ``u v r psi x y`` (e.g.
        ``symform.vehicles.load("paper-remus-3dof")``).
    speed : float
        Trim surge speed in m/s, in (0, 100] (the paper uses 1.5).

    Returns
    -------
    LinearModel
        States ``u v r theta_p d_perp`` (deviations from the trim), ``.trim`` the
        operating point; for ``paper-remus-3dof`` at 1.5 m/s the matrices are the
        paper's Eq 24 (to rounding).

    Raises
    ------
    InputTypeError
        ``model`` is not a SymbolicModel, or ``speed`` is not a real number.
    ModelError
        ``speed`` out of range, or a model that cannot follow a path (see
        :func:`path_following_model`).
    TrimError
        No input within the bounds holds the speed.
    """
    speed = _speed(speed)
    numeric = path_following_model(model)
    return numeric.linearize(numeric.trim(speed=speed))


@dataclass(frozen=True, eq=False)
class FollowerModel:
    """A follower: its path-following model plus the formation error (Eq 26-27).

    Eq 27 split: ``zeta_dot = A zeta + B mu``, ``e_dot = D zeta + E zeta_0``; the
    augmented form of Eq 26 is ``A_aug, B_aug`` with ``leader_input`` multiplying the
    leader's velocity component along ``axis`` (``u_0`` for ``axis="x"``).

    Attributes
    ----------
    vehicle : LinearModel
        The follower's own linearization (``A, B, states, inputs, trim``).
    D, E : numpy.ndarray
        Formation-error rows on the follower's and on the leader's states.
    leader_input : numpy.ndarray
        Column of Eq 26 multiplying the leader's velocity along ``axis``.
    error_states : list of str
        ``["e_x"]`` for the paper's along-track error.
    axis : str
    symbolic_error : sympy.Matrix
        ``e_dot`` as the symbolic layer's Eq 11 states it.
    """

    vehicle: Any
    D: np.ndarray
    E: np.ndarray
    leader_input: np.ndarray
    error_states: list[str]
    axis: str
    symbolic_error: Any = field(repr=False, default=None)

    @property
    def A(self) -> np.ndarray:
        return np.asarray(self.vehicle.A, dtype=float)

    @property
    def B(self) -> np.ndarray:
        return np.asarray(self.vehicle.B, dtype=float)

    @property
    def states(self) -> list[str]:
        return [str(s) for s in self.vehicle.states]

    @property
    def inputs(self) -> list[str]:
        return [str(s) for s in self.vehicle.inputs]

    @property
    def trim(self) -> Any:
        return self.vehicle.trim

    @property
    def name(self) -> str:
        return str(getattr(self.vehicle, "name", ""))

    @property
    def augmented_states(self) -> list[str]:
        return self.states + list(self.error_states)

    @property
    def A_aug(self) -> np.ndarray:
        """``[[A, 0], [D, 0]]`` (Eq 26)."""
        n, p = self.A.shape[0], self.D.shape[0]
        return np.block([[self.A, np.zeros((n, p))], [self.D, np.zeros((p, p))]])

    @property
    def B_aug(self) -> np.ndarray:
        """``[[B], [0]]`` (Eq 26)."""
        return np.vstack([self.B, np.zeros((self.D.shape[0], self.B.shape[1]))])

    def to_dict(self) -> dict[str, object]:
        return {
            "states": self.states,
            "inputs": self.inputs,
            "error_states": list(self.error_states),
            "axis": self.axis,
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "D": self.D.tolist(),
            "E": self.E.tolist(),
            "leader_input": self.leader_input.tolist(),
            "A_aug": self.A_aug.tolist(),
            "B_aug": self.B_aug.tolist(),
        }

    def format_table(self) -> str:
        states = self.augmented_states
        lead = f"{_AXIS_VELOCITY[self.axis]}_0"
        return "\n".join([
            f"follower of {self.name} with formation error along {self.axis} (Eq 26)",
            format_matrix("A_aug", self.A_aug, states, states),
            format_matrix("B_aug", self.B_aug, states, self.inputs),
            format_matrix("E", self.leader_input, states, [lead]),
        ])


def augment_formation_error(linear_vehicle: Any, axis: str = "x",
                            leader: Any = None) -> FollowerModel:
    """Add the formation error along ``axis`` to a path-following vehicle (Eq 26-27).

    The error between leader 0 and follower i obeys ``e_dot = x_v0 - x_vi`` (Eq 11,
    both vehicles on parallel straight paths), taken from
    :func:`symform.symbolic.formation_error_rate_parallel`; along the path
    (``axis="x"``) that is ``e_x_dot = u_0 - u_i``. ``D`` and ``E`` are the Jacobians
    of that (linear) expression with respect to the follower's and the leader's states.

    Parameters
    ----------
    linear_vehicle : LinearModel
        From :func:`augment_path_following` (anything with ``A, B, states, inputs``),
        or from :func:`augment_path_following_3d`: its ``s_dot`` output (the
        along-track speed) then gives the along-track error of Eq 11 projected on the
        path, ``e_x_dot = s_dot_0 - s_dot_i``, linearized at each vehicle's own trim
        (``D = -C_s`` of the follower, ``E = C_s`` of the leader).
    axis : {"x", "y", "z"}
        Component of the formation error (the paper uses only ``x``; a 3D path model
        only ``x``).
    leader : LinearModel, optional
        The leader's 3D path model when it differs from the follower (heterogeneous
        fleets); by default the follower's own. Ignored for the body-velocity error.

    Returns
    -------
    FollowerModel

    Raises
    ------
    ModelError
        An unknown axis, or a vehicle without the velocity state of that axis.
    """
    import sympy as sp

    from symform.symbolic import formation_error_rate_parallel

    if not isinstance(axis, str) or axis not in _AXIS_VELOCITY:
        raise ModelError(f"axis must be one of 'x', 'y', 'z', got {axis!r}")
    for attr in ("A", "B", "states", "inputs"):
        if getattr(linear_vehicle, attr, None) is None:
            raise InputTypeError(
                f"augment_formation_error() needs a linear vehicle with {attr} (e.g. from "
                f"augment_path_following), got {type(linear_vehicle).__name__}"
            )
    vel = _AXIS_VELOCITY[axis]
    states = [str(s) for s in linear_vehicle.states]
    if _along_track_row(linear_vehicle) is not None:
        return _along_track_error(linear_vehicle, axis, leader)
    if vel not in states:
        name = getattr(linear_vehicle, "name", "")
        raise ModelError(
            f"vehicle {name!r} has no state {vel!r}, so it has no formation error along "
            f"{axis}; its states are {states}"
        )
    zeta_i = sp.Matrix(sp.symbols([f"{s}_i" for s in states], real=True))
    zeta_0 = sp.Matrix(sp.symbols([f"{s}_0" for s in states], real=True))

    def body_velocity(zeta):  # [u v w] of a vehicle, 0 for components it does not have
        return [zeta[states.index(n)] if n in states else 0 for n in ("u", "v", "w")]

    eq11 = formation_error_rate_parallel(body_velocity(zeta_0), body_velocity(zeta_i))
    e_dot = sp.Matrix([eq11[list(_AXIS_VELOCITY).index(axis)]])
    D = np.array(e_dot.jacobian(zeta_i), dtype=float)
    E = np.array(e_dot.jacobian(zeta_0), dtype=float)
    n = len(states)
    leader_input = np.vstack([np.zeros((n, 1)),
                              np.array(e_dot.jacobian([zeta_0[states.index(vel)]]), dtype=float)])
    return FollowerModel(vehicle=linear_vehicle, D=D, E=E, leader_input=leader_input,
                         error_states=[f"e_{axis}"], axis=axis, symbolic_error=e_dot)


def paper_leader_follower(speed: float = 1.5) -> tuple[LinearModel, FollowerModel]:
    """The paper's leader (Eq 24) and follower (Eq 26), derived from ``paper-remus-3dof``."""
    from symform.vehicles import load

    leader = augment_path_following(load("paper-remus-3dof"), speed)
    return leader, augment_formation_error(leader, axis="x")


def six_dof_linearization(model: SymbolicModel, speed: float) -> LinearModel:
    """A 6DOF linearization at the level straight trim at ``speed``, without the pure
    integrators ``x y z psi`` (nothing in the dynamics depends on them there).

    Parameters
    ----------
    model : SymbolicModel
        A 6DOF vehicle (e.g. ``symform.vehicles.load("remus100")``).
    speed : float
        Trim surge speed in m/s, in (0, 100].

    Returns
    -------
    LinearModel
        The numeric layer's linearization restricted to the remaining states (the
        outputs, if they are the states, likewise).

    Raises
    ------
    InputTypeError
        ``model`` is not a SymbolicModel, or ``speed`` is not a real number.
    ModelError
        Not a 6DOF model, or ``speed`` out of range.
    TrimError
        No input within the bounds holds a level run at ``speed``.
    """
    from symform.numeric import NumericModel
    from symform.vehicles.kind import is_six_dof

    speed = _speed(speed)
    model = _symbolic(model, "six_dof_linearization()")
    if not is_six_dof(model):
        raise ModelError(
            f"model {model.name!r} is not a 6DOF model (no states w, p, q); a horizontal-plane "
            "model is linearized with augment_path_following"
        )
    numeric = NumericModel(model)
    lin = numeric.linearize(numeric.trim(speed=speed))
    A = np.asarray(lin.A, dtype=float)
    states = [str(s) for s in lin.states]
    # Round-off of the AD Jacobian leaves ~1e-17 in columns that are zero exactly.
    tol = 1e-10 * max(1.0, float(np.abs(A).max()))
    keep = list(range(len(states)))
    changed = True
    while changed:  # psi drives only x, y: it becomes a pure integrator once they go
        changed = False
        for k in list(keep):
            if states[k] in INTEGRATOR_STATES and float(np.abs(A[keep, k]).max()) <= tol:
                keep.remove(k)
                changed = True
    C, Dm = np.asarray(lin.C, dtype=float), np.asarray(lin.D, dtype=float)
    outputs = [str(s) for s in lin.outputs]
    rows = [outputs.index(states[k]) for k in keep] if outputs == states else \
        list(range(len(outputs)))
    return replace(
        lin, A=A[np.ix_(keep, keep)], B=np.asarray(lin.B, dtype=float)[keep],
        C=C[np.ix_(rows, keep)], D=Dm[rows], states=[states[k] for k in keep],
        outputs=[outputs[r] for r in rows],
    )


# --------------------------------------------------------------------------- 3D paths
def _along_track_row(linear_vehicle: Any) -> np.ndarray | None:
    outputs = [str(o) for o in (getattr(linear_vehicle, "outputs", None) or ())]
    if ALONG_TRACK_OUTPUT not in outputs:
        return None
    C = np.asarray(linear_vehicle.C, dtype=float)
    return C[outputs.index(ALONG_TRACK_OUTPUT)]


def _along_track_error(follower: Any, axis: str, leader: Any) -> FollowerModel:
    """The projected along-track error of a 3D path model (see augment_formation_error)."""
    from symform.symbolic.path_following import along_track_error_rate_3d

    if axis != "x":
        raise ModelError(
            f"a 3D path-following vehicle has only the along-track formation error e_x "
            f"(Eq 11 projected on the path), got axis {axis!r}"
        )
    leader = follower if leader is None else leader
    row_i, row_0 = _along_track_row(follower), _along_track_row(leader)
    if row_0 is None:
        raise ModelError(
            "the leader of a 3D path-following follower must be a 3D path-following model "
            "(augment_path_following_3d) with the along-track speed output s_dot"
        )
    states = [str(s) for s in follower.states]
    lead_states = [str(s) for s in leader.states]
    D = -row_i.reshape(1, -1) + 0.0  # + 0.0: no negative zeros in tables
    E = row_0.reshape(1, -1) + 0.0
    leader_input = np.zeros((len(states) + 1, 1))
    leader_input[-1, 0] = E[0, lead_states.index("u")]
    names = ("u", "v", "w", "phi", "theta", "theta_p")
    import sympy as sp

    sym = {k: [sp.Symbol(f"{n}_{k}", real=True) for n in names] for k in ("0", "i")}
    return FollowerModel(vehicle=follower, D=D, E=E, leader_input=leader_input,
                         error_states=["e_x"], axis="x",
                         symbolic_error=sp.Matrix([along_track_error_rate_3d(sym["0"],
                                                                             sym["i"])]))


def path_following_model_3d(model: SymbolicModel, beta: float = 0.0) -> NumericModel:
    """The 3D path-following model of a 6DOF vehicle, compiled.

    Parameters
    ----------
    model : SymbolicModel
        A 6DOF vehicle with states ``u v w p q r x y z phi theta psi`` and a stern
        plane (e.g. ``symform.vehicles.load("remus100")``).
    beta : float
        Path angle in the horizontal plane (rad); the dynamics do not depend on it.

    Returns
    -------
    NumericModel
        States ``u v w p q r phi theta theta_p d_perp d_z``, the vehicle's inputs and
        bounds.

    Raises
    ------
    InputTypeError
        ``model`` is not a SymbolicModel, or ``beta`` not a real number.
    ModelError
        Not a 6DOF model, or one without a stern plane (it cannot hold a depth).
    """
    from symform.numeric import NumericModel
    from symform.symbolic.path_following import augment_path_following_3d_symbolic
    from symform.vehicles.kind import STERN_PLANE, has_stern_plane, is_six_dof

    model = _symbolic(model, "path_following_model_3d()")
    beta = as_real(beta, "beta (rad)", lo=-2 * math.pi, hi=2 * math.pi, error=ModelError)
    if not is_six_dof(model):
        raise ModelError(
            f"model {model.name!r} is not a 6DOF model (no states w, p, q); a horizontal-plane "
            "model follows its path with augment_path_following (Eq 20-24)"
        )
    if not has_stern_plane(model):
        raise ModelError(
            f"model {model.name!r} has no {STERN_PLANE!r} input (inputs {model.inputs}), so it "
            "cannot hold a path depth; give the vehicle a stern plane or use a 3DOF model"
        )
    return NumericModel(augment_path_following_3d_symbolic(model, beta=beta))


def augment_path_following_3d(model: SymbolicModel, speed: float) -> LinearModel:
    """A 6DOF vehicle on a straight level path, trimmed and linearized at ``speed``.

    The trim holds ``u = speed`` with every other body rate, ``phi, theta`` and the
    path states steady (``d_perp_dot = d_z_dot = 0``, ``theta_p_dot = 0``): the vehicle
    runs along its path at its depth, with the attitude, sideslip and angle of attack
    (and the small crab angle ``theta_p``) its trim needs. The linearization is the
    numeric layer's AD Jacobian there.

    Parameters
    ----------
    model : SymbolicModel
        A 6DOF vehicle with a stern plane (e.g. ``load("remus100")``).
    speed : float
        Trim surge speed in m/s, in (0, 100].

    Returns
    -------
    LinearModel
        States ``u v w p q r phi theta theta_p d_perp d_z`` (deviations from the
        trim). Outputs: the states and :data:`ALONG_TRACK_OUTPUT` (``s_dot``, the
        along-track speed), whose row of ``C`` is the gradient of the along-track
        speed at the trim (used by :func:`augment_formation_error`).

    Raises
    ------
    InputTypeError, ModelError
        See :func:`path_following_model_3d`; ``speed`` out of range.
    TrimError
        No input within the bounds holds the level run at ``speed`` (the message
        names the input bound that is reached).
    """
    from symform.symbolic.path_following import along_track_rate_3d

    speed = _speed(speed)
    numeric = path_following_model_3d(model)
    trim = numeric.trim(speed=speed)
    sym = {str(s): s for s in numeric.symbolic.x}
    along = along_track_rate_3d(*(sym[n] for n in ("u", "v", "w", "phi", "theta", "theta_p")))
    outputs = {n: sym[n] for n in numeric.states}
    outputs[ALONG_TRACK_OUTPUT] = along
    lin = numeric.linearize(trim, outputs=outputs)
    # The along-track row's entries on phi and theta_p vanish at the trim (they are the
    # cross-track and depth rates there); AD leaves ~1e-19 of round-off in them.
    C = np.array(lin.C, dtype=float)
    row = C[-1]
    row[np.abs(row) < 1e-12 * max(1.0, float(np.abs(row).max()))] = 0.0
    C[-1] = row + 0.0
    return replace(lin, C=C)


@dataclass(frozen=True)
class StraightPath:
    """A straight level path: heading ``beta`` (rad), lateral ``offset`` (m, path-frame y of
    the path, i.e. the path through ``offset * (-sin beta, cos beta)``) and ``depth``
    (m, z down, >= 0). Vehicle ``k`` of a fleet (0 = leader) follows ``offset = k *
    path_spacing``, ``depth = path_depth + k * depth_spacing``."""

    beta: float = 0.0
    offset: float = 0.0
    depth: float = 0.0

    def __post_init__(self) -> None:
        for name, lo, hi in (("beta", -2 * math.pi, 2 * math.pi), ("offset", -1e7, 1e7)):
            value = as_real(getattr(self, name), f"path {name}", lo=lo, hi=hi, error=ModelError)
            object.__setattr__(self, name, value)
        depth = as_real(self.depth, "path depth (m)", error=ModelError)
        if depth < 0:
            raise ModelError(
                f"path depth = {depth:g} m is above the surface (z is down); give a depth >= 0"
            )
        if depth > MAX_DEPTH:
            raise ModelError(f"path depth = {depth:g} m: must be at most {MAX_DEPTH:g} m")
        object.__setattr__(self, "depth", depth)


def _as_path(path: Any) -> StraightPath:
    if isinstance(path, StraightPath):
        return path
    if isinstance(path, Mapping):
        bad = sorted(map(str, set(path) - {"beta", "offset", "depth"}))
        if bad:
            raise InputTypeError(f"unknown path key {bad[0]!r}; a path has beta, offset, depth")
        return StraightPath(**path)
    raise InputTypeError(
        f"path must be a StraightPath or a mapping with beta, offset, depth, got {describe(path)}"
    )


def path_coordinates(model_states: Any, x_plant: Any, path: Any) -> dict[str, np.ndarray]:
    """The path coordinates of 6DOF plant states: what the 3D fleet's states measure.

    Parameters
    ----------
    model_states : sequence of str
        The plant's state names (must include ``u v w p q r x y z phi theta psi``).
    x_plant : array_like
        One state vector ``(n,)`` or a batch ``(N, n)`` in that order.
    path : StraightPath or mapping
        The vehicle's path (``beta``, ``offset``, ``depth``), or a sequence of ``N``
        of them for a batch (one per vehicle).

    Returns
    -------
    dict of str -> numpy.ndarray
        ``u v w p q r phi theta`` (copied), ``theta_p = psi - beta`` wrapped to
        ``[-pi, pi)``, ``d_perp = [Rz(beta)^T p]_y - offset``, ``d_z = z - depth`` and
        ``s = [Rz(beta)^T p]_x`` (the along-track position; the formation error
        ``e_x = s_0 - s_i - desired_distance`` is built from it). Scalars for one
        vector, ``(N,)`` arrays for a batch. Stack
        ``[out[n] for n in symform.symbolic.path_following.PATH_STATES_3D]`` to get a
        vehicle's block of the fleet state (less the trim).

    Raises
    ------
    InputTypeError
        Wrong types, a state vector of the wrong length, non-finite values.
    ModelError
        A needed state is missing, or a path is invalid (e.g. above the surface).
    """
    from symform.symbolic.path_following import PATH_STATES_3D

    if isinstance(model_states, str) or not hasattr(model_states, "__iter__"):
        raise InputTypeError(f"model_states must be a list of state names, got "
                             f"{describe(model_states)}")
    names = [str(n) for n in model_states]
    needed = [n for n in PATH_STATES_3D[:8] + ("x", "y", "z", "psi") if n not in names]
    if needed:
        raise ModelError(f"plant states {names} lack {needed}; path_coordinates needs the 12 "
                         "states of a 6DOF vehicle")
    X = as_real_array(x_plant, "x_plant", shape=None, error=InputTypeError)
    single = X.ndim == 1
    X = np.atleast_2d(X)
    if X.ndim != 2 or X.shape[1] != len(names):
        raise InputTypeError(f"x_plant must have {len(names)} entries per vehicle (one per "
                             f"state), got shape {np.shape(x_plant)}")
    if isinstance(path, (StraightPath, Mapping)) or isinstance(path, (str, bytes)) or \
            not hasattr(path, "__iter__"):
        paths = [_as_path(path)] * X.shape[0]
    else:
        paths = [_as_path(p) for p in path]
        if len(paths) != X.shape[0]:
            raise InputTypeError(f"{len(paths)} paths for {X.shape[0]} state vectors; give "
                                 "one path per vehicle")
    beta = np.array([p.beta for p in paths])
    offset = np.array([p.offset for p in paths])
    depth = np.array([p.depth for p in paths])
    col = {n: X[:, names.index(n)] for n in names}
    cb, sb = np.cos(beta), np.sin(beta)
    out = {n: col[n].copy() for n in PATH_STATES_3D[:8]}
    out["theta_p"] = (col["psi"] - beta + np.pi) % (2 * np.pi) - np.pi
    out["d_perp"] = -col["x"] * sb + col["y"] * cb - offset
    out["d_z"] = col["z"] - depth
    out["s"] = col["x"] * cb + col["y"] * sb
    return {k: (float(v[0]) if single else v) for k, v in out.items()}
