"""Vehicles layer: vehicle data as TOML files and the models built from them.

This layer turns data into a :class:`~symform.symbolic.SymbolicModel` and nothing else;
numbers (trims, linearizations) come from :mod:`symform.numeric`, and the linearized
path-following and formation-error models (Eq 20-27) from :mod:`symform.fleet.vehicle`.

* :func:`load` - a built-in name or a TOML path -> :class:`~symform.symbolic.SymbolicModel`.
* :func:`resolve_model_path` - the TOML file a built-in name or a path refers to.
* :func:`is_six_dof`, :func:`is_planar`, :func:`has_stern_plane` - the kind of a model,
  from its state and input names.

Built-in vehicles (``symform/vehicles/data/*.toml``): ``remus100`` (Prestero's 6DOF
REMUS 100), ``remus100-3dof`` (its horizontal-plane reduction, derived at load time)
and ``paper-remus-3dof`` (nonlinear, linearizes to the paper's Eq 19 at 1.5 m/s).

Adding a vehicle: copy one of the built-in files and change the numbers. Every
coefficient is ``key = { value = ..., unit = "...", source = "..." }``; the
``vehicle.form`` decides which keys, units and signs are required
(``prestero-6dof``: the keys of :data:`symform.vehicles.prestero.FORM`;
``speed-scaled-3dof``: :data:`symform.vehicles.paper3dof.FORM`;
``horizontal-plane-reduction``: ``base = "<name or path of a 6DOF file>"``)::

    [vehicle]
    name = "my-auv"
    form = "prestero-6dof"
    description = "..."

    [inputs.thrust]
    unit = "N"
    min = 0.0
    max = 10.0
    source = "..."
    # [inputs.rudder], [inputs.stern_plane] with unit = "deg" or "rad"

    [coefficients]
    m = { value = 30.48, unit = "kg", source = "..." }
    # ...

then ``symform.vehicle("path/to/my_auv.toml")``. Problems are reported as a one-line
:class:`~symform.errors.ModelError` naming the file and the key.
"""

from symform.vehicles.kind import degrees_of_freedom, has_stern_plane, is_planar, is_six_dof
from symform.vehicles.loader import builtin_names, load, resolve_model_path

__all__ = [
    "load",
    "builtin_names",
    "resolve_model_path",
    "is_six_dof",
    "is_planar",
    "has_stern_plane",
    "degrees_of_freedom",
]
