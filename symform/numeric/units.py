"""Units of the built-in vehicle forms' inputs, for messages that quote a bound.

Input bounds are stored in the model's unit (SI): thrust in N, fin angles in rad (a
vehicle file may give them in deg; the loader converts). Messages print angles in rad
and deg so that a number such as ``-0.237365`` is never left without its unit.
"""

from __future__ import annotations

import math

__all__ = ["INPUT_UNITS", "STATE_UNITS", "PITCH_STATES", "input_unit", "state_unit", "quantity"]

#: Model unit of each input name the vehicle forms declare (see symform/vehicles/schema.py).
INPUT_UNITS = {"thrust": "N", "rudder": "rad", "stern_plane": "rad"}
#: Units of the vehicle and path-following state names used by the built-in forms.
STATE_UNITS = {**dict.fromkeys(("u", "v", "w"), "m/s"), **dict.fromkeys(("p", "q", "r"), "rad/s"),
               **dict.fromkeys(("x", "y", "z", "d_perp", "e_x", "e_y", "e_z"), "m"),
               **dict.fromkeys(("phi", "theta", "psi", "theta_p"), "rad")}
#: States whose balance a free flight-path angle (``dive_angle=None``) can change: a
#: residual left in one of them is the vertical plane's, not the surge's.
PITCH_STATES = frozenset({"w", "q", "theta", "z"})


def input_unit(name: str) -> str:
    """The model unit of input ``name`` (``""`` when the form does not declare it)."""
    return INPUT_UNITS.get(name, "")


def state_unit(name: str) -> str:
    """The unit of state ``name`` (``""`` when unknown)."""
    return STATE_UNITS.get(name, "")


def quantity(value: float, unit: str) -> str:
    """``10 N``, ``-0.237365 rad (-13.6 deg)``, or the bare number without a unit."""
    if unit == "rad":
        return f"{value:g} rad ({math.degrees(value):.3g} deg)"
    return f"{value:g} {unit}" if unit else f"{value:g}"
