"""Hybrid leader-follower guidance in 3D for fleets of 6DOF vehicles (issue 12).

Every vehicle follows its own straight level path (heading ``beta``, lateral offset
``o_i`` and depth ``z_i``, :func:`symform.fleet.build.paths`). Its state in path
coordinates is :func:`symform.fleet.vehicle.path_coordinates` of the 12 plant states:
``u v w p q r phi theta`` plus the heading to the path ``theta_p = wrap(psi - beta)``, the
horizontal cross-track error ``d_perp`` and the depth error ``d_z = z - z_i``. A follower
adds the along-track formation error ``e_x = s_ref - s_i - desired_distance``. Each
vehicle applies its decentralized LQR gain to the deviations from its own trim,

    mu = mu_trim + K zeta,   zeta = (path states - trim path states, e_x),

nothing more (``leader_speed_feedforward`` as in the planar guidance), so linearized at
the formation equilibrium the simulated loop is the design's ``F_c``
(:func:`symform.sim.closed_loop_linearization`, to 1e-9).

Guidance limits (the planar idea in 3D)
---------------------------------------
The fed-back ``d_perp``, ``d_z`` and ``e_x`` are clipped, limits derived from the
linearized closed loop of each vehicle (:func:`limits_3d`):

* ``d_perp`` to ``+-d_max``: with ``d_perp`` frozen at ``d_max`` the rest of the linear
  loop settles at a constant cross-track speed; ``d_max`` makes it ``U sin(approach_angle)``
  (default 30 deg), so far from the path a vehicle approaches it at that angle;
* ``d_z`` to ``+-z_max``: likewise the frozen-depth-error steady climb or dive rate is
  ``U sin(dive_angle)`` (default 10 deg), keeping the pitch bounded far from the depth;
* ``e_x`` to ``+-e_max``: a frozen ``e_max`` changes the steady speed by ``speed_margin``
  (default 0.3 m/s).

``theta_p`` is fed back as ``wrap(psi - beta - theta_p_trim)``: a vehicle never turns the
long way. Inside the limits the law is exactly the designed one. A heterogeneous fleet
(``[[followers]]`` mixing models and trims) gives every vehicle its own model, trim and
gain; the per-vehicle right-hand side picks the vehicle's model by an index parameter.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

from symform.errors import SimulationError
from symform.sim.guidance import _NO_LIMIT, HybridGuidance, wrap_angle
from symform.sim.plant import VehiclePlant

__all__ = ["Guidance3D", "PATH_STATES", "GAIN_STATES", "guidance_for_spec_3d", "limits_3d"]

#: Path-following states of a 6DOF vehicle (the fleet's per-vehicle block).
PATH_STATES = ("u", "v", "w", "p", "q", "r", "phi", "theta", "theta_p", "d_perp", "d_z")
#: Columns of the per-vehicle gains: the path states, then the formation error.
GAIN_STATES = PATH_STATES + ("e_x",)
_BODY = PATH_STATES[:8]
_NP = len(PATH_STATES)
_NG = len(GAIN_STATES)


def _gain_columns(gain: np.ndarray, states: Sequence[str]) -> np.ndarray:
    gain = np.asarray(gain, dtype=float)
    out = np.zeros((gain.shape[0], _NG))
    for j, name in enumerate(states):
        name = "e_x" if str(name).startswith("e_x") else str(name)
        if name not in GAIN_STATES:
            raise SimulationError(f"gain column {name!r} is not one of {list(GAIN_STATES)}; "
                                  "the 3D guidance needs gains on the 3D path-following states")
        out[:, GAIN_STATES.index(name)] = gain[:, j]
    return out


def limits_3d(A: np.ndarray, B: np.ndarray, K: np.ndarray, speed: float, approach_angle: float,
              dive_angle: float, speed_margin: float) -> tuple[float, float, float]:
    """``(d_max, z_max, e_max)`` from frozen-error steady states of the linear loop.

    ``A, B`` are the vehicle's path-following linearization (states :data:`PATH_STATES`),
    ``K`` its gain on :data:`GAIN_STATES`. Freezing ``d_perp`` (``d_z``) and dropping it
    from the state, the rest settles at ``x_ss = -(A_r + B_r K_r)^-1 B_r K_d``; its
    cross-track (depth) rate ``A[d, r] x_ss`` per metre of frozen error sets the limit
    to ``speed sin(angle) / |rate|``. ``e_max``: a frozen ``e_x`` in the full loop
    changes ``u`` by ``speed_margin``.
    """
    out = []
    for frozen, angle in ((PATH_STATES.index("d_perp"), approach_angle),
                          (PATH_STATES.index("d_z"), dive_angle)):
        keep = [k for k in range(_NP) if k != frozen]
        closed = A[np.ix_(keep, keep)] + B[keep] @ K[:, keep]
        try:
            x_ss = -np.linalg.solve(closed, B[keep] @ K[:, frozen])
        except np.linalg.LinAlgError:
            raise SimulationError("the gain leaves the path loop singular; cannot derive the "
                                  "guidance limits (use saturate=False)") from None
        rate = abs(float(A[frozen, keep] @ x_ss + A[frozen, frozen]))
        out.append(speed * np.sin(angle) / rate if rate > 1e-12 else np.inf)
    try:
        per_e = -np.linalg.solve(A + B @ K[:, :_NP], B @ K[:, _NP])
    except np.linalg.LinAlgError:
        raise SimulationError("the gain leaves the closed loop singular; cannot derive the "
                              "along-track limit (use saturate=False)") from None
    out.append(speed_margin / abs(per_e[0]) if abs(per_e[0]) > 1e-12 else np.inf)
    return float(out[0]), float(out[1]), float(out[2])


@dataclass(frozen=True, eq=False)
class Guidance3D(HybridGuidance):
    """Guidance and decentralized control law of a fleet of 6DOF vehicles (0 = leader).

    Extends :class:`~symform.sim.guidance.HybridGuidance` (whose back ends it shares:
    they evaluate :attr:`law` and :meth:`vehicle_rhs`). ``plant`` is the leader's;
    ``trim_state``/``trim_input`` its plant trim.

    Parameters
    ----------
    plants : tuple of VehiclePlant
        The distinct vehicle models of the fleet (``plants[0] is plant``).
    model_index : numpy.ndarray
        ``(N,)`` index into ``plants`` of each vehicle.
    path_trim : numpy.ndarray
        ``(N, 11)`` each vehicle's trim in :data:`PATH_STATES`.
    input_trim : numpy.ndarray
        ``(N, nu)`` each vehicle's trim input.
    path_depth, depth_limit : numpy.ndarray
        ``(N,)`` depth of each path (m, z down) and the clip of the fed-back ``d_z``.
    dive_angle : float or None
        The climb/dive angle ``depth_limit`` was derived from (rad).
    """

    plants: tuple = ()
    model_index: np.ndarray = field(default=None)  # type: ignore[assignment]
    path_trim: np.ndarray = field(default=None)  # type: ignore[assignment]
    input_trim: np.ndarray = field(default=None)  # type: ignore[assignment]
    path_depth: np.ndarray = field(default=None)  # type: ignore[assignment]
    depth_limit: np.ndarray = field(default=None)  # type: ignore[assignment]
    dive_angle: float | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        n = self.n_vehicles
        if not self.plants:
            object.__setattr__(self, "plants", (self.plant,))
        if self.model_index is None:
            object.__setattr__(self, "model_index", np.zeros(n, dtype=int))
        if self.depth_limit is None:
            object.__setattr__(self, "depth_limit", np.full(n, np.inf))
        if self.path_depth is None:
            object.__setattr__(self, "path_depth", np.zeros(n))

    #: ``method="auto"`` from :data:`~symform.sim.simulate.AUTO_ADAPTIVE_FROM` vehicles:
    #: the compiled Dormand-Prince step (``solve_ivp`` without a C compiler), 7x faster
    #: than ``solve_ivp`` on the stacked RHS for 1,000 REMUS 100 (bench_sim_6dof.py).
    large_fleet_method = "dopri5"

    @property
    def saturated(self) -> bool:
        return bool(np.isfinite(self.cross_track_limit).any()
                    or np.isfinite(self.depth_limit).any())

    def info(self, per_vehicle: bool = True) -> dict[str, Any]:
        """:meth:`HybridGuidance.info` plus the depth limits, the paths' depths and the
        models (``per_vehicle``: also every vehicle's path depth, ``path_depth_all``)."""
        from symform.sim.result import rounded

        info = super().info()
        info.update(
            dive_angle_deg=rounded(None if self.dive_angle is None
                                   else np.degrees(self.dive_angle)),
            depth_limit=[rounded(v) for v in self.depth_limit[:2]],
            path_depth=[rounded(v) for v in self.path_depth[:2]],
            models=[pl.name for pl in self.plants])
        if per_vehicle:
            info["path_depth_all"] = [rounded(v) for v in self.path_depth]
        return info

    @property
    def lower(self) -> np.ndarray:
        """``(nu, N)`` lower input bounds of each vehicle."""
        return np.stack([self.plants[k].lower for k in self.model_index], axis=1)

    @property
    def upper(self) -> np.ndarray:
        """``(nu, N)`` upper input bounds of each vehicle."""
        return np.stack([self.plants[k].upper for k in self.model_index], axis=1)

    def saturate(self, U: np.ndarray) -> np.ndarray:
        """Clip inputs ``(nu, ..., N)`` to each vehicle's bounds."""
        shape = (U.shape[0],) + (1,) * (U.ndim - 2) + (U.shape[-1],)
        return np.clip(U, self.lower.reshape(shape), self.upper.reshape(shape))

    # ---------------------------------------------------------------- errors
    def path_errors(self, X):
        """Along-track ``s``, cross-track ``d_perp`` and ``theta_p`` (vehicles last)."""
        along, cross, theta, _ = self.path_errors_3d(X)
        return along, cross, theta

    def path_errors_3d(self, X):
        """``s, d_perp, theta_p, d_z`` of stacked states ``(nx, N)`` or ``(nx, T, N)``."""
        p = self.plant
        along, cross, theta = super().path_errors(X)
        return along, cross, theta, X[p.index("z")] - self.path_depth

    # ------------------------------------------------------------ the law
    @property
    def parameters(self) -> np.ndarray:
        """``(n_par, N)``: gains, trims, the reference's trim speed, path, limits, flags."""
        n = self.n_vehicles

        def finite(a):
            return np.where(np.isfinite(a), a, _NO_LIMIT)

        gains = np.stack([self.gains[i].ravel(order="F") for i in range(n)], axis=1)
        u_ref = self.path_trim[self.reference, 0]
        return np.vstack([gains, self.path_trim.T, self.input_trim.T, u_ref, self.path_offset,
                          self.path_depth, finite(self.cross_track_limit),
                          finite(self.depth_limit), finite(self.along_track_limit),
                          self.follower_mask, self.model_index.astype(float)])

    @cached_property
    def law(self) -> ca.Function:
        """One vehicle's law ``(x, x_ref, par, comm) -> mu`` (SX, before saturation).

        ``zeta = (body states - trim, wrap(psi - beta - theta_p_trim), clip(d_perp),
        clip(d_z), comm * clip(e_x))``, ``mu = mu_trim + K zeta``; with the feedforward a
        follower's ``u`` deviation is ``u - u_trim - comm (u_ref - u_ref_trim)``.
        """
        p = self.plant
        nu = p.nu
        x = ca.SX.sym("x", p.nx)
        xr = ca.SX.sym("x_ref", p.nx)
        npar = nu * _NG + _NP + nu + 8
        par = ca.SX.sym("par", npar)
        comm = ca.SX.sym("comm")
        K = ca.reshape(par[: nu * _NG], nu, _NG)
        k = nu * _NG
        trim = par[k: k + _NP]
        u_trim = par[k + _NP: k + _NP + nu]
        u_ref, offset, depth, d_lim, z_lim, e_lim, mask = (
            par[k + _NP + nu + j] for j in range(7))
        ix, iy, iz, ipsi = (p.index(n) for n in ("x", "y", "z", "psi"))
        cb, sb = np.cos(self.path_heading), np.sin(self.path_heading)
        along = x[ix] * cb + x[iy] * sb
        cross = x[iy] * cb - x[ix] * sb - offset
        e = (xr[ix] * cb + xr[iy] * sb - self.desired_distance - along) * mask
        body = [x[p.index(n)] - trim[j] for j, n in enumerate(_BODY)]
        if self.leader_speed_feedforward:
            body[0] = body[0] - comm * mask * (xr[p.index("u")] - u_ref)
        zeta = ca.vertcat(
            *body,
            wrap_angle(x[ipsi] - self.path_heading - trim[8]),
            ca.fmin(ca.fmax(cross, -d_lim), d_lim),
            ca.fmin(ca.fmax(x[iz] - depth, -z_lim), z_lim),
            comm * ca.fmin(ca.fmax(e, -e_lim), e_lim),
        )
        mu = u_trim + ca.mtimes(K, zeta)
        return ca.Function("guidance_law_3d", [x, xr, par, comm], [mu],
                           ["x", "x_ref", "par", "comm"], ["mu"])

    def vehicle_rhs(self, x, mu, par):
        """The vehicle's saturated ``rhs`` at ``mu``; its model picked by ``par``'s last
        entry in a heterogeneous fleet (all models evaluated, one selected)."""
        if len(self.plants) == 1:
            return self.plant.casadi_rhs(x, mu)
        branches = [p.casadi_rhs(x, mu) for p in self.plants]
        return ca.conditional(par[par.numel() - 1], branches, branches[0])

    # ------------------------------------------------------------ states
    def equilibrium(self) -> np.ndarray:
        """``(nx, N)`` plant states of the formation equilibrium (every vehicle on its
        path, at its trim, at its slot)."""
        return self.initial_state(np.zeros(self.n_vehicles), np.zeros(self.n_vehicles),
                                  np.zeros(self.n_vehicles), np.zeros(self.n_vehicles))

    def slots(self) -> np.ndarray:
        """Nominal along-track position of every vehicle (leader at 0)."""
        s = np.zeros(self.n_vehicles)
        for i in range(1, self.n_vehicles):
            s[i] = s[int(self.reference[i])] - self.desired_distance
        return s

    def initial_state(self, cross, along, depth, heading, pitch=None) -> np.ndarray:
        """Plant states ``(nx, N)`` at trim, displaced from the equilibrium by ``cross``,
        ``along`` and ``depth`` (m), ``heading`` (rad, added to the trim heading to the
        path) and ``pitch`` (rad, added to the trim pitch)."""
        p, n = self.plant, self.n_vehicles
        X = np.zeros((p.nx, n))
        for j, name in enumerate(_BODY):
            X[p.index(name)] = self.path_trim[:, j]
        if pitch is not None:
            X[p.index("theta")] += np.asarray(pitch, dtype=float)
        s = self.slots() + np.asarray(along, dtype=float)
        c = self.path_offset + np.asarray(cross, dtype=float)
        b = self.path_heading
        X[p.index("x")] = s * np.cos(b) - c * np.sin(b)
        X[p.index("y")] = s * np.sin(b) + c * np.cos(b)
        X[p.index("z")] = self.path_depth + np.asarray(depth, dtype=float)
        X[p.index("psi")] = b + self.path_trim[:, 8] + np.asarray(heading, dtype=float)
        return X


def _models_of(spec) -> list:
    """The symbolic model of every vehicle of ``spec`` (leader first)."""
    from symform.fleet import build

    models = [spec.vehicle_model]
    if not spec.follower_specs:
        return models * (spec.followers + 1)
    loaded: dict[str, Any] = {spec.model: spec.vehicle_model}
    for k, entry in enumerate(spec.follower_specs):
        name = entry.get("model", spec.model)
        if name not in loaded:
            loaded[name] = build.load_vehicle(name, f"{spec.where()}[[followers]] entry "
                                                    f"{k + 1}: ")
        models.extend([loaded[name]] * int(entry["count"]))
    return models


def _linear(model):
    return getattr(model, "vehicle", model)


def guidance_for_spec_3d(spec, *, saturate: bool = True, approach_angle_deg: float = 30.0,
                         dive_angle_deg: float = 10.0, speed_margin: float = 0.3
                         ) -> tuple[Guidance3D, dict[str, Any]]:
    """Plants, trims, design and 3D guidance of a 6DOF fleet spec.

    Each vehicle's gain is its design gain times its output matrix (``K_i C_i``), on
    the fleet block's named states; its trim is its linear model's (the path model's
    trim, the one the design linearized at); its path is ``spec.paths[i]``.

    Raises
    ------
    SimulationError
        A fleet whose vehicles do not share the 12 plant states and inputs, or limits
        that cannot be derived.
    """
    from symform.sim.simulate import _design_info

    for name, value in (("approach angle", approach_angle_deg), ("dive angle", dive_angle_deg)):
        if not 0 < value < 90:
            raise SimulationError(f"{name} {value} deg is outside (0, 90); choose e.g. 30")
    if speed_margin <= 0:
        raise SimulationError(f"speed margin {speed_margin} must be positive, e.g. 0.3")
    design = spec.design()
    fleet = design.fleet
    models = _models_of(spec)
    linear = [_linear(spec.leader_model)] + [_linear(m) for m in spec.follower_models]
    plants: list[VehiclePlant] = []
    index = np.zeros(len(models), dtype=int)
    by_id: dict[int, int] = {}
    for i, model in enumerate(models):
        if id(model) not in by_id:
            plant = VehiclePlant(model, six_dof=True)
            if plants and (plant.states != plants[0].states or plant.inputs != plants[0].inputs):
                raise SimulationError(
                    f"vehicle {plant.name!r} has states {plant.states} and inputs "
                    f"{plant.inputs}, the leader {plants[0].states} and {plants[0].inputs}; "
                    "the 6DOF simulation needs one state and input layout for the fleet"
                )
            by_id[id(model)] = len(plants)
            plants.append(plant)
        index[i] = by_id[id(model)]
    blocks = [fleet.leader] + list(fleet.followers)
    raw = [np.asarray(design.leader_gain, dtype=float)] + [np.asarray(K, dtype=float)
                                                          for K in design.follower_gains]
    gains = np.stack([_gain_columns(K @ np.asarray(b.C, dtype=float),
                                    tuple(b.states) + tuple(getattr(b, "error_names", ())))
                      for K, b in zip(raw, blocks)])
    gains[0, :, _NG - 1] = 0.0
    path_trim = np.stack([np.asarray(m.trim.x, dtype=float) for m in linear])
    input_trim = np.stack([np.asarray(m.trim.u, dtype=float) for m in linear])
    n = len(models)
    reference = np.zeros(n, dtype=int)
    if str(spec.topology) == "chain":
        reference[1:] = np.arange(n - 1)
    paths = spec.paths
    d_lim, z_lim, e_lim = (np.full(n, np.inf) for _ in range(3))
    if saturate:
        cache: dict[tuple, tuple[float, float, float]] = {}
        for i in range(n):
            key = (id(linear[i]), gains[i].tobytes())
            if key not in cache:
                A = np.asarray(linear[i].A, dtype=float)
                B = np.asarray(linear[i].B, dtype=float)
                cache[key] = limits_3d(A, B, gains[i], float(path_trim[i, 0]),
                                       np.radians(approach_angle_deg),
                                       np.radians(dive_angle_deg), speed_margin)
            d_lim[i], z_lim[i], e_lim[i] = cache[key]
        e_lim[0] = np.inf
    leader_plant = plants[0]
    guidance = Guidance3D(
        plant=leader_plant, speed=float(spec.speed), trim_state=np.zeros(leader_plant.nx),
        trim_input=input_trim[0], gains=gains, reference=reference,
        desired_distance=float(spec.desired_distance),
        path_offset=np.array([p.offset for p in paths], dtype=float), path_heading=0.0,
        cross_track_limit=d_lim, along_track_limit=e_lim,
        approach_angle=float(np.radians(approach_angle_deg)) if saturate else None,
        speed_margin=float(speed_margin) if saturate else None,
        leader_speed_feedforward=bool(getattr(spec, "leader_speed_feedforward", False)),
        plants=tuple(plants), model_index=index, path_trim=path_trim, input_trim=input_trim,
        path_depth=np.array([p.depth for p in paths], dtype=float), depth_limit=z_lim,
        dive_angle=float(np.radians(dive_angle_deg)) if saturate else None,
    )
    object.__setattr__(guidance, "trim_state", guidance.equilibrium()[:, 0].copy())
    return guidance, _design_info(design)
