"""Straight-path following kinematics (the paper's Eq 20-23).

A straight path through ``(x0, y0)`` at angle ``beta`` to the inertial x axis has
its own frame ``Rz(beta)``. The cross-track distance ``d_perp`` is the path-frame
y coordinate of the vehicle, ``d_perp = [Rz(beta)^T (p - p0)]_y``, and the heading
relative to the path is ``theta_p = psi - beta`` (Eq 20; the paper calls it theta,
here ``theta_p`` so it cannot clash with pitch). Differentiating with
``p_dot = J1 x_v`` gives ``d_perp_dot = [Rz(beta)^T Rz(psi) x_v]_y =
[Rz(theta_p) x_v]_y = u sin(theta_p) + v cos(theta_p)`` in the horizontal plane
(Eq 22) and ``theta_p_dot = psi_dot = r`` (Eq 21). Linearizing about the trim
``u = U, v = 0, theta_p = 0`` gives ``d_perp_dot = v + U theta_p`` (Eq 23).

In 3D (6DOF vehicles) the path is straight and level at a depth ``z_path`` (z down).
The path-frame velocity is ``Rz(beta)^T J1(phi, theta, psi) x_v = J1(phi, theta,
theta_p) x_v`` (rotations about z compose), whose x, y, z rows are the along-track
speed, ``d_perp_dot`` and the depth-error rate ``d_z_dot`` of ``d_z = z - z_path``;
``theta_p_dot`` is the yaw row of ``J2 x_r`` (Eq 4). With ``phi = theta = w = 0``
they reduce to Eq 21-22. :func:`augment_path_following_3d_symbolic` writes a 6DOF
model in these states (``u v w p q r phi theta theta_p d_perp d_z``).
"""

from __future__ import annotations

from dataclasses import replace

import sympy as sp

from symform.errors import ModelError
from symform.symbolic._safe import as_expr
from symform.symbolic.identities import is_trig_zero
from symform.symbolic.kinematics import J1, J2, rotation_z
from symform.symbolic.model import SymbolicModel

__all__ = [
    "THETA_P",
    "D_PERP",
    "path_heading",
    "cross_track_distance",
    "inertial_cross_track_rate",
    "cross_track_rate",
    "path_heading_rate",
    "linearized_cross_track_rate",
    "augment_path_following_symbolic",
    "D_Z",
    "PATH_STATES_3D",
    "path_frame_velocity",
    "along_track_rate_3d",
    "cross_track_rate_3d",
    "depth_error_rate",
    "path_heading_rate_3d",
    "along_track_error_rate_3d",
    "path_rates_3d",
    "linearized_path_rates_3d",
    "augment_path_following_3d_symbolic",
]

#: Heading relative to the path (the paper's theta, Eq 20).
THETA_P = sp.Symbol("theta_p", real=True)
#: Perpendicular (cross-track) distance from the path (Eq 22).
D_PERP = sp.Symbol("d_perp", real=True)
#: Vertical-track (depth) error ``z - z_path`` (z down) of a level 3D path.
D_Z = sp.Symbol("d_z", real=True)
#: State order of a 6DOF vehicle in path coordinates (x, y, z, psi replaced).
PATH_STATES_3D = ("u", "v", "w", "p", "q", "r", "phi", "theta", "theta_p", "d_perp", "d_z")

_u, _v, _r, _x, _y, _psi = sp.symbols("u v r x y psi", real=True)
_w, _p, _q, _phi, _theta = sp.symbols("w p q phi theta", real=True)


def path_heading(psi=_psi, beta=0):
    """Eq 20: ``theta_p = psi - beta``."""
    return as_expr(psi, "psi") - as_expr(beta, "beta")


def cross_track_distance(x=_x, y=_y, beta=0, x0=0, y0=0):
    """Signed distance of ``(x, y)`` from the path through ``(x0, y0)`` at angle ``beta``.

    ``d_perp = [Rz(beta)^T (p - p0)]_y = -(x - x0) sin(beta) + (y - y0) cos(beta)``
    (positive to the left of the path direction, z down).
    """
    dx = as_expr(x, "x") - as_expr(x0, "x0")
    offset = sp.Matrix([dx, as_expr(y, "y") - as_expr(y0, "y0"), 0])
    return sp.expand((rotation_z(beta).T * offset)[1])


def inertial_cross_track_rate(x_dot, y_dot, beta=0):
    """Time derivative of :func:`cross_track_distance` for a constant path.

    ``d_perp_dot = -x_dot sin(beta) + y_dot cos(beta)``, obtained by differentiating
    ``d_perp`` with ``x, y`` functions of time.
    """
    t = sp.Dummy("t")
    X, Y = sp.Function("X")(t), sp.Function("Y")(t)
    rate = sp.diff(cross_track_distance(X, Y, beta), t)
    return rate.xreplace({X.diff(t): as_expr(x_dot, "x_dot"), Y.diff(t): as_expr(y_dot, "y_dot")})


def cross_track_rate(u=_u, v=_v, theta_p=THETA_P):
    """Eq 22: ``d_perp_dot = [Rz(theta_p) [u, v, 0]]_y = u sin(theta_p) + v cos(theta_p)``.

    The path-frame velocity is ``Rz(beta)^T Rz(psi) x_v``; since rotations about the
    same axis compose, ``Rz(beta)^T Rz(psi) = Rz(psi - beta) = Rz(theta_p)`` (proved in
    ``tests/symbolic/test_path_following.py`` and in the derivation report).
    """
    return (rotation_z(theta_p) * sp.Matrix([u, v, 0]))[1]


def path_heading_rate(p=0, q=0, r=_r, phi=0, theta=0):
    """Eq 21: ``theta_p_dot = psi_dot`` (constant ``beta``), the yaw row of ``J2 x_r``.

    In the horizontal plane (``phi = theta = 0``) this is ``r``.
    """
    return sp.expand((J2(phi, theta, 0) * sp.Matrix([p, q, r]))[2])


def linearized_cross_track_rate(U, u=_u, v=_v, theta_p=THETA_P):
    """Eq 23: first-order Taylor expansion of Eq 22 about ``u = U, v = 0, theta_p = 0``.

    Returns ``d_perp_dot ~ v + U theta_p`` written in deviation variables (``u``
    enters as ``u - U`` with a zero coefficient), e.g. ``v + 1.5 theta_p`` at
    ``U = 1.5`` m/s.
    """
    U = as_expr(U, "U")
    f = cross_track_rate(u, v, theta_p)
    trim = {u: U, v: 0, theta_p: 0}
    variables = (u, v, theta_p)
    deviations = (u - U, v, theta_p)
    linear = f.xreplace(trim) + sum(
        sp.diff(f, s).xreplace(trim) * d for s, d in zip(variables, deviations)
    )
    return sp.expand(linear)


def augment_path_following_symbolic(model: SymbolicModel, beta=0) -> SymbolicModel:
    """Replace ``psi`` (and ``x, y``) of a model by the path states ``theta_p, d_perp``.

    ``psi`` is replaced in place by ``theta_p`` (its equation becomes Eq 21, psi
    substituted by ``theta_p + beta`` everywhere); the inertial ``x, y`` states, if
    present, are removed; ``d_perp`` is appended with Eq 22 (for a 6DOF model, the
    exact ``[Rz(beta)^T (x_dot, y_dot)]_y`` of the model's own kinematics, which is
    ``y_dot`` at ``psi = theta_p``).

    Parameters
    ----------
    model : SymbolicModel
        Horizontal-plane (states include ``u, v, r, psi``) or 6DOF model.
    beta : number or sympy expression
        Path angle (rad), constant.

    Returns
    -------
    SymbolicModel
        E.g. ``u v r psi -> u v r theta_p d_perp`` (the state order of Eq 24).

    Raises
    ------
    ModelError
        If the model has no ``psi``, has ``x`` without ``y``, already uses the names
        ``theta_p``/``d_perp``, or other equations depend on ``x, y`` (then the
        dynamics are not translation invariant and cannot be written in path states).
    """
    names = model.states
    if "psi" not in names:
        raise ModelError(
            f"model {model.name!r} has no yaw state 'psi' (states {names}); path following "
            "needs a heading state named psi"
        )
    for taken in (str(THETA_P), str(D_PERP)):
        if taken in names + model.inputs:
            raise ModelError(
                f"model {model.name!r} already has a state or input {taken!r}; it is already "
                "augmented or uses a reserved path-following name"
            )
    has_x, has_y = "x" in names, "y" in names
    if has_x != has_y:
        raise ModelError(
            f"model {model.name!r} has only one of the inertial states x, y; give both or neither"
        )
    beta = as_expr(beta, "beta")
    psi = model.state("psi")
    rows = dict(zip(model.x, list(model.f)))
    if has_x:
        x_s, y_s = model.state("x"), model.state("y")
        x_dot, y_dot = rows[x_s], rows[y_s]
        for sym, expr in rows.items():
            if sym not in (x_s, y_s) and expr.free_symbols & {x_s, y_s}:
                raise ModelError(
                    f"model {model.name!r}: the equation of {sym} depends on x or y; path "
                    "states need dynamics that do not depend on the inertial position"
                )
        removed = {x_s, y_s}
    else:
        for needed in ("u", "v"):
            if needed not in names:
                raise ModelError(
                    f"model {model.name!r} has neither x, y nor {needed!r}; a horizontal-plane "
                    "model needs surge u and sway v for Eq 22"
                )
        planar = J1(0, 0, psi) * sp.Matrix([model.state("u"), model.state("v"), 0])
        x_dot, y_dot = planar[0], planar[1]
        removed = set()

    b = sp.Dummy("beta")
    shifted = {psi: THETA_P + b}
    rate_b = inertial_cross_track_rate(x_dot, y_dot, b).xreplace(shifted)
    if is_trig_zero(sp.diff(rate_b, b)):
        # Independent of the path angle (rotation-covariant kinematics): evaluate at 0.
        d_perp_dot = sp.expand(rate_b.xreplace({b: 0}))
    else:
        d_perp_dot = rate_b.xreplace({b: beta})

    to_path = {psi: THETA_P + beta}
    new_x, new_f = [], []
    for sym, expr in rows.items():
        if sym in removed:
            continue
        new_x.append(THETA_P if sym == psi else sym)
        new_f.append(expr.xreplace(to_path))
    new_x.append(D_PERP)
    new_f.append(d_perp_dot)
    metadata = dict(model.metadata)
    metadata["path_angle"] = float(beta) if beta.is_number else str(beta)
    return replace(
        model,
        name=f"{model.name}+path",
        x=tuple(new_x),
        f=sp.Matrix(new_f),
        g=None if model.g is None else model.g.xreplace(to_path),
        description=(model.description + " " if model.description else "")
        + "Augmented with the path-following states theta_p, d_perp (Eq 20-22).",
        metadata=metadata,
    )


# --------------------------------------------------------------------------- 3D (6DOF)
def path_frame_velocity(u=_u, v=_v, w=_w, phi=_phi, theta=_theta, theta_p=THETA_P):
    """Velocity in the frame of a straight level path: ``Rz(beta)^T J1 x_v``.

    ``Rz(beta)^T J1(phi, theta, psi) = Rz(beta)^T Rz(psi) Ry(theta) Rx(phi) =
    J1(phi, theta, psi - beta)``, so the result depends on the path only through
    ``theta_p = psi - beta``: ``J1(phi, theta, theta_p) [u, v, w]``. Its rows are the
    along-track speed, ``d_perp_dot`` and ``d_z_dot``.
    """
    return J1(phi, theta, theta_p) * sp.Matrix([u, v, w])


def along_track_rate_3d(u=_u, v=_v, w=_w, phi=_phi, theta=_theta, theta_p=THETA_P):
    """Along-track speed ``[J1(phi, theta, theta_p) x_v]_x`` (``u cos theta_p - v sin
    theta_p`` in the horizontal plane)."""
    return sp.expand(path_frame_velocity(u, v, w, phi, theta, theta_p)[0])


def cross_track_rate_3d(u=_u, v=_v, w=_w, phi=_phi, theta=_theta, theta_p=THETA_P):
    """``d_perp_dot = [Rz(beta)^T J1 x_v]_y``; Eq 22 at ``phi = theta = w = 0``."""
    return sp.expand(path_frame_velocity(u, v, w, phi, theta, theta_p)[1])


def depth_error_rate(u=_u, v=_v, w=_w, phi=_phi, theta=_theta):
    """``d_z_dot = z_dot = [J1 x_v]_z = -u sin(theta) + v cos(theta) sin(phi) + w
    cos(theta) cos(phi)`` (independent of heading and path angle)."""
    return sp.expand((J1(phi, theta, 0) * sp.Matrix([u, v, w]))[2])


def path_heading_rate_3d(p=_p, q=_q, r=_r, phi=_phi, theta=_theta):
    """``theta_p_dot = psi_dot = [J2 x_r]_psi = (q sin(phi) + r cos(phi)) / cos(theta)``
    (Eq 4); ``r`` in the horizontal plane (Eq 21)."""
    return path_heading_rate(p, q, r, phi, theta)


def along_track_error_rate_3d(leader, follower):
    """Eq 11 projected on parallel straight level paths: ``e_x_dot = s_dot_0 - s_dot_i``.

    Parameters
    ----------
    leader, follower : sequence
        ``(u, v, w, phi, theta, theta_p)`` of each vehicle (symbols or numbers).

    Returns
    -------
    sympy.Expr
        The difference of the along-track speeds :func:`along_track_rate_3d`; it
        linearizes to ``u_0 - u_i`` at a trim with zero attitude and ``v = w = 0``
        (the paper's Eq 26).
    """
    return along_track_rate_3d(*leader) - along_track_rate_3d(*follower)


def path_rates_3d(model: SymbolicModel, beta=0) -> dict[str, sp.Expr]:
    """The path-coordinate rates of a 6DOF model from its own kinematics rows.

    ``psi`` is substituted by ``theta_p + beta``; the rates are
    ``s_dot = [Rz(beta)^T p_dot]_x`` (along track), ``d_perp_dot = [Rz(beta)^T
    p_dot]_y`` and ``d_z_dot = z_dot``, with ``p_dot`` the model's ``x, y, z`` rows
    (Eq 3) and ``theta_p_dot`` its ``psi`` row (Eq 4). Where the result does not
    depend on ``beta`` (rotation-covariant kinematics) it is given at ``beta = 0``.

    Parameters
    ----------
    model : SymbolicModel
        6DOF model with states ``x y z phi theta psi`` (and body velocities).
    beta : number or sympy expression
        Path angle (rad) in the horizontal plane.

    Returns
    -------
    dict
        ``{"s": ..., "d_perp": ..., "d_z": ..., "theta_p": ...}`` in the model's
        symbols with ``theta_p`` for ``psi``.

    Raises
    ------
    ModelError
        A state is missing, or another equation depends on ``x, y, z`` (the dynamics
        are then not translation invariant and cannot be written in path states).
    """
    names = model.states
    missing = [n for n in ("x", "y", "z", "phi", "theta", "psi") if n not in names]
    if missing:
        raise ModelError(
            f"model {model.name!r} has no states {missing} (states {names}); 3D path following "
            "needs a 6DOF model with x y z phi theta psi"
        )
    for taken in (str(THETA_P), str(D_PERP), str(D_Z)):
        if taken in names + model.inputs:
            raise ModelError(
                f"model {model.name!r} already has a state or input {taken!r}; it is already "
                "augmented or uses a reserved path-following name"
            )
    rows = dict(zip(model.x, list(model.f)))
    position = [model.state(n) for n in ("x", "y", "z")]
    for sym, expr in rows.items():
        if sym not in position and expr.free_symbols & set(position):
            raise ModelError(
                f"model {model.name!r}: the equation of {sym} depends on x, y or z; path "
                "states need dynamics that do not depend on the inertial position"
            )
    psi = model.state("psi")
    b = sp.Dummy("beta")
    beta = as_expr(beta, "beta")
    shifted = {psi: THETA_P + b}
    x_dot, y_dot, z_dot = (rows[s].xreplace(shifted) for s in position)
    rot = rotation_z(b).T * sp.Matrix([x_dot, y_dot, 0])
    out = {}
    for key, expr in (("s", rot[0]), ("d_perp", rot[1]), ("d_z", z_dot),
                      ("theta_p", rows[psi].xreplace(shifted))):
        if is_trig_zero(sp.diff(expr, b)):
            out[key] = sp.expand(expr.xreplace({b: 0}))
        else:
            out[key] = expr.xreplace({b: beta})
    return out


def linearized_path_rates_3d(trim: dict | None = None):
    """Jacobian of the 3D path rates (``s, d_perp, d_z, theta_p``) at a straight trim.

    Parameters
    ----------
    trim : dict, optional
        Values of ``u v w phi theta theta_p`` (symbols or numbers); by default the
        symbols ``U V W Phi Theta Theta_p`` of a general (not body-level) trim.

    Returns
    -------
    (rows, columns, sympy.Matrix)
        ``rows = ("s", "d_perp", "d_z", "theta_p")``, ``columns = ("u", "v", "w",
        "p", "q", "r", "phi", "theta", "theta_p")`` and the 4x9 Jacobian at the trim
        (with ``p = q = r = 0``).
    """
    columns = ("u", "v", "w", "p", "q", "r", "phi", "theta", "theta_p")
    syms = dict(zip(columns, (_u, _v, _w, _p, _q, _r, _phi, _theta, THETA_P)))
    if trim is None:
        trim = dict(zip(("u", "v", "w", "phi", "theta", "theta_p"),
                        sp.symbols("U V W Phi Theta Theta_p", real=True)))
    args = (_u, _v, _w, _phi, _theta, THETA_P)
    rates = sp.Matrix([
        along_track_rate_3d(*args),
        cross_track_rate_3d(*args),
        depth_error_rate(*args[:5]),
        path_heading_rate_3d(_p, _q, _r, _phi, _theta),
    ])
    point = {syms[k]: as_expr(trim.get(k, 0), k) for k in columns}
    J = rates.jacobian(sp.Matrix([syms[c] for c in columns])).xreplace(point)
    return ("s", "d_perp", "d_z", "theta_p"), columns, J.applyfunc(sp.simplify)


def augment_path_following_3d_symbolic(model: SymbolicModel, beta=0) -> SymbolicModel:
    """A 6DOF model in 3D path coordinates: ``x y z psi -> theta_p d_perp d_z``.

    Each vehicle follows a straight level path at angle ``beta`` in the horizontal
    plane, at its own lateral offset and depth. The inertial position is replaced by
    the cross-track error ``d_perp`` and the depth error ``d_z = z - z_path`` (their
    rates from :func:`path_rates_3d`: the model's own ``J1 x_v`` rotated into the path
    frame); ``psi`` by ``theta_p = psi - beta``. The along-track position is dropped:
    nothing depends on it, and only the formation error uses its rate
    (:func:`along_track_rate_3d`). Pitch relative to a level path is ``theta`` itself.

    Parameters
    ----------
    model : SymbolicModel
        6DOF vehicle with states ``u v w p q r x y z phi theta psi``.
    beta : number or sympy expression
        Path angle (rad), constant.

    Returns
    -------
    SymbolicModel
        States in the order of :data:`PATH_STATES_3D`.

    Raises
    ------
    ModelError
        Not a 6DOF model, or the dynamics depend on the inertial position (see
        :func:`path_rates_3d`).
    """
    missing = [n for n in PATH_STATES_3D[:8] if n not in model.states]
    if missing:
        raise ModelError(
            f"model {model.name!r} has no states {missing}; 3D path following needs a 6DOF "
            "model (u v w p q r x y z phi theta psi)"
        )
    rates = path_rates_3d(model, beta)
    beta = as_expr(beta, "beta")
    psi = model.state("psi")
    to_path = {psi: THETA_P + beta}
    rows = dict(zip(model.x, list(model.f)))
    new_x, new_f = [], []
    for name in PATH_STATES_3D[:8]:
        sym = model.state(name)
        new_x.append(sym)
        new_f.append(rows[sym].xreplace(to_path))
    new_x += [THETA_P, D_PERP, D_Z]
    new_f += [rates["theta_p"], rates["d_perp"], rates["d_z"]]
    extra = [s for s in model.x if str(s) not in PATH_STATES_3D + ("x", "y", "z", "psi")]
    for sym in extra:  # e.g. actuator states: kept after the path states
        new_x.append(sym)
        new_f.append(rows[sym].xreplace(to_path))
    metadata = dict(model.metadata)
    metadata["path_angle"] = float(beta) if beta.is_number else str(beta)
    return replace(
        model,
        name=f"{model.name}+path3d",
        x=tuple(new_x),
        f=sp.Matrix(new_f),
        g=None if model.g is None else model.g.xreplace(to_path),
        description=(model.description + " " if model.description else "")
        + "Augmented with the 3D path-following states theta_p, d_perp, d_z.",
        metadata=metadata,
    )
