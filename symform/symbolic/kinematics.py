"""Frames and Euler-angle kinematics (the paper's Eq 2-4).

The body-to-inertial rotation ``J1`` (Eq 3) is the product of three elementary
rotations in the ZYX (yaw-pitch-roll) order, and ``J2`` (Eq 4) is *derived*: the
body angular velocity is the sum of the three Euler-angle rates, each carried into
the body frame by the elementary rotations that follow it; ``J2`` is the inverse of
that map. Nothing here is typed as the final matrix.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import sympy as sp

from symform._checks import as_real
from symform.errors import GimbalLockError, ModelError
from symform.symbolic._safe import as_expr, as_matrix

__all__ = [
    "rotation_x",
    "rotation_y",
    "rotation_z",
    "skew",
    "unskew",
    "J1",
    "J2",
    "euler_rate_map",
    "J1_numeric",
    "J2_numeric",
    "check_gimbal_lock",
    "GIMBAL_LOCK_TOLERANCE",
]

#: ``|cos(theta)|`` below this is treated as gimbal lock when evaluating J2 numerically.
GIMBAL_LOCK_TOLERANCE = 1e-9

_PHI, _THETA, _PSI = sp.symbols("phi theta psi", real=True)


def rotation_x(angle) -> sp.Matrix:
    """Elementary rotation about the x axis (roll), body to rotated frame.

    Parameters
    ----------
    angle : sympy expression or number
        Rotation angle in rad.

    Returns
    -------
    sympy.Matrix
        ``[[1, 0, 0], [0, c, -s], [0, s, c]]``.
    """
    angle = as_expr(angle, "angle")
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])


def rotation_y(angle) -> sp.Matrix:
    """Elementary rotation about the y axis (pitch): ``[[c, 0, s], [0, 1, 0], [-s, 0, c]]``."""
    angle = as_expr(angle, "angle")
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rotation_z(angle) -> sp.Matrix:
    """Elementary rotation about the z axis (yaw): ``[[c, -s, 0], [s, c, 0], [0, 0, 1]]``."""
    angle = as_expr(angle, "angle")
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _vector3(v, what: str) -> sp.Matrix:
    m = as_matrix(v, what)
    if m.shape == (1, 3):
        m = m.T
    if m.shape != (3, 1):
        raise ModelError(f"{what} must be a 3-vector, got shape {m.shape}; pass three components")
    return m


def skew(v) -> sp.Matrix:
    """Skew-symmetric cross-product matrix, ``skew(a) * b == a x b``.

    Parameters
    ----------
    v : sequence of three expressions or 3x1 / 1x3 sympy.Matrix

    Returns
    -------
    sympy.Matrix
        ``[[0, -v3, v2], [v3, 0, -v1], [-v2, v1, 0]]`` (Fossen's S(v)).
    """
    a = _vector3(v, "skew(v): v")
    return sp.Matrix([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def unskew(S: sp.Matrix) -> sp.Matrix:
    """The vector ``v`` with ``skew(v) == S`` (S must be 3x3 skew-symmetric)."""
    S = as_matrix(S, "unskew(S): S")
    if S.shape != (3, 3):
        raise ModelError(f"unskew(S): S must be 3x3, got shape {S.shape}")
    return sp.Matrix([S[2, 1], S[0, 2], S[1, 0]])


@lru_cache(maxsize=1)
def _j1_generic() -> sp.Matrix:
    # ZYX convention: yaw first, then pitch, then roll (Eq 3).
    return rotation_z(_PSI) * rotation_y(_THETA) * rotation_x(_PHI)


def euler_rate_map(phi=_PHI, theta=_THETA) -> sp.Matrix:
    """Map from Euler-angle rates to body rates, ``x_r = T(phi, theta) eta2_dot``.

    The roll rate acts about the body x axis directly; the pitch rate about the
    intermediate y axis, carried to the body by ``Rx(phi)^T``; the yaw rate about the
    inertial z axis, carried by ``Rx(phi)^T Ry(theta)^T``. ``J2`` (Eq 4) is its inverse.
    """
    e1, e2, e3 = (sp.eye(3).col(k) for k in range(3))
    return sp.Matrix.hstack(
        e1,
        rotation_x(phi).T * e2,
        rotation_x(phi).T * rotation_y(theta).T * e3,
    )


@lru_cache(maxsize=1)
def _j2_generic() -> sp.Matrix:
    inverse = euler_rate_map(_PHI, _THETA).inv()
    return inverse.applyfunc(lambda e: sp.trigsimp(sp.simplify(e)))


def _subs_angles(M: sp.Matrix, phi, theta, psi) -> sp.Matrix:
    values = {_PHI: as_expr(phi, "phi"), _THETA: as_expr(theta, "theta"), _PSI: as_expr(psi, "psi")}
    return M.xreplace(values)


def J1(phi=_PHI, theta=_THETA, psi=_PSI) -> sp.Matrix:
    """Body-to-inertial rotation of linear velocities, Eq 3: ``eta1_dot = J1 x_v``.

    Built as ``Rz(psi) Ry(theta) Rx(phi)`` (ZYX Euler angles).

    Parameters
    ----------
    phi, theta, psi : sympy expressions or numbers
        Roll, pitch and yaw in rad (default: the real symbols ``phi, theta, psi``).

    Returns
    -------
    sympy.Matrix
        3x3 rotation matrix (orthogonal, determinant 1).
    """
    return _subs_angles(_j1_generic(), phi, theta, psi)


def J2(phi=_PHI, theta=_THETA, psi=_PSI) -> sp.Matrix:
    """Body rates to Euler-angle rates, Eq 4: ``eta2_dot = J2 x_r``.

    Derived as the inverse of :func:`euler_rate_map`; the result is
    ``[[1, s(phi) t(theta), c(phi) t(theta)], [0, c(phi), -s(phi)],
    [0, s(phi)/c(theta), c(phi)/c(theta)]]``. ``psi`` does not appear; it is
    accepted for symmetry with :func:`J1`.

    Raises
    ------
    GimbalLockError
        If ``theta`` is a number with ``|cos(theta)|`` ~ 0 (J2 is singular there).
    """
    theta = as_expr(theta, "theta")
    if theta.is_number:
        check_gimbal_lock(float(theta))
    return _subs_angles(_j2_generic(), phi, theta, psi)


def check_gimbal_lock(theta: float, tol: float = GIMBAL_LOCK_TOLERANCE) -> None:
    """Raise :class:`GimbalLockError` if ``J2`` is singular at pitch ``theta``.

    Parameters
    ----------
    theta : float
        Pitch angle in rad.
    tol : float
        Smallest acceptable ``|cos(theta)|``.
    """
    theta = as_real(theta, "pitch theta", error=ModelError)
    c = math.cos(theta)
    if abs(c) < tol:
        raise GimbalLockError(
            f"J2 (Eq 4) is singular at pitch theta = {theta:.6g} rad "
            f"({math.degrees(theta):.6g} deg, |cos(theta)| = {abs(c):.3g}): Euler angles "
            "lock at theta = +-90 deg; choose a pitch away from +-pi/2 or use a "
            "quaternion attitude representation"
        )


@lru_cache(maxsize=1)
def _numeric_functions():
    j1 = sp.lambdify((_PHI, _THETA, _PSI), _j1_generic(), modules="numpy")
    j2 = sp.lambdify((_PHI, _THETA, _PSI), _j2_generic(), modules="numpy")
    return j1, j2


def J1_numeric(phi: float, theta: float, psi: float) -> np.ndarray:
    """Eq 3 evaluated as a float 3x3 numpy array."""
    phi, theta, psi = (as_real(a, n, error=ModelError)
                       for a, n in ((phi, "phi"), (theta, "theta"), (psi, "psi")))
    return np.asarray(_numeric_functions()[0](phi, theta, psi), dtype=float)


def J2_numeric(phi: float, theta: float, psi: float = 0.0) -> np.ndarray:
    """Eq 4 evaluated as a float 3x3 numpy array.

    Raises
    ------
    GimbalLockError
        At ``|cos(theta)|`` below :data:`GIMBAL_LOCK_TOLERANCE`.
    """
    phi, theta, psi = (as_real(a, n, error=ModelError)
                       for a, n in ((phi, "phi"), (theta, "theta"), (psi, "psi")))
    check_gimbal_lock(theta)
    return np.asarray(_numeric_functions()[1](phi, theta, psi), dtype=float)
