"""Random initial conditions of the fleet inside a documented envelope.

Each vehicle starts at trim speed (``v = r = 0``), displaced from its nominal slot
(on its own search path; the leader at along-track 0, follower ``i`` at
``-desired_distance`` behind its reference) by independent uniform draws:

* cross-track offset in ``[-cross_track, +cross_track]`` (default 20 m),
* along-track offset in ``[-along_track, +along_track]`` (default 20 m),
* heading error in ``[-heading_deg, +heading_deg]`` (default 60 deg),
* for a 6DOF fleet also a depth offset in ``[-depth, +depth]`` (default 5 m, kept
  below the surface).

The draws come from ``numpy.random.default_rng(seed)`` in a fixed order (leader
first; per vehicle: cross, along, heading, and depth for 6DOF), so a seed fixes the run.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from symform.errors import SimulationError
from symform.sim.guidance import HybridGuidance

__all__ = ["InitialEnvelope", "sample_initial_state", "initial_state"]


@dataclass(frozen=True)
class InitialEnvelope:
    """Half-widths of the uniform initial-condition envelope."""

    cross_track: float = 20.0
    along_track: float = 20.0
    heading_deg: float = 60.0
    depth: float = 5.0

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not np.isfinite(value) or value < 0:
                raise SimulationError(
                    f"initial envelope {name} = {value} must be a finite number >= 0"
                )
        if self.heading_deg > 180:
            raise SimulationError(
                f"initial heading envelope {self.heading_deg} deg exceeds 180 deg; use <= 180"
            )

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def slots(guidance: HybridGuidance) -> np.ndarray:
    """Nominal along-track position of every vehicle (leader at 0)."""
    s = np.zeros(guidance.n_vehicles)
    for i in range(1, guidance.n_vehicles):
        s[i] = s[guidance.reference[i]] - guidance.desired_distance
    return s


def initial_state(guidance: HybridGuidance, cross: np.ndarray, along: np.ndarray,
                  heading: np.ndarray) -> np.ndarray:
    """Stacked state ``(nx, N)`` from per-vehicle offsets (m, m, rad) from the slots."""
    p = guidance.plant
    n = guidance.n_vehicles
    X = (np.repeat(guidance.trim_state[:, None], n, axis=1) if not guidance.heterogeneous
         else np.array(guidance.vehicle_trims[:, :p.nx].T))  # each vehicle at its own trim
    s = slots(guidance) + np.asarray(along, dtype=float)
    c = guidance.path_offset + np.asarray(cross, dtype=float)
    b = guidance.path_heading
    X[p.index("x")] = s * np.cos(b) - c * np.sin(b)
    X[p.index("y")] = s * np.sin(b) + c * np.cos(b)
    X[p.index("psi")] = b + np.asarray(heading, dtype=float)
    return X


def sample_initial_state(guidance: HybridGuidance, envelope: InitialEnvelope,
                         seed: int) -> np.ndarray:
    """A random stacked initial state ``(nx, N)`` drawn inside ``envelope``."""
    rng = np.random.default_rng(seed)
    n = guidance.n_vehicles
    if hasattr(guidance, "path_depth"):  # 6DOF: a depth offset too, never above the surface
        draws = rng.uniform(-1.0, 1.0, size=(n, 4))
        depth = np.maximum(draws[:, 3] * envelope.depth, -guidance.path_depth)
        return guidance.initial_state(cross=draws[:, 0] * envelope.cross_track,
                                      along=draws[:, 1] * envelope.along_track, depth=depth,
                                      heading=np.radians(draws[:, 2] * envelope.heading_deg))
    draws = rng.uniform(-1.0, 1.0, size=(n, 3))
    return initial_state(
        guidance,
        cross=draws[:, 0] * envelope.cross_track,
        along=draws[:, 1] * envelope.along_track,
        heading=np.radians(draws[:, 2] * envelope.heading_deg),
    )
