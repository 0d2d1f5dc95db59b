"""symform: symbolic-numeric toolkit for regulating formations of many 6DOF vehicles.

The layers, top to bottom (imports flow one way)::

    symbolic -> vehicles -> numeric -> fleet -> certify / sim -> report -> cli

``symform.vehicle(name_or_path)`` is the usual entry point: it loads a vehicle's
symbolic model and compiles it into a numeric model with ``trim`` and
``linearize``.
"""

from __future__ import annotations

from symform.errors import (
    CertificateError,
    GimbalLockError,
    InputTypeError,
    ModelError,
    ResourceLimitError,
    SimulationError,
    SolverError,
    SpecError,
    SweepError,
    SymformError,
    TrimError,
)

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "vehicle",
    "SymformError",
    "ModelError",
    "GimbalLockError",
    "TrimError",
    "SpecError",
    "SolverError",
    "CertificateError",
    "SimulationError",
    "SweepError",
    "ResourceLimitError",
    "InputTypeError",
]


def vehicle(name_or_path, **options):
    """Load a vehicle and compile it into a numeric model.

    With the cache on (the default), the cache entry is found by a fingerprint of the
    vehicle's source (:func:`symform.vehicles.fingerprint.source_fingerprint`: the TOML
    bytes, those of its base file for derived models, and the building code), so a
    cache hit loads the compiled functions without building the SymPy model;
    ``.symbolic`` is then built on first access.

    Parameters
    ----------
    name_or_path : str or path-like
        A built-in name (``"remus100"``, ``"remus100-3dof"``, ``"paper-remus-3dof"``)
        or the path of a vehicle TOML file.
    **options
        ``cache`` (bool or directory) and ``native`` (bool), passed to
        :class:`symform.numeric.NumericModel`; any other name raises
        :class:`~symform.errors.InputTypeError` listing these.

    Raises
    ------
    ModelError
        An unknown built-in name, a path not ending in ``.toml``, an unreadable,
        special (FIFO, device, directory) or malformed file, out-of-range values, a
        ``vehicle.base`` cycle; always one line naming the path and the key.
    InputTypeError
        ``name_or_path`` of the wrong type, or an unknown option.

    Returns
    -------
    symform.numeric.NumericModel
        With ``.states``, ``.inputs``, ``.symbolic``, ``.rhs``, ``.trim()``,
        ``.linearize()`` and the batch variants.
    """
    from functools import partial

    from symform._checks import check_options
    from symform.numeric import NumericModel
    from symform.vehicles import load
    from symform.vehicles.fingerprint import source_fingerprint
    from symform.vehicles.loader import resolve_model_path

    check_options(options, ("cache", "native"), "symform.vehicle()")
    path = resolve_model_path(name_or_path)  # unknown names, non-.toml paths: ModelError
    if not path.is_absolute():
        # The SymPy model may be built later (lazily): pin a relative path to this cwd.
        name_or_path = path.resolve()
    cache = options.pop("cache", True)
    fingerprint = None if cache is False or cache is None else source_fingerprint(name_or_path)
    if fingerprint is None:
        return NumericModel(load(name_or_path), cache=cache, **options)
    return NumericModel.from_source(
        fingerprint, partial(load, name_or_path), cache, **options,
        reopen=partial(vehicle, name_or_path, cache=cache, **options),
    )
