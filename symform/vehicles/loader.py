"""``load(name_or_path)``: vehicle TOML file -> :class:`~symform.symbolic.SymbolicModel`."""

from __future__ import annotations

import contextvars
import importlib
import os
import re
from functools import lru_cache
from pathlib import Path

from symform._checks import describe
from symform._files import short_path
from symform.errors import InputTypeError, ModelError
from symform.symbolic import SymbolicModel
from symform.vehicles.schema import parse_toml, read_vehicle_file, read_vehicle_header

__all__ = ["load", "builtin_names", "builtin_path", "resolve_model_path", "DATA_DIR", "FORMS",
           "MAX_BASE_DEPTH"]

DATA_DIR = Path(__file__).resolve().parent / "data"

#: form name -> module defining ``FORM`` (a FormSpec) and ``build(vehicle_file)``.
FORMS = {
    "speed-scaled-3dof": "symform.vehicles.paper3dof",
    "prestero-6dof": "symform.vehicles.prestero",
    "horizontal-plane-reduction": "symform.vehicles.reduction",
}


def builtin_names() -> list[str]:
    """Names of the vehicles shipped in ``symform/vehicles/data``."""
    return sorted(p.stem for p in DATA_DIR.glob("*.toml"))


#: Longest built-in name or vehicle path accepted (before any file-system call).
MAX_NAME_CHARS = 1024
#: Deepest chain of derived vehicles (``vehicle.base`` of a ``vehicle.base`` ...).
MAX_BASE_DEPTH = 8
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


def builtin_path(name: str) -> Path:
    """Path of the built-in vehicle ``name``."""
    path = DATA_DIR / f"{name}.toml" if _NAME.fullmatch(name) else None
    if path is None or not path.is_file():
        raise ModelError(
            f"unknown vehicle {describe(name)}; built-in vehicles are {builtin_names()} "
            "(or give the path of a .toml file)"
        )
    return path


def resolve_model_path(
    name_or_path: str | os.PathLike, *, relative_to: str | os.PathLike | None = None
) -> Path:
    """The vehicle TOML file a built-in name or a user path refers to.

    Parameters
    ----------
    name_or_path : str or path-like
        A built-in name (no separator, no ``.toml`` suffix) or the path of a vehicle
        file, which must end in ``.toml``.
    relative_to : path-like, optional
        Directory a relative path is taken from (e.g. the folder of a fleet spec or
        of a deriving vehicle file); default: the working directory.

    Returns
    -------
    pathlib.Path
        The built-in file, or the user's path (absolute if ``relative_to`` was given);
        whether the file exists and is readable is checked when it is read.

    Raises
    ------
    InputTypeError
        ``name_or_path`` is neither a string nor path-like.
    ModelError
        An unknown built-in name, an empty or overlong name, or a path that does not
        end in ``.toml``.
    """
    if isinstance(name_or_path, os.PathLike):
        text = os.fspath(name_or_path)
        if not isinstance(text, str):
            raise InputTypeError(f"vehicle path must be text, got {describe(text)}")
        is_path = True
    elif isinstance(name_or_path, str):
        text = name_or_path
        is_path = text.endswith(".toml") or any(sep in text for sep in (os.sep, "/"))
    else:
        raise InputTypeError(
            f"vehicle must be a built-in name or a path, got {type(name_or_path).__name__} "
            f"{describe(name_or_path)}; built-in vehicles are {builtin_names()}"
        )
    if not text.strip():
        raise ModelError(
            f"vehicle name is empty; give a built-in name ({builtin_names()}) or a .toml path"
        )
    if len(text) > MAX_NAME_CHARS:
        raise ModelError(
            f"vehicle name or path {describe(text)} is {len(text)} characters long; give a "
            f"built-in name or a .toml path of at most {MAX_NAME_CHARS} characters"
        )
    if "\0" in text:
        raise ModelError(f"vehicle name or path {describe(text)} contains a NUL byte")
    if not is_path:
        return builtin_path(text)
    path = Path(text).expanduser()
    if path.suffix.lower() != ".toml":
        raise ModelError(
            f"vehicle file {short_path(text)} does not end in .toml; a vehicle file is a TOML "
            f"file named <name>.toml (built-in vehicles: {builtin_names()})"
        )
    if relative_to is not None and not path.is_absolute():
        path = Path(relative_to) / path
    return path


_LOADING: contextvars.ContextVar[tuple[Path, ...]] = contextvars.ContextVar(
    "symform_vehicle_loading", default=()
)


def load(name_or_path: str | os.PathLike) -> SymbolicModel:
    """Load a vehicle model.

    Parameters
    ----------
    name_or_path : str or path-like
        A built-in name (``"paper-remus-3dof"``, ``"remus100"``, ``"remus100-3dof"``)
        resolved to ``symform/vehicles/data/<name>.toml``, or the path of a user's
        vehicle TOML file (any path ending in ``.toml`` or containing a separator).

    Returns
    -------
    SymbolicModel
        ``x_dot = f(x, u)`` with every coefficient substituted, the input bounds and,
        for 6DOF forms, the Fossen pieces ``M, C, D, g``.

    Raises
    ------
    ModelError
        One line naming the file and the key: syntax error, a string where a number
        belongs, NaN or inf, a missing or unknown key, a wrong unit or sign.
    """
    path = resolve_model_path(name_or_path).resolve()
    chain = _LOADING.get()
    if path in chain:
        loop = " -> ".join(p.name for p in (*chain[chain.index(path):], path))
        raise ModelError(
            f"{short_path(chain[-1])}: vehicle.base forms a cycle ({loop}); a derived vehicle "
            "must end at a vehicle with its own coefficients"
        )
    if len(chain) >= MAX_BASE_DEPTH:
        raise ModelError(
            f"{short_path(chain[0])}: the chain of vehicle.base files is deeper than "
            f"{MAX_BASE_DEPTH} ({' -> '.join(p.name for p in chain[:3])} -> ...); derive "
            "from the 6DOF file directly"
        )
    token = _LOADING.set((*chain, path))
    try:
        model = _load_cached(path, _mtime(path))
        if any(_mtime(Path(dep)) != stamp for dep, stamp in model.metadata.get("depends_on", ())):
            _load_cached.cache_clear()  # a base file of a reduction was edited
            model = _load_cached(path, _mtime(path))
    finally:
        _LOADING.reset(token)
    return model


def _mtime(path: Path) -> int:
    try:
        return path.stat().st_mtime_ns
    except OSError:
        return -1


@lru_cache(maxsize=32)
def _load_cached(path: Path, mtime: int) -> SymbolicModel:
    # SymbolicModel is frozen, so sharing the cached object is safe; the mtime in
    # the key reloads a user file that was edited.
    data = parse_toml(path)
    header = read_vehicle_header(path, data)
    form_name = header["form"]
    if form_name not in FORMS:
        raise ModelError(
            f"{path}: vehicle.form = {form_name!r} is not a known model form; "
            f"use one of {sorted(FORMS)}"
        )
    module = importlib.import_module(FORMS[form_name])
    vehicle_file = read_vehicle_file(path, data, module.FORM)
    return module.build(vehicle_file)
