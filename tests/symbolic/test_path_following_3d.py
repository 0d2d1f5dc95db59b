"""3D straight-path following derived from the 6DOF kinematics (issue 12 point 2)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from symform.errors import ModelError
from symform.symbolic import RigidBody6DOF, SymbolicModel
from symform.symbolic.identities import is_trig_zero
from symform.symbolic.kinematics import J1, rotation_z
from symform.symbolic.path_following import (
    D_PERP,
    D_Z,
    PATH_STATES_3D,
    THETA_P,
    along_track_error_rate_3d,
    along_track_rate_3d,
    augment_path_following_3d_symbolic,
    cross_track_rate,
    cross_track_rate_3d,
    depth_error_rate,
    linearized_cross_track_rate,
    linearized_path_rates_3d,
    path_frame_velocity,
    path_heading_rate_3d,
    path_rates_3d,
)

u, v, w, p, q, r, phi, theta, psi, beta = sp.symbols("u v w p q r phi theta psi beta",
                                                      real=True)
PLANE = {phi: 0, theta: 0, w: 0}


def test_path_frame_velocity_is_the_rotated_inertial_velocity():
    """Rz(beta)^T J1(phi, theta, psi) x_v = J1(phi, theta, psi - beta) x_v."""
    direct = rotation_z(beta).T * J1(phi, theta, psi) * sp.Matrix([u, v, w])
    via = path_frame_velocity(u, v, w, phi, theta, psi - beta)
    assert all(is_trig_zero(e) for e in direct - via)


def test_rates_reduce_to_eq_21_22_in_the_plane():
    assert is_trig_zero(cross_track_rate_3d().xreplace(PLANE) - cross_track_rate(u, v, THETA_P))
    assert depth_error_rate().xreplace(PLANE) == 0
    assert path_heading_rate_3d().xreplace(PLANE) == r
    assert is_trig_zero(along_track_rate_3d().xreplace(PLANE)
                        - (u * sp.cos(THETA_P) - v * sp.sin(THETA_P)))


def test_depth_rate_is_the_heave_row_of_j1():
    expected = -u * sp.sin(theta) + v * sp.cos(theta) * sp.sin(phi) + w * sp.cos(theta) * \
        sp.cos(phi)
    assert sp.expand(depth_error_rate() - expected) == 0
    assert sp.simplify(path_heading_rate_3d()
                       - (q * sp.sin(phi) + r * sp.cos(phi)) / sp.cos(theta)) == 0


def test_level_trim_linearization_reduces_to_eq_23():
    U = sp.Symbol("U", positive=True)
    rows, columns, J = linearized_path_rates_3d({"u": U})
    dperp = dict(zip(columns, J[rows.index("d_perp"), :]))
    # Eq 23: d_perp_dot ~ v + U theta_p (and -w phi... vanish at the level trim)
    planar = linearized_cross_track_rate(U, u, v, THETA_P)
    assert sum(dperp[c] * s for c, s in (("v", v), ("theta_p", THETA_P))) == planar
    assert all(dperp[c] == 0 for c in columns if c not in ("v", "theta_p"))
    dz = dict(zip(columns, J[rows.index("d_z"), :]))
    assert dz == {**{c: 0 for c in columns}, "w": 1, "theta": -U}
    s = dict(zip(columns, J[rows.index("s"), :]))
    assert s == {**{c: 0 for c in columns}, "u": 1}   # e_x_dot = u_0 - u_i (Eq 26)


def test_linearization_matches_finite_differences_at_a_non_level_trim():
    point = {"u": 1.5, "v": 0.0066, "w": -0.068, "phi": -0.095, "theta": -0.0455,
             "theta_p": -1e-4}
    rows, columns, J = linearized_path_rates_3d(point)
    J = np.array(J, dtype=float)
    syms = (u, v, w, p, q, r, phi, theta, THETA_P)
    rates = sp.Matrix([along_track_rate_3d(), cross_track_rate_3d(), depth_error_rate(),
                       path_heading_rate_3d()])
    f = sp.lambdify(syms, rates, "numpy")
    x0 = np.array([point.get(c, 0.0) for c in columns])
    h = 1e-6
    fd = np.column_stack([
        (np.ravel(f(*(x0 + h * e))) - np.ravel(f(*(x0 - h * e)))) / (2 * h)
        for e in np.eye(len(columns))
    ])
    np.testing.assert_allclose(J, fd, atol=1e-8)
    assert abs(J[rows.index("s"), columns.index("w")]) > 0.04  # not Eq 26's -e_u here


def test_along_track_error_rate_is_eq_11_on_the_path():
    lead = sp.symbols("u_0 v_0 w_0 phi_0 theta_0 theta_p_0", real=True)
    foll = sp.symbols("u_i v_i w_i phi_i theta_i theta_p_i", real=True)
    e_dot = along_track_error_rate_3d(lead, foll)
    level = {s: 0 for s in lead[1:] + foll[1:]}
    assert e_dot.xreplace(level) == lead[0] - foll[0]


def _unit_6dof():
    body = RigidBody6DOF(sp.eye(6), tau=sp.Matrix(sp.symbols("t0:6")))
    return body.model("unit", list(sp.symbols("t0:6")))


def test_augment_6dof_model_in_3d_path_states():
    model6 = _unit_6dof()
    aug = augment_path_following_3d_symbolic(model6, beta=sp.pi / 5)
    assert aug.states == list(PATH_STATES_3D)
    assert sp.Symbol("beta") not in aug.f.free_symbols
    assert aug.metadata["path_angle"] == pytest.approx(float(sp.pi / 5))
    # the new rows are the model's own kinematics in path coordinates
    phi_, theta_ = aug.state("phi"), aug.state("theta")
    u_, v_, w_ = (aug.state(n) for n in "uvw")
    assert is_trig_zero(aug.f[9] - cross_track_rate_3d(u_, v_, w_, phi_, theta_, THETA_P))
    assert is_trig_zero(aug.f[10] - depth_error_rate(u_, v_, w_, phi_, theta_))
    # numeric check at a 3D point against [Rz(beta)^T p_dot] of the original model
    point = dict(zip(model6.states, [1.0, 0.2, 0.1, 0.05, -0.1, 0.2, 0, 0, 3, 0.1, 0.2, 1.1]))
    f6 = model6.evaluate(point, [0] * 6)
    b = float(sp.pi / 5)
    apoint = {k: val for k, val in point.items() if k not in ("x", "y", "z", "psi")}
    apoint.update(theta_p=1.1 - b, d_perp=0, d_z=0)
    got = aug.evaluate(apoint, [0] * 6)
    assert float(got[9]) == pytest.approx(-np.sin(b) * float(f6[6]) + np.cos(b) * float(f6[7]))
    assert float(got[10]) == pytest.approx(float(f6[8]))
    assert float(got[8]) == pytest.approx(float(f6[11]))


def test_path_rates_from_the_model_rows():
    rates = path_rates_3d(_unit_6dof(), beta=0.3)
    assert set(rates) == {"s", "d_perp", "d_z", "theta_p"}
    model = _unit_6dof()
    x_v = [model.state(n) for n in "uvw"]
    ang = [model.state(n) for n in ("phi", "theta")]
    assert is_trig_zero(rates["s"] - along_track_rate_3d(*x_v, *ang, THETA_P))


def test_3d_augmentation_refuses_planar_and_position_dependent_models():
    with pytest.raises(ModelError, match="6DOF"):
        augment_path_following_3d_symbolic(SymbolicModel("a", (u, v, r, psi), (), sp.zeros(4, 1)))
    model = _unit_6dof()
    z = model.state("z")
    bad = SymbolicModel("b", model.x, model.u, model.f + sp.Matrix([z] + [0] * 11))
    with pytest.raises(ModelError, match="depends on x, y or z"):
        augment_path_following_3d_symbolic(bad)
    once = augment_path_following_3d_symbolic(model)
    assert {D_PERP, D_Z, THETA_P} <= set(once.x)
