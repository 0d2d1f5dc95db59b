"""The simulated closed loop, linearized at the formation equilibrium, in the fleet's states.

:func:`closed_loop_linearization` differentiates (CasADi AD) the right-hand side the
integrators run -- :meth:`~symform.sim.guidance.HybridGuidance.casadi_closed_loop`, the
plant's ``rhs`` at the per-vehicle :attr:`~symform.sim.guidance.HybridGuidance.law` --
so that it can be compared with the design's closed loop ``F_c`` (Eq 17): equal to
1e-9 means the simulation applies exactly the designed law.

The map between the coordinates
-------------------------------
The plant's states per vehicle are ``u v r psi x y`` (inertial position); the fleet's
are deviations from the trim ``u v r theta_p d_perp`` plus ``e_x`` for a follower. With
the paths' heading ``beta`` (``c = cos beta``, ``s = sin beta``), vehicle ``i``'s path
offset ``o_i``, its reference ``ref(i)`` and the desired distance ``D``:

* ``u = u_trim + du``, ``v = v_trim + dv``, ``r = r_trim + dr``, ``psi = beta + theta_p``;
* along-track position ``a_i``: 0 for the leader (the dynamics do not depend on the
  fleet's common along-track position), ``a_i = a_ref(i) - D - e_x_i`` for a follower;
* ``x = a c - (d_perp + o) s``, ``y = a s + (d_perp + o) c``.

The fleet's derivatives follow from the plant's: ``d/dt theta_p = psi_dot``,
``d/dt d_perp = -x_dot s + y_dot c`` and ``d/dt e_x_i = a_dot_ref(i) - a_dot_i`` with
``a_dot = x_dot c + y_dot s``. The Jacobian of these fleet derivatives with respect to
the fleet's states, at zero deviation and communication on, is the result.

A 6DOF fleet (:mod:`symform.sim.guidance3d`) maps the same way, through the path
coordinates of :func:`symform.fleet.vehicle.path_coordinates`: per vehicle the fleet has
``u v w p q r phi theta theta_p d_perp d_z`` (deviations from that vehicle's trim) plus
``e_x``; ``psi = beta + theta_p_trim + theta_p``, ``z = z_path + d_z`` and the rows of
``theta_p``, ``d_perp``, ``d_z`` are ``psi_dot``, ``-x_dot s + y_dot c`` and ``z_dot``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from symform.errors import SimulationError

__all__ = ["ClosedLoopLinearization", "closed_loop_linearization"]

_BODY = ("u", "v", "r")


@dataclass(frozen=True)
class ClosedLoopLinearization:
    """The simulated closed loop linearized at the formation equilibrium.

    Attributes
    ----------
    A : numpy.ndarray
        ``(n, n)`` dense Jacobian in the order of :attr:`state_names`.
    state_names : list of str
        The fleet's state names (``spec.fleet().state_names``).
    leader_speed_feedforward : bool
        Whether the simulated law had the leader-speed feedforward.
    """

    A: np.ndarray
    state_names: list[str]
    leader_speed_feedforward: bool


def _split(name: str) -> tuple[str, int]:
    base, _, index = str(name).rpartition("_")
    if not base or not index.isdigit():
        raise SimulationError(f"fleet state {name!r} is not '<state>_<vehicle>'; cannot map it "
                              "onto the simulation's states")
    return base, int(index)


def closed_loop_linearization(spec, *, leader_speed_feedforward: bool | None = None
                              ) -> ClosedLoopLinearization:
    """AD Jacobian of the simulated fleet closed loop at the formation equilibrium.

    Parameters
    ----------
    spec : symform.fleet.spec.FleetSpec
        A planar or 6DOF fleet spec (the guidance of :func:`symform.sim.guidance_for_spec`).
    leader_speed_feedforward : bool, optional
        Override the spec's ``leader_speed_feedforward`` (default: the spec's, else off).

    Returns
    -------
    ClosedLoopLinearization
        ``.A`` in the fleet's state order (``.state_names == spec.fleet().state_names``),
        to compare with ``spec.design().closed_loop.Fc``.

    Raises
    ------
    SimulationError
        A spec the simulation refuses, or a fleet state with no counterpart in the
        simulation.
    """
    from symform.sim.simulate import guidance_for_spec

    guidance, _ = guidance_for_spec(spec)
    if leader_speed_feedforward is not None:
        guidance = replace(guidance, leader_speed_feedforward=bool(leader_speed_feedforward))
    names = list(spec.fleet().state_names)
    A = _jacobian(guidance, names)
    return ClosedLoopLinearization(A=A, state_names=names,
                                   leader_speed_feedforward=guidance.leader_speed_feedforward)


def _jacobian(g, names: list[str]) -> np.ndarray:
    """AD Jacobian of the fleet closed loop of guidance ``g`` in the fleet's coordinates.

    The fleet's states (``names``: body velocities, the heading relative to the path
    ``theta_p``, the cross-track error ``d_perp``, for 6DOF fleets the depth error ``d_z``
    and each follower's ``e_x``) are mapped to the plant states of every vehicle around the
    formation equilibrium: the along-track position of vehicle ``i`` is its reference's
    minus the desired distance minus ``e_x_i``; ``x, y`` follow from along-track and lateral
    position on the path of heading ``beta``. The simulated right-hand side (the same law
    the integrators use) is differentiated there by CasADi and read back in the fleet's
    coordinates (``e_x_dot`` = the reference's along-track speed minus the vehicle's).
    """
    p = g.plant
    n = g.n_vehicles
    six_dof = hasattr(g, "path_depth")
    if six_dof:
        from symform.sim.guidance3d import PATH_STATES

        body = PATH_STATES[:8]  # u v w p q r phi theta, each around its own trim

        def trim(i: int, b: str) -> float:
            return g.path_trim[i, body.index(b)]

        def heading_trim(i: int) -> float:
            return g.path_trim[i, 8]
    else:
        body = _BODY

        def trim(i: int, b: str) -> float:
            return g.trim_of(i)[0][p.index(b)]

        def heading_trim(i: int) -> float:
            return 0.0
    known = body + ("theta_p", "d_perp", "e_x") + (("d_z",) if six_dof else ())
    xi = ca.SX.sym("xi", len(names))
    where: dict[tuple[str, int], int] = {}
    for k, name in enumerate(names):
        base, i = _split(name)
        base = "e_x" if base.startswith("e_x") else base
        if i >= n or base not in known:
            raise SimulationError(f"fleet state {name!r} has no counterpart in the simulated "
                                  f"fleet of {n} {'6DOF' if six_dof else 'planar'} vehicles")
        where[(base, i)] = k

    def state(base: str, i: int):
        k = where.get((base, i))
        return 0.0 if k is None else xi[k]

    cb, sb = float(np.cos(g.path_heading)), float(np.sin(g.path_heading))
    along: list = []
    columns = []
    for i in range(n):
        ref = int(g.reference[i])
        if ref == i:
            a = ca.SX(0.0)
        else:
            if ref >= i:
                raise SimulationError("a vehicle's reference must come before it in the fleet")
            a = along[ref] - g.desired_distance - state("e_x", i)
        along.append(a)
        lateral = state("d_perp", i) + g.path_offset[i]
        z = [ca.SX(0.0)] * p.nx
        for b in body:
            z[p.index(b)] = trim(i, b) + state(b, i)
        z[p.index("psi")] = g.path_heading + heading_trim(i) + state("theta_p", i)
        z[p.index("x")] = a * cb - lateral * sb
        z[p.index("y")] = a * sb + lateral * cb
        if six_dof:
            z[p.index("z")] = g.path_depth[i] + state("d_z", i)
        columns.append(ca.vertcat(*z))
    Zdot = g.casadi_closed_loop()(ca.horzcat(*columns), 1.0)
    a_dot = [Zdot[p.index("x"), i] * cb + Zdot[p.index("y"), i] * sb for i in range(n)]
    rows = []
    for name in names:
        base, i = _split(name)
        base = "e_x" if base.startswith("e_x") else base
        if base in body:
            rows.append(Zdot[p.index(base), i])
        elif base == "theta_p":
            rows.append(Zdot[p.index("psi"), i])
        elif base == "d_perp":
            rows.append(-Zdot[p.index("x"), i] * sb + Zdot[p.index("y"), i] * cb)
        elif base == "d_z":
            rows.append(Zdot[p.index("z"), i])
        else:
            rows.append(a_dot[int(g.reference[i])] - a_dot[i])
    jac = ca.Function("closed_loop_jacobian", [xi], [ca.jacobian(ca.vertcat(*rows), xi)])
    return np.array(jac(np.zeros(len(names))), dtype=float)
