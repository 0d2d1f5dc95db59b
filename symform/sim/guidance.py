"""Hybrid leader-follower guidance (paper Section IV, Fig 1) for stacked fleets.

Every vehicle follows its own straight search path (paths parallel, heading
``beta``, ``path_spacing`` apart) using the path-following errors of Eq 20-23:
the heading error ``theta_p = wrap(psi - beta)`` and the cross-track distance
``d_perp``. The leader broadcasts its inertial position; a follower turns it into its
along-track formation error (Eq 9, x-component)

    e_x = (s_ref - desired_distance) - s_i,

``s`` being the along-track coordinate, so ``e_x > 0`` means the follower is
*behind* its desired slot (the paper's Fig 3 convention, and ``e_dot = u_0 - u_i``
as in Eq 26). Each vehicle applies its decentralized LQR gain (Eq 28 ff.,
``mu = mu_trim + K zeta``) to the deviations from the trim
``zeta = (u - u_trim, v - v_trim, r - r_trim, theta_p, d_perp, e_x)``, nothing more:
linearized at the formation equilibrium, the simulated closed loop is the design's
``F_c`` (:func:`symform.sim.closed_loop_linearization`, checked to 1e-9 by the tests).
With ``leader_speed_feedforward`` (the spec's ``[design]`` key of that name, default
off) a follower's speed deviation is measured from its reference's speed instead,
``u_i - u_ref``, as a design with that option assumes.

The law is written once, as one per-vehicle CasADi function
(:attr:`HybridGuidance.law`: the vehicle's state, its reference's state, its
parameters and the communication flag -> the commanded inputs), and every back end
evaluates it: the NumPy closed loop and :meth:`HybridGuidance.control` (that function
mapped over the vehicles), the CasADi RK4 and CVODES (its SX expression), the compiled
Dormand-Prince step and ``solve_ivp``.

Guidance saturation (keeping the linear design inside its region of attraction)
---------------------------------------------------------------------------------
Fed the raw errors, the linear LQR with a saturated rudder has a small region of
attraction: from 20 m off the path the ``K d_perp`` term keeps the rudder at its
limit and the vehicle circles. As in line-of-sight guidance, the fed-back
cross-track and along-track errors are clipped:

* ``d_perp`` is clipped to ``+-d_max``. With ``d_perp`` frozen at ``d_max`` the
  linear closed loop settles at a constant heading error, the *approach angle*;
  ``d_max`` is chosen so that this angle is ``approach_angle`` (default 30 deg),
  so far from the path every vehicle steers towards it at that angle, and within
  ``d_max`` of it the unmodified LQR acts.
* ``e_x`` is clipped to ``+-e_max``, chosen so that a frozen ``e_max`` changes
  the steady speed by ``speed_margin`` (default 0.3 m/s): far from its slot a
  follower closes in at trim speed +- that margin instead of saturating thrust.
* ``theta_p`` is wrapped to ``(-pi, pi]``, so a vehicle never turns the long way.

Both limits come from the closed-loop steady state of the linearized vehicle
(``-(A + B K_zeta)^-1 B K_d``), so they follow any gain or vehicle, not numbers
typed for one design. Inside both limits the guidance applies exactly the designed
linear law.

Communication loss: from ``comm_loss_at`` on, a follower drops the formation-error
feedback (``e_x`` term; and the leader-speed feedforward, when that option is on) and
keeps following its own path.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

from symform.errors import SimulationError
from symform.fleet.guidance_limits import DEVIATION_STATES
from symform.fleet.guidance_limits import gain_columns as _gain_columns
from symform.fleet.guidance_limits import planar_limits as _limits
from symform.numeric.compiled import jit_options
from symform.sim.plant import VehiclePlant

__all__ = ["HybridGuidance", "CompiledClosedLoop", "DEVIATION_STATES", "wrap_angle"]


#: Stand-in for an infinite limit inside the compiled law (``fmin``/``fmax`` bounds).
_NO_LIMIT = 1e300


@dataclass(frozen=True, eq=False)
class HybridGuidance:
    """Guidance and decentralized control law of a whole fleet (vehicle 0 = leader).

    Parameters
    ----------
    plant : VehiclePlant
        The (shared) vehicle model.
    speed : float
        Trim speed (m/s).
    trim_state, trim_input : numpy.ndarray
        Straight-line trim of ``plant`` at ``speed``.
    gains : numpy.ndarray
        ``(N, nu, 6)`` gains on :data:`DEVIATION_STATES` per vehicle (the leader's
        ``e_x`` column is zero).
    reference : numpy.ndarray
        ``(N,)`` index of the vehicle each one keeps its distance to (the leader for
        the star topology, the predecessor for a chain); the leader refers to itself.
    desired_distance : float
        Along-track distance behind the reference (m).
    path_offset : numpy.ndarray
        ``(N,)`` lateral offset of each vehicle's search path (m).
    path_heading : float
        Direction ``beta`` of the (parallel) paths (rad).
    cross_track_limit, along_track_limit : numpy.ndarray
        ``(N,)`` saturation of the fed-back ``d_perp`` and ``e_x`` (``inf``: none).
    approach_angle, speed_margin : float
        The values the limits were derived from (for reports).
    leader_speed_feedforward : bool
        Measure a follower's speed deviation from its reference's speed (``u_i - u_ref``)
        instead of from the trim (default: the designed law, ``u_i - u_trim``).
    plants, vehicle_trims, model_index : optional
        A heterogeneous fleet (``[[followers]]`` of other models or speeds): the distinct
        plants (same states and inputs as ``plant``, the leader's), each vehicle's trim
        ``(N, nx + nu)`` (state, then input) and the index of its plant. ``None``: every
        vehicle is ``plant`` at ``trim_state``, ``trim_input``.
    """

    plant: VehiclePlant
    speed: float
    trim_state: np.ndarray
    trim_input: np.ndarray
    gains: np.ndarray
    reference: np.ndarray
    desired_distance: float
    path_offset: np.ndarray
    path_heading: float = 0.0
    cross_track_limit: np.ndarray = field(default=None)  # type: ignore[assignment]
    along_track_limit: np.ndarray = field(default=None)  # type: ignore[assignment]
    approach_angle: float | None = None
    speed_margin: float | None = None
    leader_speed_feedforward: bool = False
    plants: tuple = ()
    vehicle_trims: np.ndarray | None = None
    model_index: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = self.n_vehicles
        for name in ("cross_track_limit", "along_track_limit"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.full(n, np.inf))

    @property
    def n_vehicles(self) -> int:
        return int(self.gains.shape[0])

    @property
    def heterogeneous(self) -> bool:
        """Whether the vehicles have their own trims (and possibly models)."""
        return self.vehicle_trims is not None

    def trim_of(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """``(trim state, trim input)`` of vehicle ``i``."""
        if self.vehicle_trims is None:
            return self.trim_state, self.trim_input
        nx = self.plant.nx
        return self.vehicle_trims[i, :nx], self.vehicle_trims[i, nx:]

    @property
    def follower_mask(self) -> np.ndarray:
        return (self.reference != np.arange(self.n_vehicles)).astype(float)

    def info(self, per_vehicle: bool = True) -> dict[str, Any]:
        """The guidance's limits and setup, as a result's ``guidance`` entry reports them.

        ``per_vehicle`` adds per-vehicle lists where the fleet has them (6DOF path depths);
        the planar entry has none.
        """
        from symform.sim.result import rounded

        n = self.n_vehicles
        return {
            "saturated": self.saturated,
            "approach_angle_deg": rounded(None if self.approach_angle is None
                                          else np.degrees(self.approach_angle)),
            "speed_margin": rounded(self.speed_margin),
            "cross_track_limit": [rounded(v) for v in self.cross_track_limit[:2]],
            "along_track_limit": rounded(self.along_track_limit[1]) if n > 1 else None,
            "desired_distance": rounded(self.desired_distance),
            "path_spacing": rounded(self.path_offset[1] if n > 1 else 0.0),
            "speed": rounded(self.speed),
            "trim_input": [rounded(v) for v in self.trim_input],
            **({"vehicle_speeds": [rounded(self.trim_of(i)[0][self.plant.index("u")])
                                   for i in range(n)]} if self.heterogeneous else {}),
        }

    @property
    def saturated(self) -> bool:
        return bool(np.isfinite(self.cross_track_limit).any())

    # ------------------------------------------------------------ building
    @classmethod
    def build(
        cls,
        plant: VehiclePlant,
        speed: float,
        leader_gain: np.ndarray,
        follower_gains: Sequence[np.ndarray],
        *,
        desired_distance: float = 10.0,
        path_spacing: float = 40.0,
        topology: str = "star",
        path_heading: float = 0.0,
        saturate: bool = True,
        approach_angle_deg: float = 30.0,
        speed_margin: float = 0.3,
        leader_states: Sequence[str] | None = None,
        follower_states: Sequence[str] | None = None,
        leader_speed_feedforward: bool = False,
        vehicles: Sequence[tuple[VehiclePlant, float]] | None = None,
    ) -> HybridGuidance:
        """Guidance for a leader and ``len(follower_gains)`` followers.

        Follower ``i`` (1-based) follows the path ``i * path_spacing`` to the side
        of the leader's. ``saturate=False`` feeds back the raw errors (the plain
        linear law, kept for the region-of-attraction comparison).
        ``leader_speed_feedforward`` as the class parameter (default off).
        ``vehicles`` (a heterogeneous fleet): ``(plant, trim speed)`` of every vehicle,
        leader first (default: every vehicle is ``plant`` at ``speed``).
        """
        if topology not in ("star", "chain"):
            raise SimulationError(f"unknown topology {topology!r}; use 'star' or 'chain'")
        if approach_angle_deg <= 0 or approach_angle_deg >= 90:
            raise SimulationError(
                f"approach angle {approach_angle_deg} deg is outside (0, 90); choose e.g. 30"
            )
        if speed_margin <= 0:
            raise SimulationError(f"speed margin {speed_margin} must be positive, e.g. 0.3")
        n_f = len(follower_gains)
        trim_x, trim_u = plant.trim(speed)
        gains = np.stack(
            [_gain_columns(leader_gain, leader_states)]
            + [_gain_columns(K, follower_states) for K in follower_gains]
        )
        if gains.shape[1] != plant.nu:
            raise SimulationError(
                f"gains have {gains.shape[1]} rows but {plant.name!r} has {plant.nu} inputs"
            )
        gains[0, :, DEVIATION_STATES.index("e_x")] = 0.0
        n = n_f + 1
        reference = np.zeros(n, dtype=int)
        if topology == "chain":
            reference[1:] = np.arange(n_f)
        hetero = _vehicle_trims(plant, vehicles, n)
        d_lim = np.full(n, np.inf)
        e_lim = np.full(n, np.inf)
        if saturate:
            cache: dict[bytes, tuple[float, float]] = {}
            lins: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
            for i in range(n):
                p_i = plant if hetero is None else hetero[0][int(hetero[2][i])]
                x_i, u_i = ((trim_x, trim_u) if hetero is None else
                            (hetero[1][i, :plant.nx], hetero[1][i, plant.nx:]))
                lin_key = (str(id(p_i)).encode() + x_i.tobytes() + u_i.tobytes())
                if lin_key not in lins:
                    lins[lin_key] = _planar_linearization(p_i, x_i, u_i)
                key = lin_key + gains[i].tobytes()
                if key not in cache:
                    cache[key] = _limits(*lins[lin_key], gains[i],
                                         np.radians(approach_angle_deg), speed_margin)
                d_lim[i], e_lim[i] = cache[key]
            e_lim[0] = np.inf
        extra = ({} if hetero is None else
                 {"plants": hetero[0], "vehicle_trims": hetero[1], "model_index": hetero[2]})
        return cls(**extra,
            plant=plant, speed=float(speed), trim_state=trim_x, trim_input=trim_u, gains=gains,
            reference=reference, desired_distance=float(desired_distance),
            path_offset=np.arange(n) * float(path_spacing), path_heading=float(path_heading),
            cross_track_limit=d_lim, along_track_limit=e_lim,
            approach_angle=float(np.radians(approach_angle_deg)) if saturate else None,
            speed_margin=float(speed_margin) if saturate else None,
            leader_speed_feedforward=bool(leader_speed_feedforward),
        )

    # ---------------------------------------------------------------- errors
    def path_errors(self, X):
        """Along-track position ``s``, cross-track ``d_perp`` and ``theta_p`` (Eq 20, 22).

        NumPy, vehicles on the last axis of ``X`` (``(nx, N)`` or ``(nx, T, N)``).
        """
        p = self.plant
        x, y, psi = X[p.index("x")], X[p.index("y")], X[p.index("psi")]
        cb, sb = np.cos(self.path_heading), np.sin(self.path_heading)
        along = x * cb + y * sb
        cross = -x * sb + y * cb - self.path_offset
        return along, cross, wrap_angle(psi - self.path_heading)

    def formation_error(self, along):
        """Along-track formation error ``e_x`` (positive = behind the desired slot)."""
        ref = along[..., self.reference]
        return (ref - self.desired_distance - along) * self.follower_mask

    # ------------------------------------------------------------ the law
    @property
    def parameters(self) -> np.ndarray:
        """``(n_par, N)`` per-vehicle constants of :attr:`law`: gains, path offset, limits,
        follower flag."""
        e_lim = np.where(np.isfinite(self.along_track_limit), self.along_track_limit, _NO_LIMIT)
        d_lim = np.where(np.isfinite(self.cross_track_limit), self.cross_track_limit, _NO_LIMIT)
        gains = np.stack([self.gains[i].ravel(order="F") for i in range(self.n_vehicles)],
                         axis=1)
        rows = [gains, self.path_offset, d_lim, e_lim, self.follower_mask]
        if self.heterogeneous:
            # each vehicle's trim, its reference's trim speed (the feedforward) and plant
            iu = self.plant.index("u")
            rows += [self.vehicle_trims.T, self.vehicle_trims[self.reference, iu],
                     np.asarray(self.model_index, dtype=float)]
        return np.vstack(rows)

    @cached_property
    def law(self) -> ca.Function:
        """The guidance law of one vehicle, written once: an SX ``casadi.Function``.

        ``(x, x_ref, par, comm) -> mu``: the vehicle's state, its reference vehicle's
        state (the broadcast; unused by the leader), its column of :attr:`parameters`
        and the communication flag (1 received, 0 lost) to the commanded inputs
        ``mu = mu_trim + K zeta`` (before saturation), with

        ``zeta = (u - u_trim, v - v_trim, r - r_trim, wrap(psi - beta),
        clip(d_perp, +-d_max), comm * clip(e_x, +-e_max))``

        and, with :attr:`leader_speed_feedforward`, ``u - u_trim`` replaced by
        ``u - u_trim - comm * (u_ref - u_trim)`` for a follower.
        """
        p = self.plant
        nu, nx = p.nu, p.nx
        x = ca.SX.sym("x", nx)
        xr = ca.SX.sym("x_ref", nx)
        base = nu * 6 + 4
        par = ca.SX.sym("par", base + (nx + nu + 2 if self.heterogeneous else 0))
        comm = ca.SX.sym("comm")
        K = ca.reshape(par[: nu * 6], nu, 6)
        offset, d_lim, e_lim, mask = (par[nu * 6 + k] for k in range(4))
        iu, iv, ir, ipsi, ix, iy = (p.index(n) for n in ("u", "v", "r", "psi", "x", "y"))
        if self.heterogeneous:  # the vehicle's own trim, from its parameters
            trim_x, trim_u = par[base: base + nx], par[base + nx: base + nx + nu]
            u_ref_trim = par[base + nx + nu]
        else:
            trim_x, trim_u = self.trim_state, ca.DM(self.trim_input)
            u_ref_trim = self.trim_state[iu]
        cb, sb = np.cos(self.path_heading), np.sin(self.path_heading)
        along = x[ix] * cb + x[iy] * sb
        cross = x[iy] * cb - x[ix] * sb - offset
        e = (xr[ix] * cb + xr[iy] * sb - self.desired_distance - along) * mask
        du = x[iu] - trim_x[iu]
        if self.leader_speed_feedforward:
            du = du - comm * mask * (xr[iu] - u_ref_trim)
        zeta = ca.vertcat(
            du,
            x[iv] - trim_x[iv],
            x[ir] - trim_x[ir],
            wrap_angle(x[ipsi] - self.path_heading),
            ca.fmin(ca.fmax(cross, -d_lim), d_lim),
            comm * ca.fmin(ca.fmax(e, -e_lim), e_lim),
        )
        mu = trim_u + ca.mtimes(K, zeta)
        return ca.Function("guidance_law", [x, xr, par, comm], [mu],
                           ["x", "x_ref", "par", "comm"], ["mu"])

    @cached_property
    def vehicle_closed_loop(self) -> ca.Function:
        """``(x, x_ref, par, comm) -> x_dot`` of one vehicle: the plant's ``rhs`` at the
        saturated :attr:`law` (SX)."""
        args = [ca.SX.sym(self.law.name_in(i), self.law.sparsity_in(i)) for i in range(4)]
        xdot = self.vehicle_rhs(args[0], self.law(*args), args[2])
        return ca.Function("vehicle_closed_loop", args, [xdot],
                           ["x", "x_ref", "par", "comm"], ["x_dot"])

    def vehicle_rhs(self, x, mu, par):
        """One vehicle's saturated plant ``rhs`` at the commanded ``mu`` (SX); ``par`` is
        its column of :attr:`parameters` (a heterogeneous fleet: its last entry picks the
        plant, every plant evaluated and one selected)."""
        if len(self.plants) <= 1:
            return (self.plants[0] if self.plants else self.plant).casadi_rhs(x, mu)
        branches = [p.casadi_rhs(x, mu) for p in self.plants]
        return ca.conditional(par[par.numel() - 1], branches, branches[0])

    def control(self, X, comm=1.0) -> np.ndarray:
        """Commanded inputs ``(nu, N)`` (before saturation) for stacked states ``X``.

        :attr:`law` mapped over the vehicles (one CasADi call per sample). ``comm`` is 1
        while the leader's broadcast is received and 0 after the loss. ``X`` may also be
        ``(nx, T, N)`` (a trajectory) and ``comm`` a ``(T, 1)`` array: the inputs are
        then ``(nu, T, N)``.
        """
        X = np.asarray(X, dtype=float)
        nx, n, nu = X.shape[0], X.shape[-1], self.plant.nu
        lead = X.shape[1:-1]
        m = int(np.prod(lead, dtype=int))
        samples = np.ascontiguousarray(np.moveaxis(X.reshape(nx, m, n), 1, 0))  # (m, nx, N)
        flags = np.broadcast_to(np.asarray(comm, dtype=float), lead + (1,)).reshape(m)
        out = np.empty((m, nu, n))
        loop = self.__dict__.get("numpy_closed_loop")
        if loop is not None and loop.compiled:  # built already: its C also returns mu
            for k in range(m):
                loop.inputs(samples[k], flags[k], out[k])
        else:  # the law alone on the VM (no compile for a short run)
            buf, evaluate, flag = self._fleet_law
            for k in range(m):
                flag[0] = flags[k]
                buf.set_arg(0, memoryview(samples[k]))
                buf.set_res(0, memoryview(out[k]))
                evaluate()
        return np.moveaxis(out, 0, 1).reshape((nu,) + lead + (n,))

    @cached_property
    def _fleet_law(self):
        """:attr:`law` mapped over the fleet on C-order ``(nx, N)`` states, as a buffer."""
        p, n = self.plant, self.n_vehicles
        x = ca.MX.sym("x", p.nx * n)
        comm = ca.MX.sym("comm")
        X = ca.reshape(x, n, p.nx).T
        mu = self.law.map(n, "serial")(X, X[:, [int(i) for i in self.reference]],
                                       ca.DM(self.parameters), comm)
        fun = ca.Function("fleet_law", [x, comm], [ca.vec(mu.T)])
        buf, evaluate = fun.buffer()
        flag = np.zeros(1)
        buf.set_arg(1, memoryview(flag))
        return buf, evaluate, flag

    # ------------------------------------------------------------ back ends
    def closed_loop(self, X: np.ndarray, comm: float = 1.0) -> np.ndarray:
        """``X_dot`` of the whole fleet (NumPy, stacked ``(nx, N)``), inputs saturated.

        :meth:`casadi_flat_closed_loop` (the same law) evaluated through a zero-copy
        buffer, compiled to C when a compiler is available: the right-hand side of the
        NumPy RK4 and of ``solve_ivp``.
        """
        return self.numpy_closed_loop(X, comm)

    @cached_property
    def numpy_closed_loop(self) -> CompiledClosedLoop:
        """:class:`CompiledClosedLoop` of this fleet: compiled C if possible, else the VM."""
        try:
            return CompiledClosedLoop(self, jit=True)
        except RuntimeError:  # the compiler failed: the same function on the VM
            return CompiledClosedLoop(self, jit=False)

    @cached_property
    def compiled_closed_loop(self) -> CompiledClosedLoop | None:
        """:meth:`closed_loop` compiled to C, or ``None`` when no C compiler works.

        One vehicle's law (SX) mapped over the fleet and generated as C by CasADi's
        JIT (:func:`symform.numeric.compiled.jit_options`: ``$CC``, no FMA contraction,
        so it rounds like the VM), called through a zero-copy buffer on NumPy arrays.
        """
        loop = self.numpy_closed_loop
        return loop if loop.compiled else None

    def casadi_flat_closed_loop(self, jit: bool = False, *, with_inputs: bool = False
                                ) -> ca.Function:
        """The closed loop on flat states in NumPy's C order: ``x = X.ravel()``.

        An MX ``casadi.Function`` (x (nx N,), comm) -> x_dot (nx N,):
        :attr:`vehicle_closed_loop` mapped over the fleet, each vehicle reading its
        reference's state by index, so the expression does not grow with N (``jit``:
        the per-vehicle function compiled to C). ``with_inputs``: a second output, the
        commanded inputs ``mu`` (nu N,) of :attr:`law` in C order. The building block of
        :class:`CompiledClosedLoop`.
        """
        p = self.plant
        n = self.n_vehicles
        fleet = _fleet_io(self, with_inputs, jit)
        x = ca.MX.sym("x", p.nx * n)
        comm = ca.MX.sym("comm")
        X = ca.reshape(x, n, p.nx).T
        ref = X[:, [int(i) for i in self.reference]]
        res = fleet(X, ref, ca.DM(self.parameters), comm)
        res = res if isinstance(res, (list, tuple)) else [res]
        return ca.Function("fleet_closed_loop_flat", [x, comm], [ca.vec(r.T) for r in res],
                           ["x", "comm"], ["x_dot", "mu"][: len(res)])

    def casadi_closed_loop(self) -> ca.Function:
        """The closed loop as one SX ``casadi.Function`` (X (nx, N), comm) -> X_dot.

        :attr:`vehicle_closed_loop` inlined for every vehicle (the CasADi RK4 and CVODES
        back ends); its expression grows with the fleet.
        """
        p = self.plant
        n = self.n_vehicles
        X = ca.SX.sym("X", p.nx, n)
        comm = ca.SX.sym("comm")
        ref = X[:, [int(i) for i in self.reference]]
        Xdot = self.vehicle_closed_loop.map(n)(X, ref, ca.DM(self.parameters), comm)
        return ca.Function("fleet_closed_loop", [X, comm], [Xdot], ["X", "comm"], ["X_dot"])

    @cached_property
    def casadi_closed_loop_cached(self) -> ca.Function:
        """:meth:`casadi_closed_loop`, built once per guidance."""
        return self.casadi_closed_loop()

    @cached_property
    def rk4_chunk_cache(self) -> dict:
        """Built CasADi RK4 chunk functions of this fleet, per ``(h, every)``."""
        return {}

    @cached_property
    def compiled_dopri5(self):
        """The fleet's Dormand-Prince step compiled to C
        (:class:`symform.sim.dopri5.Dopri5Step`), or ``None`` without a C compiler."""
        from symform.sim.dopri5 import Dopri5Step

        options = jit_options()
        if not options:
            return None
        shape = (self.n_vehicles, self.plant.nx)  # vehicle-major flat states
        try:
            return Dopri5Step(self.vehicle_closed_loop, self.parameters, self.reference,
                              lambda y, comm: self.closed_loop(y.reshape(shape).T, comm).T.ravel(),
                              options=options)
        except RuntimeError:
            return None


class CompiledClosedLoop:
    """``(X, comm) -> X_dot`` of a whole fleet on NumPy arrays, through a zero-copy buffer.

    :meth:`HybridGuidance.casadi_flat_closed_loop` compiled to C (``jit`` and a compiler
    available, see :func:`symform.numeric.compiled.jit_options`) or on CasADi's virtual
    machine. The state is passed in NumPy's C order (``X.ravel()``, one row per state),
    which the CasADi function reads as ``reshape(x, N, nx).T``; arguments and result
    are bound by ``Function.buffer`` (no copies).
    """

    def __init__(self, guidance: HybridGuidance, jit: bool = True) -> None:
        self.shape = (guidance.plant.nx, guidance.n_vehicles)
        self.compiled = bool(jit and jit_options())
        self.function = guidance.casadi_flat_closed_loop(jit=self.compiled, with_inputs=True)
        flat = self.function
        self._buffer, self._eval = self.function.buffer()
        self._comm = np.zeros(1)
        self._buffer.set_arg(1, memoryview(self._comm))
        self._mu = np.empty(guidance.plant.nu * guidance.n_vehicles)
        self._xdot = np.empty(flat.size1_in(0))
        self._buffer.set_res(1, memoryview(self._mu))

    def flat(self, y: np.ndarray, comm: float, out: np.ndarray | None = None) -> np.ndarray:
        """``X_dot.ravel()`` for ``y = X.ravel()`` (C-contiguous float64)."""
        y = np.ascontiguousarray(y, dtype=float)
        out = np.empty_like(y) if out is None else out
        self._comm[0] = comm
        self._buffer.set_arg(0, memoryview(y))
        self._buffer.set_res(0, memoryview(out))
        self._eval()
        return out

    def inputs(self, X: np.ndarray, comm: float, out: np.ndarray) -> None:
        """The commanded inputs (``(nu, N)``, C order) at ``X`` (``(nx, N)``, C order)."""
        self._buffer.set_res(1, memoryview(out.reshape(-1)))
        try:
            self.flat(X.reshape(-1), comm, self._xdot)
        finally:
            self._buffer.set_res(1, memoryview(self._mu))

    def __call__(self, X: np.ndarray, comm: float = 1.0) -> np.ndarray:
        return self.flat(np.ravel(X), comm).reshape(self.shape)


#: Fleet closed loops compiled in this process, by the hash of the per-vehicle VM function
#: and the fleet size: the parameters and the references' states are inputs, so every
#: fleet of that size with the same vehicle, trim, path heading and desired distance
#: (a benchmark's or a sweep worker's repeated guidances) shares one compiled library.
_COMPILED: dict[str, ca.Function] = {}


def _fleet_io(g: HybridGuidance, with_inputs: bool, jit: bool) -> ca.Function:
    """``(X, X_ref, par, comm) -> X_dot[, mu]`` of the fleet (``(nx, N)`` columns):
    the per-vehicle closed loop mapped serially over the vehicles, compiled with ``jit``
    (the generated C is one loop over the inlined per-vehicle law)."""
    args = [ca.SX.sym(g.law.name_in(i), g.law.sparsity_in(i)) for i in range(4)]
    mu = g.law(*args)
    outs = [g.vehicle_rhs(args[0], mu, args[2])] + ([mu] if with_inputs else [])
    vehicle = ca.Function("vehicle_closed_loop_io", args, outs)
    mapped = vehicle.map(g.n_vehicles, "serial")
    options = jit_options() if jit else {}
    if not options:
        return mapped
    digest = hashlib.sha256(vehicle.serialize().encode()).hexdigest()
    key = f"{digest}-{g.n_vehicles}-{sorted(options.items())!r}"
    fun = _COMPILED.get(key)
    if fun is None:
        margs = [ca.MX.sym(mapped.name_in(i), mapped.sparsity_in(i)) for i in range(4)]
        fun = ca.Function(f"fleet_closed_loop_{digest[:16]}_{g.n_vehicles}", margs,
                          mapped.call(margs), options)
        _COMPILED[key] = fun
    return fun


def wrap_angle(angle):
    """``angle`` wrapped to ``(-pi, pi]`` (NumPy arrays or CasADi expressions)."""
    floor = ca.floor if isinstance(angle, (ca.SX, ca.MX)) else np.floor
    return angle + 2.0 * np.pi * floor((np.pi - angle) / (2.0 * np.pi))


def _vehicle_trims(plant: VehiclePlant, vehicles, n: int):
    """``(plants, trims (N, nx + nu), model index (N,))`` of a heterogeneous fleet, or
    ``None`` when ``vehicles`` is ``None``."""
    if vehicles is None:
        return None
    vehicles = list(vehicles)
    if len(vehicles) != n:
        raise SimulationError(f"{len(vehicles)} (plant, speed) pairs for {n} vehicles; give "
                              "one per vehicle, leader first")
    plants: list[VehiclePlant] = []
    index = np.zeros(n, dtype=int)
    trims = np.zeros((n, plant.nx + plant.nu))
    for i, (p_i, speed) in enumerate(vehicles):
        if tuple(p_i.states) != tuple(plant.states) or tuple(p_i.inputs) != tuple(plant.inputs):
            raise SimulationError(
                f"vehicle {i} ({p_i.name!r}) has states {list(p_i.states)} and inputs "
                f"{list(p_i.inputs)}, the leader ({plant.name!r}) {list(plant.states)} and "
                f"{list(plant.inputs)}; a planar fleet needs one state and input layout")
        for k, q in enumerate(plants):
            if q is p_i:
                index[i] = k
                break
        else:
            index[i] = len(plants)
            plants.append(p_i)
        x_i, u_i = p_i.trim(float(speed))
        trims[i] = np.concatenate([x_i, u_i])
    return tuple(plants), trims, index


def _planar_linearization(plant: VehiclePlant, x: np.ndarray, u: np.ndarray):
    """``A, B`` of ``[u v r psi]`` at the trim (the numeric layer's linearization)."""
    A, B = plant.linearize(x, u)
    idx = [plant.index(n) for n in ("u", "v", "r", "psi")]
    return A[np.ix_(idx, idx)], B[idx, :]
