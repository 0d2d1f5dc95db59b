"""Fingerprint of everything a vehicle's model is built from, without building it.

``symform.vehicle(name)`` uses it as the key of the numeric layer's on-disk cache so
that a cache hit skips the SymPy construction entirely (building a 6DOF model from its
TOML costs far more than loading its compiled functions; the numbers are in
``benchmarks/RESULTS.md``). The fingerprint covers

* the bytes of the vehicle file and, for derived forms (``vehicle.base``, e.g.
  ``remus100-3dof``), of every base file it resolves to, recursively;
* the source of the packages that turn those bytes into a model and the model into
  CasADi functions (``symform.symbolic``, ``symform.vehicles``, ``symform.numeric``),
  so editing the code invalidates every entry;
* the SymPy version (the expressions SymPy builds may differ between versions).

The file's path is not part of it: the same content is the same model.
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path

import sympy

from symform._files import parse_toml, read_text_file
from symform.errors import ModelError, SymformError
from symform.vehicles.loader import resolve_model_path

__all__ = ["FINGERPRINT_VERSION", "source_fingerprint", "code_fingerprint"]

FINGERPRINT_VERSION = 2
_PACKAGES = ("symbolic", "vehicles", "numeric")
_MAX_DEPTH = 8  # derived-from-derived chains deeper than this are not fingerprinted


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """SHA-256 over the Python source of the packages that build a numeric vehicle.

    Computed once per process: the process runs the code it imported, so a later
    edit of the files concerns the next process (which sees a new fingerprint).
    """
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for package in _PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            h.update(path.relative_to(root).as_posix().encode() + b"\0")
            h.update(hashlib.sha256(path.read_bytes()).digest())
    return h.hexdigest()


def _base_of(path: Path, data: dict) -> Path | None:
    """The ``vehicle.base`` of a derived vehicle, resolved as the reduction form does."""
    vehicle = data.get("vehicle")
    base = vehicle.get("base") if isinstance(vehicle, dict) else None
    if base is None:
        return None
    if not isinstance(base, str) or not base:
        raise ValueError("vehicle.base is not a name or path")
    return resolve_model_path(base, relative_to=path.parent)


def source_fingerprint(name_or_path: str | os.PathLike) -> str | None:
    """Hex digest identifying the model ``symform.vehicles.load(name_or_path)`` builds.

    Parameters
    ----------
    name_or_path : str or path-like
        A built-in vehicle name or the path of a vehicle TOML file.

    Returns
    -------
    str or None
        ``None`` when the files cannot be read or parsed (or a base chain loops): the
        caller then builds the model, which reports the problem as a
        :class:`~symform.errors.ModelError`.

    Raises
    ------
    ModelError
        An unknown built-in name (the same error as :func:`symform.vehicles.load`).
    """
    h = hashlib.sha256()
    h.update(f"symform-vehicle-fingerprint/{FINGERPRINT_VERSION}\n".encode())
    h.update(f"sympy/{sympy.__version__}\n".encode())
    h.update(code_fingerprint().encode())
    current: str | os.PathLike | None = name_or_path
    seen: set[Path] = set()
    for _ in range(_MAX_DEPTH):
        if current is None:
            return h.hexdigest()
        try:
            path = resolve_model_path(current).resolve()
        except SymformError:
            if not seen:
                raise  # the vehicle itself: the caller's error, as load() reports it
            return None  # a bad base: load() reports it in its own words
        if path in seen:
            return None
        seen.add(path)
        try:
            # Refuses FIFOs, devices and huge files before reading (never blocks).
            text = read_text_file(path, what="vehicle file", error=ModelError)
            current = _base_of(path, parse_toml(text, what="vehicle file", error=ModelError))
        except (SymformError, OSError, ValueError):
            return None  # load() reports the problem in its own words
        h.update(b"|file|" + hashlib.sha256(text.encode("utf-8")).digest())
    return None
