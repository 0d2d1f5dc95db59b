"""Integrators for the stacked fleet: fixed-step RK4, compiled Dormand-Prince, CVODES, SciPy.

The whole fleet is one system ``X_dot = F(X)``, ``X`` of shape ``(nx, N)``, every back
end evaluating the same per-vehicle guidance law
(:attr:`symform.sim.guidance.HybridGuidance.law`). Each back end has its own module:

* ``rk4`` (:mod:`symform.sim.rk4`): classical fixed-step RK4 as one CasADi function
  (the fleet's closed loop as a single SX expression, ``mapaccum`` over the steps
  between two outputs);
* ``rk4-numpy`` (:mod:`symform.sim.rk4`): the same RK4 over stacked NumPy arrays;
* ``dopri5`` (:mod:`symform.sim.dopri5`): adaptive Dormand-Prince 5(4) (solve_ivp's
  RK45 pair and step control) whose whole step is fused per vehicle and compiled to C;
* ``cvodes`` (:mod:`symform.sim.ivp`): CasADi's CVODES (Adams, functional iteration);
* ``scipy`` (:mod:`symform.sim.ivp`): ``scipy.integrate.solve_ivp`` (RK45).

The adaptive methods need several times fewer right-hand-side evaluations than RK4 at
``dt = 0.05`` s for the same accuracy (the saturations' kinks cost RK4 its order, and
after the transient the steps grow); measurements are in ``benchmarks/RESULTS.md``.
Hence ``method="auto"`` (:func:`symform.sim.simulate`): ``rk4`` for small fleets
(``--dt`` is the step, runs repeat step for step), ``scipy`` for large ones.

Every integrator switches the communication flag at ``comm_loss_at`` (landing a
step or a segment on it where the method is adaptive) and stops at the first
non-finite or overflowing state, reporting the time of divergence instead of
raising a floating-point error.

This module gathers the back ends under their historical names.
"""

from __future__ import annotations

from symform.sim.dopri5 import Dopri5Step, integrate_dopri5
from symform.sim.ivp import integrate_casadi, integrate_scipy
from symform.sim.rk4 import integrate_rk4, integrate_rk4_casadi
from symform.sim.trajectory import MAX_CHUNK, OVERFLOW, Trajectory, output_grid

__all__ = ["Trajectory", "integrate_rk4", "integrate_rk4_casadi", "integrate_casadi",
           "integrate_scipy", "integrate_dopri5", "Dopri5Step", "METHODS", "MAX_CHUNK",
           "OVERFLOW", "output_grid"]

METHODS = ("rk4", "rk4-numpy", "dopri5", "cvodes", "scipy")
