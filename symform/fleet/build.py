"""Building from a validated :class:`~symform.fleet.spec.FleetSpec`: vehicles, fleet, design.

:mod:`symform.fleet.spec` holds the validated data; this module turns it into objects:

1. :func:`load_vehicle` - ``[vehicle] model`` (or a ``[[followers]]`` model) ->
   :class:`~symform.symbolic.SymbolicModel`, errors naming the spec's file and line;
2. :func:`vehicle_models` - the linear leader and follower models at a speed. The kind
   of model decides, read from its states (:func:`symform.vehicles.is_six_dof`), never
   from its name: a horizontal-plane model is augmented with the path-following states
   (Eq 20-24) and the 1-axis formation error (Eq 26-27) by
   :mod:`symform.fleet.vehicle`; a 6DOF model follows a straight level path in 3D
   (states ``u v w p q r phi theta theta_p d_perp d_z``, the along-track position
   dropped) with the along-track error of Eq 11 projected on the path;
3. :func:`fleet` - the assembly of Eq 14;
4. :func:`design` - the decentralized LQR (Eq 28 ff.) with the spec's weights or gains.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from symform._checks import one_line
from symform._files import short_path
from symform.errors import ModelError, SolverError, SpecError, SymformError, TrimError
from symform.fleet.assembly import Fleet
from symform.fleet.vehicle import (
    StraightPath,
    augment_formation_error,
    augment_path_following,
    augment_path_following_3d,
)

if TYPE_CHECKING:
    from symform.fleet.lqr import Design
    from symform.fleet.spec import FleetSpec
    from symform.symbolic import SymbolicModel

__all__ = ["load_vehicle", "vehicle_models", "linear_models", "follower_models", "fleet",
           "weights", "design", "paths"]


def load_vehicle(name: str, where: str = "") -> SymbolicModel:
    """The symbolic model of a vehicle named in a spec.

    Parameters
    ----------
    name : str
        A built-in name or a (checked) ``.toml`` path, as the spec holds it.
    where : str
        Message prefix naming the spec entry (``"fleet.toml line 5: [vehicle] "``).

    Raises
    ------
    SpecError
        The model cannot be loaded: ``<where>model = '<name>': <reason>`` on one line.
    """
    from symform.vehicles import load

    try:
        return load(name)
    except (SymformError, OSError, KeyError) as exc:
        raise SpecError(f"{where}model = {name!r}: {one_line(exc, 300)}") from None


def vehicle_models(model: SymbolicModel, speed: float, leader: Any = None) -> tuple[Any, Any]:
    """``(leader, follower)`` linear models of ``model`` at ``speed`` for the assembly.

    Horizontal-plane model: the path-following linearization (a numeric
    :class:`~symform.numeric.LinearModel`, Eq 24) and its
    :class:`~symform.fleet.vehicle.FollowerModel` with the along-track error (Eq 26-27).
    6DOF model: the 3D path-following linearization
    (:func:`~symform.fleet.vehicle.augment_path_following_3d`) and its follower with the
    along-track error projected on the path.

    Parameters
    ----------
    leader : LinearModel, optional
        The fleet's leader when ``model`` is a (different) follower: a 6DOF follower's
        error then uses the leader's along-track speed at the leader's trim.

    Raises
    ------
    TrimError
        No trim at ``speed`` within the input bounds.
    ModelError
        A 6DOF model without a stern plane (it cannot hold its path depth).
    """
    from symform.vehicles.kind import is_six_dof

    if is_six_dof(model):
        lin = augment_path_following_3d(model, speed)
        return lin, augment_formation_error(lin, axis="x", leader=leader)
    lin = augment_path_following(model, speed)
    return lin, augment_formation_error(lin, axis="x")


def linear_models(spec: FleetSpec) -> tuple[Any, Any]:
    """:func:`vehicle_models` of ``spec``'s ``[vehicle]``; a model that cannot follow a
    path (e.g. a 6DOF vehicle without a stern plane) is a :class:`SpecError` naming the
    spec's file and line."""
    try:
        return vehicle_models(spec.vehicle_model, spec.speed)
    except ModelError as exc:
        raise SpecError(f"{spec.where('vehicle', 'model')}[vehicle] model = {spec.model!r}: "
                        f"{one_line(exc, 300)}") from None
    except TrimError as exc:
        raise TrimError(f"{spec.where('vehicle', 'speed')}[vehicle] speed = {spec.speed:g} "
                        f"m/s is infeasible: {one_line(exc, 400)}") from None


def follower_models(spec: FleetSpec) -> list[Any]:
    """One linear model per follower of ``spec`` (the same object for equal entries).

    Identical followers: ``[spec.follower_model] * spec.followers``. With
    ``[[followers]]`` each entry's model is derived at its own speed, like the leader's.

    Raises
    ------
    SpecError
        A follower's model cannot be loaded, or is 6DOF in a 3DOF fleet (or the reverse).
    """
    from symform.vehicles.kind import is_six_dof

    if not spec.follower_specs:
        return [spec.follower_model] * spec.followers
    out: list[Any] = []
    built: dict[tuple[str, float], Any] = {}
    for k, entry in enumerate(spec.follower_specs):
        entry = {"model": spec.model, "speed": spec.speed, **entry}
        key = (entry["model"], entry["speed"])
        if key not in built:
            where = f"{spec.where()}[[followers]] entry {k + 1}: "
            model = load_vehicle(entry["model"], where)
            six = is_six_dof(model)
            if six != spec.is_6dof:
                raise SpecError(
                    f"{where}model {entry['model']!r} is {'6DOF' if six else '3DOF'} but the "
                    f"leader {spec.model!r} is not; use vehicles of one kind in a fleet"
                )
            if key == (spec.model, spec.speed):
                built[key] = spec.follower_model
            else:
                try:
                    built[key] = vehicle_models(model, entry["speed"],
                                                leader=spec.leader_model)[1]
                except ModelError as exc:
                    raise SpecError(f"{where}{one_line(exc, 300)}") from None
        out.extend([built[key]] * entry["count"])
    return out


def paths(spec: FleetSpec) -> list[StraightPath]:
    """The straight path of every vehicle of ``spec`` (leader first), for the simulation.

    Vehicle ``k`` (0 = leader) follows the path at angle 0, ``k * path_spacing`` to the
    side (as the planar guidance) and, for a 6DOF fleet, at depth ``path_depth + k *
    depth_spacing`` (z down); a 3DOF fleet's paths have depth 0.
    """
    six = spec.is_6dof
    return [StraightPath(beta=0.0, offset=k * spec.path_spacing,
                         depth=spec.path_depth + k * spec.depth_spacing if six else 0.0)
            for k in range(spec.followers + 1)]


def fleet(spec: FleetSpec) -> Fleet:
    """The assembled fleet (Eq 14) of ``spec``.

    Raises
    ------
    SpecError
        A vehicle model cannot be loaded or does not fit the fleet.
    ResourceLimitError
        The fleet's arrays would not fit in the memory limit.
    """
    leader, follower = spec.linear_models
    if spec.follower_specs:
        follower = spec.follower_models
    return Fleet.leader_follower(
        leader, follower, spec.followers,
        measure_distance=spec.measure_distance, topology=spec.topology,
    )


def weights(spec: FleetSpec) -> tuple[Any, Any]:
    """``(Q, R)`` for :func:`symform.fleet.design`: ``[design]``, and with
    ``[[followers]]`` weights a ``{"leader": ..., "followers": [one per follower]}``."""
    if not any("Q" in e or "R" in e for e in spec.follower_specs):
        return spec.Q, spec.R
    out = []
    for key in ("Q", "R"):
        shared = getattr(spec, key)
        leader = shared.get("leader", "identity") if isinstance(shared, dict) else shared
        default = shared.get("follower", "identity") if isinstance(shared, dict) else shared
        per = []
        for entry in spec.follower_specs:
            value = entry.get(key, default)  # one object per entry: one CARE per entry
            per.extend([value] * entry["count"])
        out.append({"leader": leader, "followers": per})
    return out[0], out[1]


def design(spec: FleetSpec) -> Design:
    """The decentralized design (Eq 28 ff.) of ``spec``'s fleet with its weights or gains.

    ``[design] leader_speed_feedforward`` is passed on to :func:`symform.fleet.lqr.design`
    (only when true, so that a design function without the keyword still serves the
    default).

    Raises
    ------
    SpecError
        A weight or gain does not fit the vehicles (size, symmetry, definiteness); the
        message names the spec's file.
    SolverError
        A vehicle is not stabilizable or its Riccati equation fails.
    """
    from symform.fleet import lqr

    the_fleet = spec.fleet()
    try:
        Q, R = weights(spec)
        return lqr.design(the_fleet, Q=Q, R=R, leader_gain=spec.leader_gain,
                          follower_gain=spec.follower_gain,
                          leader_speed_feedforward=spec.leader_speed_feedforward)
    except (SpecError, SolverError) as exc:
        if spec.path is None:
            raise
        table = "" if spec.follower_specs else "[design] "  # the message names the vehicle
        raise type(exc)(f"{short_path(spec.path)}: {table}{exc}") from None
