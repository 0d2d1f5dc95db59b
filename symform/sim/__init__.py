"""symform sim layer: nonlinear fleet simulation and Monte Carlo sweeps.

* :func:`simulate_spec` - the paper's Section IV simulation (Figs 2 and 3) of a
  :class:`symform.fleet.spec.FleetSpec` from a seeded random initial condition.
* :func:`simulate` - the same with explicit guidance (models, gains, paths) and
  initial states.
* :func:`simulate_spec_structured` / :func:`simulate_structured` - large fleets, leader
  first and followers in chunks (Dask workers optional), reduced per vehicle; over a
  realistic link (:class:`BroadcastLink`: rate, delay, packet loss) too, and
  :func:`broadcast_sweep` over rate x loss.
* :func:`run_sweep` - Monte Carlo runs on Dask with a resumable on-disk store.
* :func:`closed_loop_linearization` - the simulated closed loop's AD Jacobian at the
  formation equilibrium in the fleet's states (equal to the design's ``F_c``).
* :func:`region_of_attraction` - fraction converged over a grid of initial
  cross-track offsets and heading errors, with and without guidance saturation.
* 6DOF fleets (``spec.is_6dof``) simulate under the 3D guidance of
  :mod:`symform.sim.guidance3d` (:class:`Guidance3D`); :func:`region_of_attraction_6dof`
  maps lateral offset x heading and depth x pitch, :func:`six_dof_example` runs the
  report's seeded 6DOF example.
"""

from symform.sim.broadcast import BroadcastLink
from symform.sim.guidance import HybridGuidance
from symform.sim.guidance3d import Guidance3D
from symform.sim.initial import InitialEnvelope, initial_state, sample_initial_state
from symform.sim.linearization import ClosedLoopLinearization, closed_loop_linearization
from symform.sim.plant import VehiclePlant, plant_for
from symform.sim.result import SimulationResult
from symform.sim.roa import RegionOfAttraction, region_of_attraction
from symform.sim.simulate import guidance_for_spec, simulate, simulate_spec
from symform.sim.six_dof import RegionOfAttraction6DOF, region_of_attraction_6dof, six_dof_example
from symform.sim.structured import (
    StructuredResult,
    broadcast_sweep,
    simulate_spec_structured,
    simulate_structured,
)
from symform.sim.sweep import RunParams, SweepResult, run_sweep, sweep_parameters

__all__ = [
    "simulate_spec",
    "simulate",
    "guidance_for_spec",
    "SimulationResult",
    "HybridGuidance",
    "Guidance3D",
    "region_of_attraction_6dof",
    "RegionOfAttraction6DOF",
    "six_dof_example",
    "VehiclePlant",
    "plant_for",
    "InitialEnvelope",
    "initial_state",
    "sample_initial_state",
    "run_sweep",
    "sweep_parameters",
    "RunParams",
    "SweepResult",
    "region_of_attraction",
    "RegionOfAttraction",
    "closed_loop_linearization",
    "ClosedLoopLinearization",
    "simulate_structured",
    "simulate_spec_structured",
    "StructuredResult",
    "BroadcastLink",
    "broadcast_sweep",
]
