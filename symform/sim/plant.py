"""The vehicle plant of the simulation: a :class:`~symform.numeric.NumericModel`.

The plant is the numeric layer's model, never a translation of its own: the
right-hand side is the model's compiled ``rhs`` (``casadi.Function`` (x, u) -> x_dot),
the trim is its :meth:`~symform.numeric.NumericModel.trim` and the linearization its
:meth:`~symform.numeric.NumericModel.linearize`. Stacked fleets (states as columns of
an ``(nx, N)`` array) evaluate ``rhs`` mapped over the vehicles with CasADi's
``Function.map``, also when called with NumPy arrays. Inputs are saturated at the
model's ``input_bounds`` (thrust and rudder limits) before they reach ``rhs``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from symform.errors import SimulationError, TrimError

__all__ = ["VehiclePlant", "plant_for", "PLANAR_STATES", "SIX_DOF_STATES", "is_planar"]

#: States a planar (3DOF horizontal-plane) vehicle must have for the path guidance.
PLANAR_STATES = ("u", "v", "r", "psi", "x", "y")

#: States a 6DOF vehicle must have for the 3D path guidance.
SIX_DOF_STATES = ("u", "v", "w", "p", "q", "r", "x", "y", "z", "phi", "theta", "psi")

#: States that mark a model as 6DOF (out-of-plane motion).
_OUT_OF_PLANE = ("w", "p", "q", "phi", "theta", "z")


def is_planar(states) -> bool:
    """True if ``states`` are those of a 3DOF horizontal-plane vehicle (no heave/roll/pitch)."""
    names = set(map(str, states))
    return names.issuperset(PLANAR_STATES) and not names.intersection(_OUT_OF_PLANE)


def _numeric(model, six_dof: bool = False):
    """``model`` as a NumericModel (a SymbolicModel is compiled through the numeric cache)."""
    from symform.numeric import NumericModel
    from symform.symbolic.model import SymbolicModel

    if isinstance(model, NumericModel):
        return model
    if isinstance(model, SymbolicModel):
        needed = SIX_DOF_STATES if six_dof else PLANAR_STATES
        missing = [s for s in needed if s not in model.states]
        if missing:  # refuse before compiling anything
            kind, example = ("3D", "'remus100'") if six_dof else ("planar", "'paper-remus-3dof'")
            raise SimulationError(
                f"vehicle {model.name!r} lacks states {missing} needed for {kind} guidance; "
                f"use a {'6DOF' if six_dof else '3DOF horizontal-plane'} model such as "
                f"{example}"
            )
        return NumericModel(model)
    raise SimulationError(
        f"the plant needs a NumericModel or SymbolicModel, got {type(model).__name__}; "
        "use symform.vehicle(name)"
    )


@dataclass(frozen=True, eq=False)
class VehiclePlant:
    """A vehicle model ready for fleet simulation.

    Parameters
    ----------
    model : NumericModel or SymbolicModel
        A planar vehicle with states including ``u v r psi x y`` (e.g.
        ``symform.vehicle("paper-remus-3dof")``) and inputs with optional
        ``input_bounds``; a SymbolicModel is compiled with ``NumericModel(model)``.
    six_dof : bool
        Accept a 6DOF vehicle (states ``u v w p q r x y z phi theta psi``, for the 3D
        guidance of :mod:`symform.sim.guidance3d`) instead of a planar one.

    Attributes
    ----------
    model : NumericModel
    states, inputs : list of str
        Names in model order.
    lower, upper : numpy.ndarray
        Input saturation limits (``-inf``/``inf`` where the model gives none).
    """

    model: object
    six_dof: bool = False
    states: list[str] = field(init=False)
    inputs: list[str] = field(init=False)
    lower: np.ndarray = field(init=False)
    upper: np.ndarray = field(init=False)
    _mapped: dict = field(init=False, repr=False)

    def __post_init__(self) -> None:
        model = _numeric(self.model, self.six_dof)
        needed = SIX_DOF_STATES if self.six_dof else PLANAR_STATES
        missing = [s for s in needed if s not in model.states]
        if self.six_dof and missing:
            raise SimulationError(
                f"vehicle {model.name!r} lacks states {missing} of a 6DOF vehicle; the 3D "
                "guidance needs u v w p q r x y z phi theta psi"
            )
        if missing:
            raise SimulationError(
                f"vehicle {model.name!r} lacks states {missing} needed for planar guidance; "
                "use a 3DOF horizontal-plane model such as 'paper-remus-3dof'"
            )
        if not self.six_dof and not is_planar(model.states):
            raise SimulationError(
                f"vehicle {model.name!r} is a 6DOF model (states {list(model.states)}); the "
                "planar guidance simulates 3DOF horizontal-plane vehicles such as "
                "'paper-remus-3dof'"
            )
        bounds = model.input_bounds
        lo = [bounds.get(n, (-np.inf, np.inf))[0] for n in model.inputs]
        hi = [bounds.get(n, (-np.inf, np.inf))[1] for n in model.inputs]
        object.__setattr__(self, "model", model)
        object.__setattr__(self, "states", list(model.states))
        object.__setattr__(self, "inputs", list(model.inputs))
        object.__setattr__(self, "lower", np.array(lo, dtype=float))
        object.__setattr__(self, "upper", np.array(hi, dtype=float))
        object.__setattr__(self, "_mapped", {})

    @property
    def name(self) -> str:
        return str(self.model.name)

    @property
    def nx(self) -> int:
        return len(self.states)

    @property
    def nu(self) -> int:
        return len(self.inputs)

    def index(self, name: str) -> int:
        """Row of state ``name`` in stacked state arrays."""
        return self.states.index(name)

    # ---------------------------------------------------------------- numpy
    def saturate(self, U: np.ndarray) -> np.ndarray:
        """Clip stacked inputs ``(nu, N)`` to the model's bounds."""
        return np.clip(U, self.lower[:, None], self.upper[:, None])

    def f(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """``x_dot = f(x, u)`` for stacked states ``(nx, N)`` and (unsaturated) inputs.

        The model's ``rhs`` mapped over the ``N`` columns (one CasADi call).
        """
        X = np.asarray(X, dtype=float)
        n = X.shape[1]
        fun = self._mapped.get(n)
        if fun is None:
            fun = self._mapped[n] = self.model.rhs.map(n)
        return np.array(fun(X, np.asarray(U, dtype=float)))

    # --------------------------------------------------------------- casadi
    @property
    def casadi_rhs(self) -> ca.Function:
        """``casadi.Function`` (x, u) -> x_dot of one vehicle, inputs saturated inside."""
        fun = self._mapped.get("saturated")
        if fun is None:
            x = ca.SX.sym("x", self.nx)
            u = ca.SX.sym("u", self.nu)
            sat = ca.fmin(ca.fmax(u, ca.DM(self.lower)), ca.DM(self.upper))
            fun = ca.Function("vehicle_rhs", [x, u], [self.model.rhs(x, sat)], ["x", "u"],
                              ["x_dot"])
            self._mapped["saturated"] = fun
        return fun

    # ----------------------------------------------------------------- trim
    def trim(self, speed: float) -> tuple[np.ndarray, np.ndarray]:
        """Straight-line trim at forward speed ``speed`` heading along +x.

        :meth:`NumericModel.trim` at ``speed`` (yaw rate 0) within the input bounds.

        Returns
        -------
        (x_trim, u_trim) : numpy.ndarray

        Raises
        ------
        SimulationError
            No trim within the bounds; the message is the numeric layer's, naming the
            active bound.
        """
        try:
            trim = self.model.trim(float(speed))
        except TrimError as exc:
            raise SimulationError(
                f"vehicle {self.name!r} has no straight trim at {float(speed):g} m/s: {exc}"
            ) from None
        return np.asarray(trim.x, dtype=float), np.asarray(trim.u, dtype=float)

    def linearize(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``A = df/dx``, ``B = df/du`` at ``(x, u)`` (:meth:`NumericModel.linearize`)."""
        lin = self.model.linearize((np.asarray(x, dtype=float), np.asarray(u, dtype=float)))
        return np.asarray(lin.A, dtype=float), np.asarray(lin.B, dtype=float)


@lru_cache(maxsize=8)
def plant_for(name: str) -> VehiclePlant:
    """The plant of a registered vehicle (cached per process, e.g. per Dask worker)."""
    import symform

    return VehiclePlant(symform.vehicle(name))
