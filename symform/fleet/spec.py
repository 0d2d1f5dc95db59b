"""The TOML fleet spec (``--spec FILE``) and its command-line overrides.

::

    [fleet]
    followers = 2
    topology = "star"            # or "chain"
    measure_distance = true
    desired_distance = 10.0      # m, along track
    path_spacing = 40.0          # m

    [vehicle]
    model = "paper-remus-3dof"   # a built-in name or a path to a vehicle TOML
    speed = 1.5                  # trim speed, m/s

    [design]                     # LQR weights ...
    Q = "identity"               # or a matrix, a diagonal list, or {leader = ..., follower = ...}
    R = "identity"
    # ... or explicit gains, mu = K zeta:
    # leader_gain = [[...], [...]]
    # follower_gain = [[...], [...]]

Every value defaults to the paper's (Section IV): ``paper-remus-3dof``, 2
followers, star, distance measured, Q = R = I, 10 m along track, paths 40 m
apart, 1.5 m/s.

A heterogeneous fleet lists its followers in an optional array of tables; each
entry defaults to ``[vehicle]`` and ``[design]``, and ``count`` repeats it::

    [[followers]]
    model = "remus100-3dof"      # default: [vehicle] model
    speed = 1.3                  # default: [vehicle] speed
    count = 2                    # default 1
    Q = [1, 1, 1, 1, 1, 10]      # this follower's weights (default: [design])
    R = "identity"

``[fleet] followers``, if given, must equal the total count. The leader is
always ``[vehicle]``. All vehicles must be 3DOF, or all 6DOF.

Vehicle models: a 3DOF horizontal model is augmented with the path-following
states (Eq 20-24) and the 1-axis formation error (Eq 26-27) by
:mod:`symform.vehicles`. A 6DOF model is trimmed and linearized by the numeric
layer; the pure-integrator position states ``x y z psi`` are dropped (nothing
in the dynamics depends on them at a straight-line trim) and the follower gets
the 3-axis error of Eq 13 on ``u v w``.
"""

from __future__ import annotations

import math
import numbers
import os
import re
import stat
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from symform._checks import check_options, describe
from symform._files import parse_toml, read_text_file, short_path
from symform.errors import (
    InputTypeError,
    ResourceLimitError,
    SolverError,
    SpecError,
    SymformError,
)
from symform.fleet.assembly import MAX_FOLLOWERS, TOPOLOGIES, Fleet
from symform.fleet.lqr import MAX_GAIN, MAX_WEIGHT

__all__ = ["FleetSpec", "LinearBlockModel", "DEFAULTS", "MAX_DISTANCE", "MAX_SPEED"]

#: the paper's defaults (Section IV)
DEFAULTS: dict[str, dict[str, Any]] = {
    "fleet": {
        "followers": 2,
        "topology": "star",
        "measure_distance": True,
        "desired_distance": 10.0,
        "path_spacing": 40.0,
    },
    "vehicle": {"model": "paper-remus-3dof", "speed": 1.5},
    "design": {"Q": "identity", "R": "identity", "leader_gain": None, "follower_gain": None},
}

#: largest |desired_distance| and path_spacing, m
MAX_DISTANCE = 1e4
#: largest trim speed, m/s
MAX_SPEED = 20.0

#: 6DOF position/heading states that are pure integrators at a straight-line trim
_INTEGRATOR_STATES = ("x", "y", "z", "psi")


@dataclass(frozen=True)
class LinearBlockModel:
    """A linear vehicle ``x_dot = A x + B u`` with names (reduced 6DOF linearization)."""

    A: np.ndarray
    B: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    dropped_states: tuple[str, ...] = ()
    trim: Any = None


@dataclass(frozen=True)
class FleetSpec:
    """A validated fleet spec (see the module docstring for the TOML layout).

    Attributes
    ----------
    followers, topology, measure_distance, desired_distance, path_spacing
        ``[fleet]``.
    model, speed
        ``[vehicle]``.
    Q, R, leader_gain, follower_gain
        ``[design]``.
    follower_specs : tuple of dict
        ``[[followers]]`` (each ``model``, ``speed``, ``count``, ``Q``, ``R``; empty for
        a fleet of identical followers).
    path : Path or None
        The file it came from.

    Notes
    -----
    Every value is type-checked (a wrong type is an :class:`InputTypeError`, which is
    a :class:`SpecError` and a :class:`TypeError`) and must lie in its documented range
    (else a :class:`SpecError` naming the file, line, table and key):

    * ``followers``: integer, 1 to :data:`~symform.fleet.assembly.MAX_FOLLOWERS`
      (1,000,000; more is a :class:`ResourceLimitError`, as is a fleet whose arrays
      exceed the memory limit of :func:`symform.limits.max_memory`);
    * ``topology``: ``"star"`` or ``"chain"``; ``measure_distance``: a boolean;
    * ``desired_distance``, ``path_spacing``: finite, in [0, :data:`MAX_DISTANCE`] m
      (1e4 m);
    * ``speed``: finite, in (0, :data:`MAX_SPEED`] m/s (20 m/s);
    * ``model``: a built-in vehicle name or the path of an existing vehicle ``.toml``
      file, relative to the spec's folder (other files are never read);
    * ``Q``, ``R``: ``"identity"``, a number, a diagonal list or a square matrix with
      finite entries within +-:data:`~symform.fleet.lqr.MAX_WEIGHT` (1e6); at design
      time Q must be symmetric positive semidefinite and R symmetric positive definite
      with eigenvalues >= :data:`~symform.fleet.lqr.MIN_R_EIGENVALUE` (1e-6), both of
      the vehicle's size;
    * ``leader_gain``, ``follower_gain``: matrices with finite entries within
      +-:data:`~symform.fleet.lqr.MAX_GAIN` (1e6).
    """

    followers: int = 2
    topology: str = "star"
    measure_distance: bool = True
    desired_distance: float = 10.0
    path_spacing: float = 40.0
    model: str = "paper-remus-3dof"
    speed: float = 1.5
    Q: Any = "identity"
    R: Any = "identity"
    leader_gain: Any = None
    follower_gain: Any = None
    follower_specs: tuple[dict[str, Any], ...] = ()
    path: Path | None = field(default=None, compare=False)
    _lines: tuple = field(default=(), compare=False, repr=False)

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> FleetSpec:
        """Read and validate a fleet spec file.

        Parameters
        ----------
        path : str or path-like
            The TOML file. FIFOs, devices and directories are refused before they are
            opened; the file must be UTF-8 and at most a few MB.

        Returns
        -------
        FleetSpec

        Raises
        ------
        InputTypeError
            ``path`` is not a string or a path.
        SpecError
            The file cannot be read or parsed, or a value is invalid; one line naming the
            file, the line, the table and the key.
        """
        path = _spec_path(path)
        text = read_text_file(path, what="fleet spec")
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise SpecError(f"{short_path(path)}: malformed TOML: {_one_line(exc)}") from None
        except RecursionError:  # parse_toml words it
            data = parse_toml(text, what=f"fleet spec {short_path(path)}")
        return cls._from_data(data, path, _Locator(path, _key_lines(text)))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], path: str | os.PathLike | None = None,
                  **options: Any) -> FleetSpec:
        """Validate a parsed spec (``{"fleet": {...}, "vehicle": {...}, "design": {...}}``).

        Parameters
        ----------
        data : mapping
            The TOML tables (and an optional ``"followers"`` list of tables).
        path : str or path-like, optional
            The file it came from: relative model paths are resolved from its folder and
            errors name it.

        Raises
        ------
        InputTypeError
            ``data`` is not a mapping, a table or value has the wrong type, or an unknown
            option was given.
        SpecError
            A value is out of its documented range.
        """
        check_options(options, (), "FleetSpec.from_dict()")
        if not isinstance(data, Mapping):
            raise InputTypeError(f"FleetSpec.from_dict() needs a mapping of TOML tables "
                                 f"([fleet], [vehicle], [design]), got {describe(data)}")
        path = None if path is None else _spec_path(path)
        return cls._from_data(data, path, _Locator(path))

    @classmethod
    def _from_data(cls, data: Mapping[str, Any], path: Path | None, loc: _Locator) -> FleetSpec:
        unknown = sorted(map(str, set(data) - set(DEFAULTS) - {"followers"}))
        if unknown:
            raise SpecError(
                f"{loc.at(unknown[0])}unknown table [{unknown[0]}]; the spec has [fleet], "
                "[vehicle], [design] and [[followers]]"
            )
        values: dict[str, Any] = {}
        for table, defaults in DEFAULTS.items():
            given = data.get(table, {})
            if not isinstance(given, Mapping):
                raise InputTypeError(f"{loc.at(table)}{table} must be a table [{table}], "
                                     "got a value")
            bad = sorted(map(str, set(given) - set(defaults)))
            if bad:
                raise SpecError(
                    f"{loc.at(table, bad[0])}unknown key {describe(bad[0])} in [{table}]; allowed: "
                    f"{', '.join(defaults)}"
                )
            for key, default in defaults.items():
                values[key] = given.get(key, default)
        entries = data.get("followers", [])
        if not isinstance(entries, list) or not all(isinstance(e, Mapping) for e in entries):
            raise InputTypeError(
                f"{loc.at('', 'followers')}followers must be an array of tables [[followers]] "
                "(the number of followers goes in [fleet] followers)")
        if "followers" in data and not entries:
            raise SpecError(f"{loc.at('', 'followers')}followers = []: an empty list of "
                            "followers; give [[followers]] tables or drop the key")
        if entries and "followers" not in data.get("fleet", {}):
            values["followers"] = None  # taken from the [[followers]] counts
        values["follower_specs"] = tuple(entries)
        values["path"] = path
        return cls._validated(values, loc)

    @classmethod
    def from_cli(
        cls,
        spec_path: str | os.PathLike | None = None,
        followers: int | None = None,
        measure_distance: bool | None = None,
        topology: str | None = None,
        *,
        model: str | None = None,
        speed: float | None = None,
        **options: Any,
    ) -> FleetSpec:
        """The spec of ``--spec`` (or the defaults) with the command-line overrides.

        ``None`` keeps the spec's (or the default) value. Errors in an override name the
        command line; errors in the file name its line.

        Raises
        ------
        InputTypeError
            An override has the wrong type, or an unknown option was given.
        SpecError, ResourceLimitError
            See :meth:`from_toml` and :class:`FleetSpec`.
        """
        check_options(options, (), "FleetSpec.from_cli()")
        spec = cls.from_toml(spec_path) if spec_path is not None else cls()
        given = {"followers": followers, "measure_distance": measure_distance,
                 "topology": topology, "model": model, "speed": speed}
        overrides = {k: x for k, x in given.items() if x is not None}
        if not overrides:
            return spec
        return spec._overridden(overrides, "command line")

    def _overridden(self, changes: Mapping[str, Any], origin: str) -> FleetSpec:
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        values.update(changes)
        if "model" in changes:  # a model given here is relative to the working directory
            values["_model_base"] = None
        loc = _Locator(self.path, dict(self._lines), overridden=set(changes), origin=origin)
        return FleetSpec._validated(values, loc)

    @classmethod
    def _validated(cls, v: dict[str, Any], loc: _Locator) -> FleetSpec:
        spec_path = v["path"] = None if v.get("path") is None else _spec_path(v["path"])
        model_base = v.pop("_model_base", spec_path)

        def fail(table: str, key: str, problem: str, error: type[SymformError] = SpecError
                 ) -> SymformError:
            return error(f"{loc.at(table, key)}[{table}] {key} = {describe(v[key])}: {problem}")

        entries = tuple(_validated_follower(e, k, loc, spec_path)
                        for k, e in enumerate(v.get("follower_specs", ())))
        v["follower_specs"] = entries
        if entries:
            total = sum(e["count"] for e in entries)
            _check_follower_count(total, f"{loc.at('followers')}[[followers]] counts add up "
                                         f"to {total:,}, ")
            if v["followers"] is None:
                v["followers"] = total
            elif v["followers"] != total:
                raise fail("fleet", "followers",
                           f"does not match the {total} follower(s) listed in [[followers]]; "
                           "make them agree (or drop [fleet] followers / --followers)")
        n = v["followers"]
        if isinstance(n, (bool, np.bool_)) or not isinstance(n, numbers.Integral):
            raise fail("fleet", "followers", "must be an integer; give 1 or more",
                       InputTypeError)
        if n <= 0:
            raise fail("fleet", "followers", "a fleet needs at least one follower; give 1 or more")
        _check_follower_count(int(n), f"{loc.at('fleet', 'followers')}[fleet] followers = "
                                      f"{describe(n)}: ")
        v["followers"] = int(n)
        if not isinstance(v["topology"], str):
            raise fail("fleet", "topology", f"must be a string, {' or '.join(TOPOLOGIES)}",
                       InputTypeError)
        if v["topology"] not in TOPOLOGIES:
            raise fail("fleet", "topology", f"unknown topology; use {' or '.join(TOPOLOGIES)}")
        if not isinstance(v["measure_distance"], (bool, np.bool_)):
            raise fail("fleet", "measure_distance", "must be true or false", InputTypeError)
        v["measure_distance"] = bool(v["measure_distance"])
        for table, key, lo, hi, unit, positive in _RANGES:
            v[key] = _real_in_range(v[key], lo, hi, unit, positive,
                                    lambda problem, error=SpecError, t=table, k=key:
                                    fail(t, k, problem, error))
        if not isinstance(v["model"], str) or not v["model"].strip() or \
                len(v["model"]) > _MAX_MODEL_CHARS:
            raise fail("vehicle", "model", "must be a built-in vehicle name or a .toml path",
                       InputTypeError if not isinstance(v["model"], str) else SpecError)
        v["model"] = _model_path(v["model"], model_base,
                                 lambda problem: fail("vehicle", "model", problem))
        for key in ("Q", "R"):
            v[key] = _weight_value(v[key], key, True,
                                   lambda problem, error=SpecError, k=key:
                                   fail("design", k, problem, error))
        for key in ("leader_gain", "follower_gain"):
            v[key] = _gain_value(v[key], lambda problem, error=SpecError, k=key:
                                 fail("design", k, problem, error))
        v["_lines"] = tuple(loc.lines.items())
        return cls(**v)

    # ------------------------------------------------------------------ models
    @cached_property
    def vehicle_model(self):
        """The symbolic vehicle model of ``[vehicle] model`` (``symform.vehicles.load``)."""
        from symform import vehicles

        try:
            return vehicles.load(self.model)
        except (SymformError, OSError, KeyError) as exc:
            line = dict(self._lines).get(("vehicle", None, "model"))
            where = f"{self._where[:-2]} line {line}: " if line and self.path else self._where
            raise SpecError(f"{where}[vehicle] model = {self.model!r}: {_one_line(exc)}"
                            ) from None

    @property
    def _where(self) -> str:
        return f"{short_path(self.path)}: " if self.path is not None else ""

    @property
    def is_6dof(self) -> bool:
        """Whether the vehicle model has the 6DOF states (``w``, ``p``, ``q``)."""
        states = set(self.vehicle_model.states)
        return {"w", "p", "q"} <= states

    @cached_property
    def linear_models(self) -> tuple[Any, Any]:
        """``(leader, follower)`` linear models for the fleet assembly.

        3DOF: ``augment_path_following`` (Eq 20-24) and ``augment_formation_error``
        (Eq 26-27) from :mod:`symform.vehicles`. 6DOF: the numeric layer's trim and
        linearization at ``speed``, without ``x y z psi``; the follower is the same
        model (the fleet builds the 3-axis error of Eq 13).
        """
        from symform import vehicles

        if not self.is_6dof:
            if self.model == "paper-remus-3dof" and hasattr(vehicles, "paper_leader_follower"):
                return tuple(vehicles.paper_leader_follower(self.speed))
            leader = vehicles.augment_path_following(self.vehicle_model, self.speed)
            return leader, vehicles.augment_formation_error(leader, axis="x")
        lin = self.linear_6dof
        return lin, lin

    @property
    def heterogeneous(self) -> bool:
        """Whether ``[[followers]]`` gives the followers their own model, speed or weights."""
        return bool(self.follower_specs)

    @cached_property
    def follower_models(self) -> list[Any]:
        """One linear model per follower (the same object for equal entries).

        Identical followers: ``[follower_model] * followers``. With ``[[followers]]``
        each entry's model is derived at its own speed, like the leader's (Eq 20-27
        for 3DOF, the numeric linearization for 6DOF).
        """
        if not self.follower_specs:
            return [self.follower_model] * self.followers
        from symform import vehicles

        out: list[Any] = []
        built: dict[tuple[str, float], Any] = {}
        for k, entry in enumerate(self.follower_specs):
            entry = {"model": self.model, "speed": self.speed, **entry}
            key = (entry["model"], entry["speed"])
            if key not in built:
                where = f"{self._where}[[followers]] entry {k + 1}: "
                model = _load_vehicle(entry["model"], where)
                six = {"w", "p", "q"} <= set(model.states)
                if six != self.is_6dof:
                    raise SpecError(
                        f"{where}model {entry['model']!r} is {'6DOF' if six else '3DOF'} but the "
                        f"leader {self.model!r} is not; use vehicles of one kind in a fleet"
                    )
                if key == (self.model, self.speed):
                    built[key] = self.follower_model
                elif six:
                    built[key] = _linear_6dof(model, entry["speed"])
                else:
                    lin = vehicles.augment_path_following(model, entry["speed"])
                    built[key] = vehicles.augment_formation_error(lin, axis="x")
            out.extend([built[key]] * entry["count"])
        return out

    @cached_property
    def linear_6dof(self) -> LinearBlockModel:
        """The 6DOF linearization at ``speed`` with the pure-integrator states dropped."""
        return _linear_6dof(self.vehicle_model, self.speed)

    @property
    def leader_model(self):
        """The leader's linear model (``A, B, states, inputs``; Eq 24 for the paper)."""
        return self.linear_models[0]

    @property
    def follower_model(self):
        """The followers' linear model (with ``D, E`` for 3DOF; Eq 26-27 for the paper)."""
        return self.linear_models[1]

    # ------------------------------------------------------------------ products
    def fleet(self, **options: Any) -> Fleet:
        """The assembled fleet (Eq 14) of this spec.

        Raises
        ------
        SpecError
            The vehicle model cannot be loaded or does not fit the fleet.
        ResourceLimitError
            The fleet's arrays would not fit in the memory limit
            (:func:`symform.limits.max_memory`).
        """
        check_options(options, (), "FleetSpec.fleet()")
        return self._fleet

    @cached_property
    def _fleet(self) -> Fleet:
        leader, follower = self.linear_models
        if self.follower_specs:
            follower = self.follower_models
        return Fleet.leader_follower(
            leader, follower, self.followers,
            measure_distance=self.measure_distance, topology=self.topology,
        )

    def weights(self) -> tuple[Any, Any]:
        """``(Q, R)`` for :func:`symform.fleet.design`: ``[design]``, and with
        ``[[followers]]`` weights a ``{"leader": ..., "followers": [one per follower]}``."""
        if not any("Q" in e or "R" in e for e in self.follower_specs):
            return self.Q, self.R
        out = []
        for key in ("Q", "R"):
            shared = getattr(self, key)
            leader = shared.get("leader", "identity") if isinstance(shared, dict) else shared
            default = shared.get("follower", "identity") if isinstance(shared, dict) else shared
            per = []
            for entry in self.follower_specs:
                value = entry.get(key, default)  # one object per entry: one CARE per entry
                per.extend([value] * entry["count"])
            out.append({"leader": leader, "followers": per})
        return out[0], out[1]

    def design(self, **options: Any):
        """The decentralized design (Eq 28 ff.) with this spec's weights or gains.

        Raises
        ------
        SpecError
            A weight or gain does not fit the vehicles (size, symmetry, definiteness).
        SolverError
            A vehicle is not stabilizable or its Riccati equation fails.
        """
        from symform.fleet.lqr import design

        check_options(options, (), "FleetSpec.design()")
        fleet = self.fleet()
        try:
            Q, R = self.weights()
            return design(fleet, Q=Q, R=R,
                          leader_gain=self.leader_gain, follower_gain=self.follower_gain)
        except (SpecError, SolverError) as exc:
            if self.path is None:
                raise
            table = "" if self.follower_specs else "[design] "  # the message names the vehicle
            raise type(exc)(f"{short_path(self.path)}: {table}{exc}") from None

    def with_overrides(self, **changes: Any) -> FleetSpec:
        """A copy with some values changed (validated again).

        Raises
        ------
        InputTypeError
            An unknown field or a value of the wrong type.
        SpecError, ResourceLimitError
            A value out of its documented range (see :class:`FleetSpec`).
        """
        allowed = [f.name for f in fields(self) if not f.name.startswith("_")]
        check_options(changes, allowed, "FleetSpec.with_overrides()")
        return self._overridden(changes, "override")

    def to_dict(self) -> dict[str, Any]:
        """The spec as TOML-shaped tables."""
        return {
            "fleet": {"followers": self.followers, "topology": self.topology,
                      "measure_distance": self.measure_distance,
                      "desired_distance": self.desired_distance,
                      "path_spacing": self.path_spacing},
            "vehicle": {"model": self.model, "speed": self.speed},
            "design": {k: getattr(self, k) for k in ("Q", "R", "leader_gain", "follower_gain")
                       if getattr(self, k) is not None},
            **({"followers": [dict(e) for e in self.follower_specs]}
               if self.follower_specs else {}),
        }

    def format_table(self) -> str:
        d = self.to_dict()
        entries = d.pop("followers", [])
        lines = [f"[{t}] " + ", ".join(f"{k} = {v}" for k, v in kv.items()) for t, kv in d.items()]
        lines += ["[[followers]] " + ", ".join(f"{k} = {v}" for k, v in e.items())
                  for e in entries]
        return "\n".join(lines)


def _is_builtin_name(name: str) -> bool:
    return not (name.endswith(".toml") or "/" in name or "\\" in name)


def _load_vehicle(name: str, where: str):
    from symform import vehicles

    try:
        return vehicles.load(name)
    except (SymformError, OSError, KeyError) as exc:
        raise SpecError(f"{where}model = {name!r}: {_one_line(exc)}") from None


_FOLLOWER_KEYS = ("model", "speed", "count", "Q", "R")


def _validated_follower(entry: Mapping[str, Any], k: int, loc: _Locator,
                        spec_path: Path | None) -> dict[str, Any]:
    """One ``[[followers]]`` entry with ``count`` filled in and every value checked.

    A missing ``model`` / ``speed`` is filled in later from ``[vehicle]``; ``Q`` and
    ``R`` stay absent unless given.
    """
    def at(key: str | None = None) -> str:
        return f"{loc.at('followers', key, k)}[[followers]] entry {k + 1}: "

    bad = sorted(map(str, set(entry) - set(_FOLLOWER_KEYS)))
    if bad:
        raise SpecError(f"{at(bad[0])}unknown key {describe(bad[0])}; allowed: "
                        f"{', '.join(_FOLLOWER_KEYS)}")
    out = dict(entry)

    def fail(key: str, problem: str, error: type[SymformError] = SpecError) -> SymformError:
        return error(f"{at(key)}{key} = {describe(out[key])}: {problem}")

    out.setdefault("count", 1)
    count = out["count"]
    if isinstance(count, (bool, np.bool_)) or not isinstance(count, numbers.Integral):
        raise fail("count", "give a positive integer", InputTypeError)
    if count <= 0:
        raise fail("count", "give a positive integer")
    _check_follower_count(int(count), f"{at('count')}count = {describe(count)}: ")
    out["count"] = int(count)
    if "speed" in out:
        lo, hi, unit = 0.0, MAX_SPEED, "m/s"
        x = out["speed"]
        if isinstance(x, (bool, np.bool_)) or not isinstance(x, numbers.Real):
            raise fail("speed", "must be a positive finite number", InputTypeError)
        if not math.isfinite(float(x)) or not lo < float(x) <= hi:
            raise fail("speed", f"must be a positive finite number, in (0, {hi:g}] {unit}")
        out["speed"] = float(x)
    if "model" in out:
        model = out["model"]
        if not isinstance(model, str) or not model.strip() or len(model) > _MAX_MODEL_CHARS:
            raise fail("model", "give a built-in vehicle name or a .toml path",
                       SpecError if isinstance(model, str) else InputTypeError)
        out["model"] = _model_path(model, spec_path, lambda problem: fail("model", problem))
    for key in ("Q", "R"):
        if key in out:
            out[key] = _weight_value(out[key], key, False,
                                     lambda problem, error=SpecError, k=key:
                                     fail(k, problem, error))
    return out


# --------------------------------------------------------------------------- validation
#: documented ranges of the scalar keys: (table, key, lo, hi, unit, lo excluded)
_RANGES = (
    ("fleet", "desired_distance", 0.0, MAX_DISTANCE, "m", False),
    ("fleet", "path_spacing", 0.0, MAX_DISTANCE, "m", False),
    ("vehicle", "speed", 0.0, MAX_SPEED, "m/s", True),
)
_MAX_MODEL_CHARS = 1024
_IDENTITY_NAMES = ("identity", "i", "eye")
_KEY_LINE = re.compile(r"""\s*("[^"]*"|'[^']*'|[A-Za-z0-9_-]+)\s*=""")
_HEADER = re.compile(r"""\s*(\[\[?)\s*([A-Za-z0-9_."' -]+?)\s*\]\]?\s*(#.*)?$""")

Fail = Callable[..., SymformError]


class _Locator:
    """Where a spec value came from, for messages: the file and its line, or an override."""

    def __init__(self, path: Path | None, lines: Mapping | None = None, *,
                 overridden: set[str] = frozenset(), origin: str = "command line"):
        self.path = path
        self.lines = dict(lines or {})
        self.overridden = set(overridden)
        self.origin = origin

    def at(self, table: str, key: str | None = None, entry: int | None = None) -> str:
        """``"fleet.toml line 3: "`` (or ``"command line: "`` for an overridden key)."""
        if key is not None and entry is None and key in self.overridden:
            return f"{self.origin}: "
        if self.path is None and not self.overridden:
            return "fleet spec: "
        where = short_path(self.path) if self.path is not None else "fleet spec"
        line = self.lines.get((table, entry, key)) or self.lines.get((table, entry, None))
        return f"{where} line {line}: " if line else f"{where}: "


def _key_lines(text: str) -> dict[tuple[str, int | None, str | None], int]:
    """``(table, entry, key) -> line number`` of a TOML text (headers have key ``None``).

    A light scan, only for messages: ``entry`` counts the ``[[followers]]`` tables.
    """
    out: dict[tuple[str, int | None, str | None], int] = {}
    table, entry, count = "", None, -1
    for number, line in enumerate(text.splitlines(), start=1):
        header = _HEADER.match(line)
        if header:
            table = header.group(2).strip().strip("\"'")
            if header.group(1) == "[[":
                count += 1 if table == "followers" else 0
                entry = count if table == "followers" else None
            else:
                entry = None
            out.setdefault((table, entry, None), number)
            continue
        key = _KEY_LINE.match(line)
        if key:
            out.setdefault((table, entry, key.group(1).strip("\"'")), number)
    return out


def _spec_path(path: Any) -> Path:
    if isinstance(path, (bool, np.bool_)) or not isinstance(path, (str, os.PathLike)) \
            or not isinstance(os.fspath(path), str):
        raise InputTypeError(f"the fleet spec path must be a string or a path, "
                             f"got {describe(path)}")
    return Path(path)


def _check_follower_count(n: int, prefix: str) -> None:
    if n > MAX_FOLLOWERS:
        raise ResourceLimitError(
            f"{prefix}more than the {MAX_FOLLOWERS:,} followers a fleet may have; "
            "give fewer followers"
        )


def _real_in_range(x: Any, lo: float, hi: float, unit: str, positive: bool, fail: Fail
                   ) -> float:
    """A finite number in ``[lo, hi]`` (``(lo, hi]`` with ``positive``)."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, numbers.Real):
        raise fail("must be a number", InputTypeError)
    x = float(x)
    if not math.isfinite(x):
        raise fail("must be a finite number")
    if positive and x <= 0:
        raise fail(f"must be positive, in (0, {hi:g}] {unit}")
    if not positive and x < lo:
        raise fail(f"must be zero or positive, in [{lo:g}, {hi:g}] {unit}")
    if x > hi:
        raise fail(f"must be at most {hi:g} {unit}")
    return x


def _numbers(value: Any, what: str, fail: Fail, *, bound: float) -> Any:
    """A number or nested list of numbers, each finite and within ``[-bound, bound]``.

    Returned as plain Python (NumPy arrays and scalars converted); the shape (ragged,
    square, size) is checked at design time against the vehicle it weights.
    """
    if isinstance(value, np.ndarray):
        value = value.tolist()
    leaves: list[float] = []

    def walk(x: Any, depth: int) -> Any:
        if isinstance(x, (list, tuple)):
            if depth >= 2:
                raise fail(f"nests lists too deeply; give {what}")
            return [walk(y, depth + 1) for y in x]
        if isinstance(x, (bool, np.bool_)) or not isinstance(x, numbers.Real):
            problem = "has complex entries" if isinstance(x, numbers.Complex) else \
                "must hold numbers only"
            raise fail(f"{problem}; give {what}", InputTypeError)
        leaves.append(float(x))
        return x.item() if isinstance(x, np.generic) else x

    out = walk(value, 0)
    if not leaves:
        raise fail(f"is empty; give {what}")
    if not all(math.isfinite(x) for x in leaves):
        raise fail("has NaN or infinite entries; give finite numbers")
    biggest = max(abs(x) for x in leaves)
    if biggest > bound:
        raise fail(f"has an entry of magnitude {biggest:.3g}; entries must be within "
                   f"+-{bound:g}")
    return out


def _weight_value(value: Any, key: str, roles: bool, fail: Fail) -> Any:
    """A Q/R weight checked for type and bounds (its size and shape at design)."""
    what = '"identity", a number, a diagonal list or a matrix (list of rows)'
    if isinstance(value, str):
        if value.strip().lower() in _IDENTITY_NAMES:
            return value
        raise fail(f"use {what}")
    if isinstance(value, Mapping):
        if not roles:
            raise fail(f"use {what}", InputTypeError)
        bad = sorted(map(str, set(value) - {"leader", "follower"}))
        if bad:
            raise fail(f"unknown sub-key {describe(bad[0])}; use leader, follower")
        return {role: _weight_value(w, f"{key}.{role}", False,
                                    lambda problem, error=SpecError, r=role:
                                    fail(f"{r}: {problem}", error))
                for role, w in value.items()}
    if isinstance(value, (bool, np.bool_)) or not isinstance(
            value, (numbers.Real, list, tuple, np.ndarray)):
        raise fail(f"use {what}" + (" or {leader = ..., follower = ...}" if roles else ""),
                   InputTypeError)
    return _numbers(value, what, fail, bound=MAX_WEIGHT)


def _gain_value(value: Any, fail: Fail) -> Any:
    """An explicit gain checked for type and bounds (its shape is checked at design)."""
    if value is None:
        return None
    what = "a matrix (list of rows), mu = K zeta"
    if not isinstance(value, (list, tuple, np.ndarray)):
        raise fail(f"must be {what}", InputTypeError)
    return _numbers(value, what, fail, bound=MAX_GAIN)


def _model_path(model: str, spec_path: Path | None, fail: Callable[[str], SymformError]
                ) -> str:
    """A built-in name unchanged, or a vehicle ``.toml`` path (relative to the spec's folder)
    made absolute.

    Only ``.toml`` files are accepted and the file is checked to be a regular file
    without being opened, so a spec cannot make symform read (and echo) other files.
    This is the spec-side twin of the vehicle layer's model-path resolution.
    """
    text = model.strip()
    if _is_builtin_name(text):
        return text
    if not text.lower().endswith(".toml"):
        raise fail("a model path must name a vehicle .toml file (relative to the spec's "
                   "folder); give a built-in name or a .toml path")
    path = Path(text).expanduser()
    if not path.is_absolute() and spec_path is not None:
        path = Path(spec_path).parent / path
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise fail(f"the vehicle file {short_path(path)} does not exist") from None
    except OSError as exc:
        raise fail(f"the vehicle file {short_path(path)} cannot be read: "
                   f"{exc.strerror or type(exc).__name__}") from None
    if not stat.S_ISREG(info.st_mode):
        raise fail(f"{short_path(path)} is not a regular file; give a vehicle .toml file")
    return str(path)


def _one_line(exc: BaseException, limit: int = 300) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _linear_6dof(vehicle_model, speed: float) -> LinearBlockModel:
    """A 6DOF linearization at ``speed`` with the pure-integrator states dropped."""
    from symform.numeric import NumericModel

    numeric = NumericModel(vehicle_model)
    trim = numeric.trim(speed=speed)
    lin = numeric.linearize(trim)
    A, B = np.asarray(lin.A, dtype=float), np.asarray(lin.B, dtype=float)
    states = [str(s) for s in lin.states]
    # Round-off of the AD Jacobian leaves ~1e-17 in columns that are zero exactly.
    tol = 1e-10 * max(1.0, float(np.abs(A).max()))
    keep = list(range(len(states)))
    changed = True
    while changed:  # psi drives only x, y: it becomes a pure integrator once they go
        changed = False
        for k in list(keep):
            if states[k] in _INTEGRATOR_STATES and \
                    float(np.abs(A[keep, k]).max()) <= tol:
                keep.remove(k)
                changed = True
    drop = [k for k in range(len(states)) if k not in keep]
    return LinearBlockModel(
        A[np.ix_(keep, keep)], B[keep], tuple(states[k] for k in keep),
        tuple(str(s) for s in lin.inputs), tuple(states[k] for k in drop), trim,
    )
