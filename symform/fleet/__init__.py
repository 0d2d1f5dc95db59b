"""symform fleet layer: n-vehicle leader-follower systems (paper Section III).

* :class:`Fleet` - assembly of F, G, H (Eq 12-14) for star, chain or custom topologies.
* :func:`design` - decentralized LQR (Eq 28 ff.) -> :class:`Design` with the closed loop
  :class:`ClosedLoopFleet` (Eq 17) and its eigenvalues by blocks (Eq 18).
* :func:`fixed_modes` - decentralized fixed modes, three independent methods.
* :class:`FleetSpec` (in :mod:`symform.fleet.spec`) - the TOML fleet spec; building from it
  (vehicles, fleet, design) is :mod:`symform.fleet.build`.
* :func:`augment_path_following`, :func:`augment_formation_error`,
  :func:`paper_leader_follower` (in :mod:`symform.fleet.vehicle`) - the linear vehicles of
  Eq 20-27, trimmed and linearized by the numeric layer.
"""

from __future__ import annotations

from symform.fleet.assembly import TOPOLOGIES, Fleet
from symform.fleet.blocks import FollowerBlock, VehicleBlock
from symform.fleet.fixed_modes import FixedModes, fixed_modes
from symform.fleet.lqr import ClosedLoopFleet, Design, design, lqr_gain, weight_matrix
from symform.fleet.spec import FleetSpec
from symform.fleet.vehicle import (
    FollowerModel,
    augment_formation_error,
    augment_path_following,
    paper_leader_follower,
)

__all__ = [
    "Fleet",
    "TOPOLOGIES",
    "VehicleBlock",
    "FollowerBlock",
    "design",
    "lqr_gain",
    "weight_matrix",
    "Design",
    "ClosedLoopFleet",
    "fixed_modes",
    "FixedModes",
    "FleetSpec",
    "FollowerModel",
    "augment_path_following",
    "augment_formation_error",
    "paper_leader_follower",
]
