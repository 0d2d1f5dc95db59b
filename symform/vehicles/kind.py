"""What kind of vehicle a model is, read from its state and input names.

The names follow the convention of ``docs/architecture.md`` (``u v w p q r`` body
velocities, ``phi theta psi`` attitude, ``x y z`` position), so the kind is a property
of the model, never of its file name: a user's copy of a built-in vehicle is treated
like the built-in. Every function takes anything with ``.states`` (and ``.inputs``):
a :class:`~symform.symbolic.SymbolicModel`, a numeric model or a linear model.
"""

from __future__ import annotations

from typing import Any

from symform.errors import InputTypeError

__all__ = ["is_six_dof", "is_planar", "has_stern_plane", "degrees_of_freedom",
           "SIX_DOF_STATES", "PLANAR_STATES", "STERN_PLANE"]

#: States only a 6DOF model has (heave, roll and pitch rates).
SIX_DOF_STATES = ("w", "p", "q")
#: States of a horizontal-plane (3DOF) model: surge, sway, yaw rate.
PLANAR_STATES = ("u", "v", "r")
#: Name of the input that steers in the vertical plane.
STERN_PLANE = "stern_plane"


def _names(model: Any, attr: str) -> set[str]:
    names = getattr(model, attr, None)
    if names is None or isinstance(names, str):
        raise InputTypeError(
            f"expected a vehicle model with a list of {attr}, got {type(model).__name__}"
        )
    return {str(n) for n in names}


def is_six_dof(model: Any) -> bool:
    """Whether ``model`` has the 6DOF body velocities (``w``, ``p``, ``q``).

    Parameters
    ----------
    model : object with ``states``
        A symbolic, numeric or linear vehicle model.

    Returns
    -------
    bool
    """
    return set(SIX_DOF_STATES) <= _names(model, "states")


def is_planar(model: Any) -> bool:
    """Whether ``model`` is a horizontal-plane model: ``u v r`` and none of ``w p q``."""
    states = _names(model, "states")
    return set(PLANAR_STATES) <= states and not states & set(SIX_DOF_STATES)


def has_stern_plane(model: Any) -> bool:
    """Whether ``model`` has a stern-plane input (depth control)."""
    return STERN_PLANE in _names(model, "inputs")


def degrees_of_freedom(model: Any) -> int:
    """6 for a 6DOF model, else 3."""
    return 6 if is_six_dof(model) else 3
