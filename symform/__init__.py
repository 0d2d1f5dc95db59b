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
        Passed to :class:`symform.numeric.NumericModel` (e.g. ``cache=False``).

    Returns
    -------
    symform.numeric.NumericModel
        With ``.states``, ``.inputs``, ``.symbolic``, ``.rhs``, ``.trim()``,
        ``.linearize()`` and the batch variants.
    """
    from functools import partial

    from symform.numeric import NumericModel
    from symform.vehicles import load
    from symform.vehicles.fingerprint import source_fingerprint
    from symform.vehicles.loader import _resolve

    path = _resolve(name_or_path)  # unknown built-in names raise ModelError here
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
