"""The guidance limits of the hybrid leader-follower law, derived from the linear loop.

The simulation (:mod:`symform.sim.guidance`) clips the fed-back cross-track error
``d_perp`` and along-track formation error ``e_x`` so that the linear design stays inside
its region of attraction; the region-of-attraction certificate
(:mod:`symform.certify.region`) must model the same clipping. Both get the limits here, in
the fleet layer they both build on, from the closed-loop steady state of the linearized
vehicle (``-(A + B K_zeta)^-1 B K_d``), so they follow any gain or vehicle.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from symform.errors import SimulationError

__all__ = ["DEVIATION_STATES", "gain_columns", "planar_limits"]

#: Order of the deviation vector the planar gains multiply (Eq 26 state order).
DEVIATION_STATES = ("u", "v", "r", "theta_p", "d_perp", "e_x")


def gain_columns(gain: np.ndarray, states: Sequence[str] | None) -> np.ndarray:
    """Rearrange ``gain`` (nu x n) into the columns of :data:`DEVIATION_STATES`."""
    gain = np.asarray(gain, dtype=float)
    out = np.zeros((gain.shape[0], len(DEVIATION_STATES)))
    if states is None:
        if gain.shape[1] not in (5, 6):
            raise SimulationError(
                f"a gain with {gain.shape[1]} columns does not act on [u v r theta_p d_perp "
                "(e_x)]; give a 2x5 leader gain and 2x6 follower gains"
            )
        out[:, : gain.shape[1]] = gain
        return out
    aliases = {"theta": "theta_p", "e_x0": "e_x", "e_x0i": "e_x", "ex": "e_x"}
    for j, name in enumerate(states):
        name = aliases.get(str(name), str(name))
        name = "e_x" if name.startswith("e_x") else name
        if name not in DEVIATION_STATES:
            raise SimulationError(
                f"gain column {name!r} is not one of {list(DEVIATION_STATES)}; the guidance "
                "needs gains on the path-following states of Eq 24/26"
            )
        out[:, DEVIATION_STATES.index(name)] = gain[:, j]
    return out


def planar_limits(A, B, K, approach_angle: float, speed_margin: float) -> tuple[float, float]:
    """Cross- and along-track limits ``(d_max, e_max)`` of a planar vehicle.

    ``d_max``: with ``d_perp`` frozen at it, the linear loop ``(A, B)`` of ``[u v r psi]``
    under gain ``K`` (columns :data:`DEVIATION_STATES`) settles at the heading error
    ``approach_angle`` (rad); ``e_max``: a frozen ``e_x`` changes the steady speed by
    ``speed_margin`` (m/s). ``inf`` where the gain does not couple them.
    """
    K4 = K[:, :4]
    closed = A + B @ K4
    try:
        per_d = -np.linalg.solve(closed, B @ K[:, 4])
        per_e = -np.linalg.solve(closed, B @ K[:, 5])
    except np.linalg.LinAlgError:
        raise SimulationError(
            "the gain leaves the heading loop singular; cannot derive the guidance limits "
            "(use saturate=False or a stabilizing gain)"
        ) from None
    d_lim = approach_angle / abs(per_d[3]) if abs(per_d[3]) > 1e-12 else np.inf
    e_lim = speed_margin / abs(per_e[0]) if abs(per_e[0]) > 1e-12 else np.inf
    return float(d_lim), float(e_lim)
