"""The TOML fleet spec (``--spec FILE``) and its command-line overrides.

::

    [fleet]
    followers = 2
    topology = "star"            # or "chain"
    measure_distance = true
    desired_distance = 10.0      # m, along track
    path_spacing = 40.0          # m
    path_depth = 10.0            # m, z down (6DOF fleets): the leader's path depth
    depth_spacing = 0.0          # m between the vehicles' path depths (6DOF fleets)

    [vehicle]
    model = "paper-remus-3dof"   # a built-in name or a path to a vehicle TOML
    speed = 1.5                  # trim speed, m/s

    [design]                     # LQR weights ...
    Q = "identity"               # or a matrix, a diagonal list, or {leader = ..., follower = ...}
    R = "identity"
    # ... or explicit gains, mu = K zeta:
    # leader_gain = [[...], [...]]
    # follower_gain = [[...], [...]]
    leader_speed_feedforward = false   # true: followers also use the leader's speed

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
always ``[vehicle]``. All vehicles must be 3DOF, or all 6DOF. A 6DOF fleet follows
straight level paths in 3D: vehicle k (0 = leader) at ``k * path_spacing`` to the side
and ``path_depth + k * depth_spacing`` deep (``FleetSpec.paths``).

This module is the validated data only (parsing TOML, dicts and command-line
overrides, with the file and line of every bad value). Building from it - loading
the vehicles, linearizing them, assembling the fleet and designing - is
:mod:`symform.fleet.build`; ``FleetSpec.fleet()``, ``.design()`` and the model
properties delegate there.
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

from symform._checks import check_options, describe, one_line
from symform._files import parse_toml, read_text_file, short_path
from symform.errors import InputTypeError, ModelError, ResourceLimitError, SpecError, SymformError
from symform.fleet import build
from symform.fleet.assembly import MAX_FOLLOWERS, TOPOLOGIES, Fleet
from symform.fleet.lqr import MAX_GAIN, MAX_WEIGHT

__all__ = ["FleetSpec", "DEFAULTS", "MAX_DISTANCE", "MAX_SPEED"]

#: the paper's defaults (Section IV)
DEFAULTS: dict[str, dict[str, Any]] = {
    "fleet": {
        "followers": 2,
        "topology": "star",
        "measure_distance": True,
        "desired_distance": 10.0,
        "path_spacing": 40.0,
        "path_depth": 10.0,
        "depth_spacing": 0.0,
    },
    "vehicle": {"model": "paper-remus-3dof", "speed": 1.5},
    "design": {"Q": "identity", "R": "identity", "leader_gain": None, "follower_gain": None,
               "leader_speed_feedforward": False},
}

#: largest |desired_distance| and path_spacing, m
MAX_DISTANCE = 1e4
#: largest trim speed, m/s
MAX_SPEED = 20.0

@dataclass(frozen=True)
class FleetSpec:
    """A validated fleet spec (see the module docstring for the TOML layout).

    Attributes
    ----------
    followers, topology, measure_distance, desired_distance, path_spacing, path_depth,
    depth_spacing
        ``[fleet]``.
    model, speed
        ``[vehicle]``.
    Q, R, leader_gain, follower_gain, leader_speed_feedforward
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
    * ``path_depth``: the leader's path depth (m, z down; 6DOF fleets), finite, in
      (0, :data:`MAX_DISTANCE`] m: a depth above the surface (negative) is refused;
      ``depth_spacing``: m between consecutive vehicles' path depths, in [0,
      :data:`MAX_DISTANCE`] (vehicle k follows ``path_depth + k * depth_spacing``);
    * ``speed``: finite, in (0, :data:`MAX_SPEED`] m/s (20 m/s);
    * ``model``: a built-in vehicle name or the path of an existing vehicle ``.toml``
      file, relative to the spec's folder (other files are never read);
    * ``Q``, ``R``: ``"identity"``, a number, a diagonal list or a square matrix with
      finite entries within +-:data:`~symform.fleet.lqr.MAX_WEIGHT` (1e6); at design
      time Q must be symmetric positive semidefinite and R symmetric positive definite
      with eigenvalues >= :data:`~symform.fleet.lqr.MIN_R_EIGENVALUE` (1e-6), both of
      the vehicle's size;
    * ``leader_gain``, ``follower_gain``: matrices with finite entries within
      +-:data:`~symform.fleet.lqr.MAX_GAIN` (1e6);
    * ``leader_speed_feedforward``: a boolean (default false); true makes the followers
      also use the leader's speed, in the designed and certified closed loop (Eq 17).
    """

    followers: int = 2
    topology: str = "star"
    measure_distance: bool = True
    desired_distance: float = 10.0
    path_spacing: float = 40.0
    path_depth: float = 10.0
    depth_spacing: float = 0.0
    model: str = "paper-remus-3dof"
    speed: float = 1.5
    Q: Any = "identity"
    R: Any = "identity"
    leader_gain: Any = None
    follower_gain: Any = None
    leader_speed_feedforward: bool = False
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
            raise SpecError(f"{short_path(path)}: malformed TOML: {one_line(exc, 300)}") from None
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
        leader_speed_feedforward: bool | None = None,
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
                 "topology": topology, "model": model, "speed": speed,
                 "leader_speed_feedforward": leader_speed_feedforward}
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
        if not isinstance(v["leader_speed_feedforward"], (bool, np.bool_)):
            raise fail("design", "leader_speed_feedforward", "must be true or false",
                       InputTypeError)
        v["leader_speed_feedforward"] = bool(v["leader_speed_feedforward"])
        depth = v["path_depth"]
        if isinstance(depth, numbers.Real) and not isinstance(depth, (bool, np.bool_)) and \
                math.isfinite(depth) and depth < 0:
            raise fail("fleet", "path_depth", "is above the surface (z is down); give a depth "
                       "> 0 m")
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
    def where(self, table: str | None = None, key: str | None = None,
              entry: int | None = None) -> str:
        """The prefix of a message about a value of this spec: ``"fleet.toml line 5: "``
        (file and line when known, ``""`` for a spec without a file)."""
        if self.path is None:
            return ""
        line = dict(self._lines).get((table, entry, key)) if table is not None else None
        return f"{short_path(self.path)} line {line}: " if line else \
            f"{short_path(self.path)}: "

    @cached_property
    def vehicle_model(self):
        """The symbolic vehicle model of ``[vehicle] model`` (``symform.vehicles.load``)."""
        return build.load_vehicle(self.model, f"{self.where('vehicle', 'model')}[vehicle] ")

    @property
    def is_6dof(self) -> bool:
        """Whether the leader's model is a 6DOF model (from its states, see
        :func:`symform.vehicles.is_six_dof`)."""
        from symform.vehicles.kind import is_six_dof

        return is_six_dof(self.vehicle_model)

    @property
    def heterogeneous(self) -> bool:
        """Whether ``[[followers]]`` gives the followers their own model, speed or weights."""
        return bool(self.follower_specs)

    @cached_property
    def linear_models(self) -> tuple[Any, Any]:
        """``(leader, follower)`` linear models for the fleet assembly
        (:func:`symform.fleet.build.vehicle_models`: Eq 24 and Eq 26 for the paper)."""
        return build.linear_models(self)

    @cached_property
    def follower_models(self) -> list[Any]:
        """One linear model per follower (the same object for equal entries), see
        :func:`symform.fleet.build.follower_models`."""
        return build.follower_models(self)

    @property
    def leader_model(self):
        """The leader's linear model (``A, B, states, inputs, trim``; Eq 24 for the paper)."""
        return self.linear_models[0]

    @property
    def follower_model(self):
        """The followers' linear model (with ``D, E`` for 3DOF; Eq 26-27 for the paper)."""
        return self.linear_models[1]

    @property
    def paths(self) -> list:
        """Each vehicle's straight path, leader first (:func:`symform.fleet.build.paths`)."""
        return build.paths(self)

    # ------------------------------------------------------------------ products
    def fleet(self, **options: Any) -> Fleet:
        """The assembled fleet (Eq 14) of this spec (:func:`symform.fleet.build.fleet`).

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
        return build.fleet(self)

    def weights(self) -> tuple[Any, Any]:
        """``(Q, R)`` for :func:`symform.fleet.design` (:func:`symform.fleet.build.weights`)."""
        return build.weights(self)

    def design(self, **options: Any):
        """The decentralized design (Eq 28 ff.) with this spec's weights or gains
        (:func:`symform.fleet.build.design`).

        Raises
        ------
        SpecError
            A weight or gain does not fit the vehicles (size, symmetry, definiteness).
        SolverError
            A vehicle is not stabilizable or its Riccati equation fails.
        """
        check_options(options, (), "FleetSpec.design()")
        return build.design(self)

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
                      "path_spacing": self.path_spacing,
                      "path_depth": self.path_depth, "depth_spacing": self.depth_spacing},
            "vehicle": {"model": self.model, "speed": self.speed},
            "design": {**{k: getattr(self, k) for k in ("Q", "R", "leader_gain",
                                                           "follower_gain")
                          if getattr(self, k) is not None},
                       "leader_speed_feedforward": self.leader_speed_feedforward},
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
    ("fleet", "path_depth", 0.0, MAX_DISTANCE, "m", True),
    ("fleet", "depth_spacing", 0.0, MAX_DISTANCE, "m", False),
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

    The name or path is resolved by :func:`symform.vehicles.loader.resolve_model_path`
    (unknown built-in names and paths not ending in ``.toml`` are refused there); a path
    is then checked to be a regular file without being opened, so a spec cannot make
    symform read (and echo) other files.
    """
    from symform.vehicles.loader import DATA_DIR, resolve_model_path

    text = model.strip()
    relative_to = None if spec_path is None else Path(spec_path).parent
    try:
        path = resolve_model_path(text, relative_to=relative_to)
    except ModelError as exc:
        raise fail(one_line(exc, 300)) from None
    if path == DATA_DIR / f"{text}.toml":  # a built-in name stays a name
        return text
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise fail(f"the vehicle file {short_path(path)} does not exist") from None
    except OSError as exc:
        raise fail(f"the vehicle file {short_path(path)} cannot be read: "
                   f"{exc.strerror or type(exc).__name__}") from None
    if not stat.S_ISREG(info.st_mode):
        raise fail(f"{short_path(path)} is not a regular file; give a vehicle .toml file")
    # absolute, so that validating the spec again (with_overrides) does not resolve a path
    # relative to a relative spec's folder twice
    return os.path.abspath(path)
