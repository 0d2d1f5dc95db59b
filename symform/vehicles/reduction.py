"""The ``horizontal-plane-reduction`` form: a 6DOF vehicle restricted to the plane.

The constraint ``w = p = q = 0``, ``phi = theta = 0``, ``z`` fixed and
``stern_plane = 0`` is imposed on the 6DOF equations ``M nu_dot = F(nu, eta, tau)``
*before* solving for the accelerations: the kept rows ``i = (u, v, r)`` read

    M[i, i] nu_dot[i] + M[i, j] nu_dot[j] = F[i],   nu_dot[j] = 0 (j = w, p, q)

so ``nu_dot[i] = M[i, i]^-1 F[i]``: the reduced mass matrix is solved. Taking rows
``i`` of ``M^-1 F`` instead would be wrong: ``M^-1`` couples sway with roll through
``-m z_g`` and yaw with heave/pitch, so those rows contain the roll and pitch
accelerations the full body would have, which the constraint forbids (the
constraint forces of the dropped rows are exactly what keeps them zero).
Kinematics: ``psi_dot = r``, ``x_dot = u cos psi - v sin psi``,
``y_dot = u sin psi + v cos psi`` (Eq 3-4 at ``phi = theta = 0``).
"""

from __future__ import annotations

from pathlib import Path

import sympy as sp

from symform.symbolic import SymbolicModel
from symform.vehicles.schema import FormSpec, VehicleFile

__all__ = ["FORM", "build", "reduce_to_horizontal_plane"]

FORM = FormSpec(
    name="horizontal-plane-reduction",
    coefficients={},
    inputs=(("thrust", "N"), ("rudder", "rad")),
    vehicle_keys=frozenset({"base"}),
    inputs_optional=True,
)

_KEEP = ("u", "v", "r")
_FROZEN_STATES = ("w", "p", "q", "phi", "theta", "z")
_KEPT_STATES = ("u", "v", "r", "psi", "x", "y")


def reduce_to_horizontal_plane(
    base: SymbolicModel, name: str, frozen_inputs=("stern_plane",)
) -> SymbolicModel:
    """Horizontal-plane reduction of a 12-state Fossen-form model.

    Parameters
    ----------
    base : SymbolicModel
        Must carry ``M`` and, in ``metadata["forces"]``, the right-hand side ``F`` of
        ``M nu_dot = F`` (as built by the ``prestero-6dof`` form).
    name : str
        Name of the reduced model.
    frozen_inputs : sequence of str
        Inputs held at zero.

    Returns
    -------
    SymbolicModel
        States ``u v r psi x y``; inputs those of ``base`` less ``frozen_inputs``;
        ``M`` is the reduced 3x3 mass matrix.
    """
    forces = base.metadata.get("forces")
    if base.M is None or forces is None:
        from symform.errors import ModelError

        raise ModelError(
            f"model {base.name!r} has no Fossen-form M and forces; the horizontal-plane "
            "reduction needs a prestero-6dof base vehicle"
        )
    index = {s: i for i, s in enumerate(base.states)}
    zero = {base.state(s): 0 for s in _FROZEN_STATES}
    zero |= {base.input(s): 0 for s in frozen_inputs}
    rows = [index[s] for s in _KEEP]
    M_r = base.M.extract(rows, rows)
    F_r = sp.Matrix([forces[i] for i in rows]).xreplace(zero)
    nu_dot = M_r.inv(method="LU") * F_r.applyfunc(sp.expand)
    u, v, r, psi = (base.state(s) for s in ("u", "v", "r", "psi"))
    eta_dot = sp.Matrix([r, u * sp.cos(psi) - v * sp.sin(psi), u * sp.sin(psi) + v * sp.cos(psi)])
    f = sp.Matrix.vstack(nu_dot, eta_dot)
    inputs = tuple(s for s in base.u if str(s) not in frozen_inputs)
    bounds = {k: b for k, b in base.input_bounds.items() if k not in frozen_inputs}
    metadata = {
        k: base.metadata[k]
        for k in ("reference_speed", "nominal_thrust", "coefficients")
        if k in base.metadata
    }
    metadata |= {"base": base.name, "reduced_mass_matrix": M_r, "reduced_forces": F_r}
    return SymbolicModel(
        name=name,
        x=tuple(base.state(s) for s in _KEPT_STATES),
        u=inputs,
        f=f,
        input_bounds=bounds,
        M=M_r,
        description="",
        metadata=metadata,
    )


def build(vf: VehicleFile) -> SymbolicModel:
    """Load the base vehicle named in ``vehicle.base`` and reduce it to the plane."""
    from dataclasses import replace

    from symform.errors import ModelError
    from symform.vehicles.loader import load, resolve_model_path

    base_name = vf.vehicle.get("base")
    if not isinstance(base_name, str) or not base_name:
        raise vf.error("missing required key vehicle.'base' (the 6DOF vehicle to reduce); add it")
    try:  # a relative path is taken from the reducing file's folder
        base_path = resolve_model_path(base_name, relative_to=vf.path.parent)
    except ModelError as exc:
        raise vf.error(f"vehicle.base: {exc}") from None
    base = load(base_path)  # refuses cycles and chains deeper than MAX_BASE_DEPTH
    reduced = reduce_to_horizontal_plane(base, vf.name)
    bounds = dict(reduced.input_bounds) | vf.input_bounds
    base_file = Path(str(base.metadata.get("source_file", "")))
    depends = tuple(base.metadata.get("depends_on", ()))
    if base_file.is_file():
        depends += ((str(base_file), base_file.stat().st_mtime_ns),)
    meta = dict(reduced.metadata) | {
        "form": FORM.name,
        "source_file": str(vf.path),
        "depends_on": depends,
    }
    return replace(reduced, input_bounds=bounds, description=vf.description, metadata=meta)
