"""Vehicle TOML files: reading and validation.

A vehicle file has three tables::

    [vehicle]                 # name, form, description (and, for reductions, base)
    [inputs.<name>]           # unit, min, max, source: the saturation limits of each input
    [coefficients]            # <key> = { value = ..., unit = "...", source = "..." }

``form`` names the equations the coefficients go into (``speed-scaled-3dof``,
``prestero-6dof``, ``horizontal-plane-reduction``); each form declares which
coefficients it needs, their units and their signs (:class:`CoefficientSpec`).
Every problem is reported as a one-line :class:`~symform.errors.ModelError` that
names the file and the key.

Ranges (SI units): every coefficient value and input limit is a plain TOML number
(never a string: nothing is parsed or evaluated), finite, with
``|value| <= MAX_ABS_VALUE`` (1e6: the largest REMUS 100 number is about 300, and a
1e6 kg or 1e6 N vehicle is still representable); a coefficient whose form requires it
to be positive (masses, weights, inertias, thrust, speeds) must be at least
``MIN_POSITIVE`` (1e-6), so that no mass matrix is numerically zero.
"""

from __future__ import annotations

import math
import os
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from symform._checks import one_line
from symform._files import read_text_file
from symform.errors import ModelError

__all__ = [
    "Coefficient",
    "CoefficientSpec",
    "InputSpec",
    "FormSpec",
    "VehicleFile",
    "read_vehicle_file",
    "MAX_ABS_VALUE",
    "MIN_POSITIVE",
]

_SIGNS = {
    "positive": (lambda x: x > 0, "positive (> 0)"),
    "negative": (lambda x: x < 0, "negative (< 0)"),
    "nonnegative": (lambda x: x >= 0, "non-negative (>= 0)"),
    "nonpositive": (lambda x: x <= 0, "non-positive (<= 0)"),
    "any": (lambda x: True, "any sign"),
}

#: Largest magnitude of any coefficient value or input limit (SI units).
MAX_ABS_VALUE = 1e6
#: Smallest value of a coefficient that must be positive (masses, inertias, ...).
MIN_POSITIVE = 1e-6

_ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}


@dataclass(frozen=True)
class Coefficient:
    """One number of a vehicle file: value, unit and where it comes from."""

    value: float
    unit: str
    source: str


@dataclass(frozen=True)
class CoefficientSpec:
    """What a form requires of one coefficient.

    Parameters
    ----------
    unit : str
        The unit the value must be given in (checked literally, so that a value in
        the wrong unit is caught instead of silently scaled).
    sign : {"positive", "negative", "nonnegative", "nonpositive", "any"}
        Sign constraint; e.g. a mass or inertia is positive, Prestero's added-mass
        derivatives and quadratic damping coefficients are negative.
    meaning : str
        Short description used in error messages and reports.
    required : bool
        Whether the file must give it.
    """

    unit: str
    sign: str = "any"
    meaning: str = ""
    required: bool = True


@dataclass(frozen=True)
class InputSpec:
    """An input of the model and its saturation limits (in the model's unit)."""

    name: str
    unit: str
    lower: float
    upper: float
    source: str


@dataclass(frozen=True)
class FormSpec:
    """The contract of one model form: its coefficients and its inputs (in order)."""

    name: str
    coefficients: Mapping[str, CoefficientSpec]
    inputs: tuple[tuple[str, str], ...]  # (name, model unit)
    vehicle_keys: frozenset[str] = frozenset()
    inputs_optional: bool = False  # True when the bounds can be inherited (reductions)


@dataclass(frozen=True)
class VehicleFile:
    """A validated vehicle file."""

    path: Path
    name: str
    form: str
    description: str
    coefficients: Mapping[str, Coefficient]
    inputs: tuple[InputSpec, ...]
    vehicle: Mapping[str, object] = field(default_factory=dict)

    def value(self, key: str) -> float:
        """The numeric value of coefficient ``key`` (which the form made sure exists)."""
        return self.coefficients[key].value

    @property
    def input_bounds(self) -> dict[str, tuple[float, float]]:
        return {i.name: (i.lower, i.upper) for i in self.inputs}

    def error(self, message: str) -> ModelError:
        return ModelError(one_line(f"{self.path}: {message}"))


def _fail(path: Path, message: str) -> ModelError:
    return ModelError(one_line(f"{path}: {message}"))


def _is_number(x: object) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _number(path: Path, key: str, raw: object) -> float:
    if not _is_number(raw):
        shown = repr(raw) if not isinstance(raw, dict | list) else type(raw).__name__
        raise _fail(
            path,
            f"{key} must be a number, got {type(raw).__name__} {shown}; "
            "write a plain number (no quotes)",
        )
    value = float(raw)
    if not math.isfinite(value):
        raise _fail(path, f"{key} = {raw!r} is not finite; give a finite number")
    if abs(value) > MAX_ABS_VALUE:
        raise _fail(path, f"{key} = {value:g} is out of range: |value| must be at most "
                    f"{MAX_ABS_VALUE:g} (SI units); check the value and its unit")
    return value


def _text(path: Path, key: str, raw: object) -> str:
    if not isinstance(raw, str) or not raw.strip():
        raise _fail(path, f"{key} must be a non-empty string, got {raw!r}")
    return raw


def _check_keys(path: Path, where: str, table: Mapping, allowed, required) -> None:
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise _fail(
            path,
            f"unknown key {where}{unknown[0]!r} (allowed: {', '.join(sorted(allowed))}); "
            "remove it or fix its spelling",
        )
    missing = [k for k in required if k not in table]
    if missing:
        raise _fail(path, f"missing required key {where}{missing[0]!r}; add it")


def parse_toml(path: Path) -> dict:
    """Read a vehicle TOML file, turning every failure into a one-line ModelError.

    Special files (FIFOs, devices, directories) and files over
    :data:`symform._files.MAX_INPUT_BYTES` are refused before they are read. A syntax
    error names the line and, when the line is a plain ``key = ...``, the key, but never
    quotes the file's content (the path might name someone else's file).
    """
    try:
        os.stat(path)
    except FileNotFoundError:
        raise _fail(
            path, "no such vehicle file; give a built-in name or an existing path"
        ) from None
    except (OSError, ValueError):
        pass  # e.g. a name too long: read_text_file words it
    source = read_text_file(path, what="vehicle file", error=ModelError)
    try:
        return tomllib.loads(source)
    except tomllib.TOMLDecodeError as exc:
        where = _offending_key(source, str(exc))
        raise _fail(path, f"TOML syntax error: {exc}{where}; fix the file's syntax") from None
    except RecursionError:
        raise _fail(path, "TOML nests arrays or tables too deeply for a vehicle file; "
                    "flatten it") from None


_BARE_KEY = re.compile(r"[A-Za-z0-9_.-]{1,40}")


def _offending_key(source: str, message: str) -> str:
    """`` in key 'A_vv'`` for the line a TOMLDecodeError points at, or ''."""
    match = re.search(r"at line (\d+)", message)
    lines = source.splitlines()
    if not match or not 1 <= int(match.group(1)) <= len(lines):
        return ""
    line = lines[int(match.group(1)) - 1]
    key = line.split("=", 1)[0].strip() if "=" in line else ""
    return f" in key {key!r}" if _BARE_KEY.fullmatch(key) else ""


def read_vehicle_header(path: Path, data: Mapping) -> Mapping:
    """The ``[vehicle]`` table (checked to be a table with name and form)."""
    vehicle = data.get("vehicle")
    if not isinstance(vehicle, dict):
        raise _fail(path, "missing required table [vehicle] (with name, form, description); add it")
    for key in ("name", "form", "description"):
        if key not in vehicle:
            raise _fail(path, f"missing required key vehicle.{key!r}; add it")
        _text(path, f"vehicle.{key}", vehicle[key])
    return vehicle


def read_vehicle_file(path: Path, data: Mapping, form: FormSpec) -> VehicleFile:
    """Validate parsed TOML ``data`` against ``form``.

    Raises
    ------
    ModelError
        Naming the file and the offending key, for unknown or missing keys, a
        non-number, a non-finite number, a wrong unit or a wrong sign.
    """
    _check_keys(path, "", data, {"vehicle", "inputs", "coefficients"}, ("vehicle",))
    vehicle = read_vehicle_header(path, data)
    _check_keys(
        path,
        "vehicle.",
        vehicle,
        {"name", "form", "description"} | set(form.vehicle_keys),
        ("name", "form", "description"),
    )

    coefficients = _read_coefficients(path, data.get("coefficients", {}), form)
    inputs = _read_inputs(path, data.get("inputs", {}), form)
    return VehicleFile(
        path=path,
        name=vehicle["name"],
        form=vehicle["form"],
        description=one_line(vehicle["description"]),
        coefficients=coefficients,
        inputs=inputs,
        vehicle=dict(vehicle),
    )


def _read_coefficients(path: Path, table: object, form: FormSpec) -> dict[str, Coefficient]:
    if not isinstance(table, dict):
        raise _fail(path, "coefficients must be a table [coefficients]")
    specs = form.coefficients
    unknown = sorted(set(table) - set(specs))
    if unknown:
        raise _fail(
            path,
            f"unknown key coefficients.{unknown[0]} for form {form.name!r}; "
            "remove it or fix its spelling (see the form's coefficient list)",
        )
    missing = [k for k, s in specs.items() if s.required and k not in table]
    if missing:
        meaning = specs[missing[0]].meaning
        raise _fail(
            path,
            f"missing required key coefficients.{missing[0]}"
            + (f" ({meaning})" if meaning else "")
            + f'; add it as {{ value = ..., unit = "{specs[missing[0]].unit}", '
            + 'source = "..." }',
        )
    out: dict[str, Coefficient] = {}
    for key, spec in specs.items():
        if key not in table:
            continue
        entry = table[key]
        where = f"coefficients.{key}"
        if not isinstance(entry, dict):
            raise _fail(
                path,
                f'{where} must be a table {{ value = ..., unit = "{spec.unit}", '
                f'source = "..." }}, got {type(entry).__name__} {entry!r}',
            )
        fields = ("value", "unit", "source")
        _check_keys(path, f"{where}.", entry, set(fields), fields)
        value = _number(path, f"{where}.value", entry["value"])
        unit = _text(path, f"{where}.unit", entry["unit"])
        source = _text(path, f"{where}.source", entry["source"])
        if unit != spec.unit:
            raise _fail(
                path, f"{where}.unit is {unit!r} but must be {spec.unit!r}; convert the value"
            )
        ok, wording = _SIGNS[spec.sign]
        if not ok(value):
            what = f" ({spec.meaning})" if spec.meaning else ""
            raise _fail(
                path, f"{where}.value = {value!r} has the wrong sign{what}: it must be {wording}"
            )
        if spec.sign == "positive" and value < MIN_POSITIVE:
            raise _fail(path, f"{where}.value = {value!r} is too small: it must be at least "
                        f"{MIN_POSITIVE:g} {spec.unit}")
        out[key] = Coefficient(value=value, unit=unit, source=source)
    return out


def _read_inputs(path: Path, table: object, form: FormSpec) -> tuple[InputSpec, ...]:
    if not isinstance(table, dict):
        raise _fail(path, "inputs must be a table of tables [inputs.<name>]")
    names = [n for n, _ in form.inputs]
    unknown = sorted(set(table) - set(names))
    if unknown:
        raise _fail(
            path, f"unknown input inputs.{unknown[0]} for form {form.name!r}; inputs are {names}"
        )
    out = []
    for name, model_unit in form.inputs:
        where = f"inputs.{name}"
        if name not in table:
            if form.inputs_optional:
                continue
            raise _fail(path, f"missing required table [{where}] (unit, min, max, source); add it")
        entry = table[name]
        if not isinstance(entry, dict):
            raise _fail(path, f"{where} must be a table with unit, min, max, source")
        _check_keys(
            path,
            f"{where}.",
            entry,
            {"unit", "min", "max", "source"},
            ("unit", "min", "max", "source"),
        )
        unit = _text(path, f"{where}.unit", entry["unit"])
        lo = _number(path, f"{where}.min", entry["min"])
        hi = _number(path, f"{where}.max", entry["max"])
        source = _text(path, f"{where}.source", entry["source"])
        if model_unit == "rad" and unit in _ANGLE_UNITS:
            scale = _ANGLE_UNITS[unit]
        elif unit == model_unit:
            scale = 1.0
        else:
            allowed = "'rad' or 'deg'" if model_unit == "rad" else repr(model_unit)
            raise _fail(path, f"{where}.unit is {unit!r} but must be {allowed}")
        if not lo < hi:
            raise _fail(path, f"{where}: min = {lo!r} must be smaller than max = {hi!r}")
        out.append(
            InputSpec(name=name, unit=model_unit, lower=lo * scale, upper=hi * scale, source=source)
        )
    return tuple(out)
