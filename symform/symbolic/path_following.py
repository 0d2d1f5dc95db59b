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
]

#: Heading relative to the path (the paper's theta, Eq 20).
THETA_P = sp.Symbol("theta_p", real=True)
#: Perpendicular (cross-track) distance from the path (Eq 22).
D_PERP = sp.Symbol("d_perp", real=True)

_u, _v, _r, _x, _y, _psi = sp.symbols("u v r x y psi", real=True)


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
