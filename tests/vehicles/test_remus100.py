"""remus100 (Prestero's 6DOF REMUS) and its horizontal-plane reduction."""

import re

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from symform.errors import ModelError
from symform.fleet.vehicle import augment_path_following
from symform.symbolic import restoring_forces
from symform.vehicles import load
from symform.vehicles.loader import DATA_DIR
from symform.vehicles.prestero import (
    COMBINED_TERMS,
    INPUT_SYMBOLS,
    added_mass_cross_terms,
    added_mass_matrix,
    assemble_body,
)

REMUS = (DATA_DIR / "remus100.toml").read_text()


@pytest.fixture(scope="module")
def remus():
    return load("remus100")


def numeric(mat) -> np.ndarray:
    return np.array(mat.evalf(), dtype=float)


def test_states_inputs_bounds(remus):
    assert remus.states == "u v w p q r x y z phi theta psi".split()
    assert remus.inputs == ["thrust", "rudder", "stern_plane"]
    assert remus.input_bounds["stern_plane"][1] == pytest.approx(np.deg2rad(13.6))
    assert remus.input_bounds["thrust"] == (0.0, 10.0)
    assert not remus.params and remus.f.free_symbols <= set(remus.x) | set(remus.u)


def test_mass_matrix_symmetric_positive_definite(remus):
    M = numeric(remus.M)
    np.testing.assert_allclose(M, M.T, atol=0)
    assert np.linalg.eigvalsh(M).min() > 0
    # and it is rigid body + added mass: m - Xudot on the surge diagonal
    assert M[0, 0] == pytest.approx(30.48 + 0.93)


def test_coriolis_does_no_work(remus):
    rng = np.random.default_rng(7)
    nu = remus.x[:6]
    C = sp.lambdify([nu], remus.C, "numpy")
    for _ in range(20):
        n = rng.normal(size=6) * [2, 1, 1, 1, 1, 1]
        Cn = np.asarray(C(n), dtype=float)
        assert abs(n @ Cn @ n) < 1e-12 * (1 + np.abs(Cn).max() * n @ n)
        np.testing.assert_allclose(Cn, -Cn.T, atol=1e-12)


def test_added_mass_cross_terms_reproduce_prestero_tables():
    """C_A(nu) built from the added-mass matrix gives Prestero's Tables C.6-C.8.

    Mrp and Npq: Prestero's printed 4.86 corresponds to Kpdot = -0.0141; with his
    Table C.5 Kpdot = -0.0704 the value is 4.81 (1 % lower), hence rel=0.015.
    """
    model = load("remus100")
    c = {k: v["value"] for k, v in model.metadata["coefficients"].items()}
    cross = added_mass_cross_terms(added_mass_matrix(c))
    published = {  # (row, monomial): value, from Prestero Tables C.6 and C.8
        (0, ("w", "q")): -35.5, (0, ("q", "q")): -1.93, (0, ("v", "r")): 35.5,
        (0, ("r", "r")): -1.93, (1, ("u", "r")): -0.93, (1, ("w", "p")): 35.5,
        (1, ("p", "q")): 1.93, (2, ("u", "q")): 0.93, (2, ("v", "p")): -35.5,
        (2, ("p", "r")): 1.93, (4, ("u", "q")): 1.93, (4, ("u", "w")): 34.6,
        (4, ("v", "p")): -1.93, (4, ("p", "r")): 4.86, (5, ("u", "v")): -34.6,
        (5, ("u", "r")): 1.93, (5, ("w", "p")): -1.93, (5, ("p", "q")): -4.86,
    }  # fmt: skip
    for key, value in published.items():
        assert float(cross[key]) == pytest.approx(value, rel=0.015), key


def test_lift_split_recovers_prestero_component_tables(remus):
    """combined = added mass (from C_A) + lift; the lift parts are Prestero's fin and
    body-lift components (Tables C.4, C.10), so nothing is double counted."""
    split = remus.metadata["lift_split"]
    for s in split.values():
        assert s["added_mass"] + s["lift"] == pytest.approx(s["combined"], abs=1e-12)
    assert split["Yur"]["lift"] == pytest.approx(6.15, abs=0.01)  # Yurf
    assert split["Zuq"]["lift"] == pytest.approx(-6.15, abs=0.01)  # Zuqf
    assert split["Muq"]["lift"] == pytest.approx(-3.93, abs=0.01)  # Muqf
    assert split["Nur"]["lift"] == pytest.approx(-3.93, abs=0.01)  # Nurf
    assert split["Muw"]["lift"] == pytest.approx(-4.47 - 6.15, abs=0.06)  # Muwl + Muwf
    assert split["Nuv"]["lift"] == pytest.approx(4.47 + 6.15, abs=0.06)  # Nuvl + Nuvf


def test_kinetic_energy_conserved_without_damping_gravity_and_forces(remus):
    """With D = 0, g = 0, tau = 0 (and no lift) the model's own right-hand side, built by
    the same pipeline as remus100 (assemble_body -> RigidBody6DOF -> model), conserves
    the kinetic energy 0.5 nu^T M nu over 100 s: C(nu) does no work."""
    c = {k: v["value"] for k, v in remus.metadata["coefficients"].items()}
    for key in ("Xuu", "Yvv", "Zww", "Yrr", "Zqq", "Mww", "Nvv", "Kpp", "Mqq", "Nrr",
                "Yuudr", "Nuudr", "Zuuds", "Muuds", "W", "B", "Kprop"):  # fmt: skip
        c[key] = 0.0
    cross = added_mass_cross_terms(added_mass_matrix(c))
    for key, (row, monomial) in COMBINED_TERMS.items():  # combined = added-mass part: no lift
        c[key] = float(cross.get((row, monomial), 0.0))
    c["Xprop"] = 1.0
    body = assemble_body({k: sp.Float(v) for k, v in c.items()})
    model = body.model("conservative", inputs=list(INPUT_SYMBOLS))
    nu = model.x[:6]
    assert model.f[:6, :].free_symbols <= set(nu) | set(model.u)  # g = 0: no attitude terms
    f = sp.lambdify([nu], model.f[:6, :].xreplace({s: 0 for s in model.u}), "numpy")
    M = numeric(model.M)
    np.testing.assert_allclose(M, numeric(remus.M))  # the real vehicle's mass matrix

    def rhs(t, n):
        return np.asarray(f(n), dtype=float).ravel()

    n0 = np.array([1.5, 0.2, -0.1, 0.3, 0.1, -0.2])
    sol = solve_ivp(rhs, (0, 100), n0, method="DOP853", rtol=1e-12, atol=1e-14)
    assert sol.success
    energy = 0.5 * np.einsum("it,ij,jt->t", sol.y, M, sol.y)
    assert np.max(np.abs(energy - energy[0])) / energy[0] < 1e-8
    assert np.ptp(sol.y[3]) > 0.1  # the motion is not trivial: roll rate exchanges energy
    # and the loaded remus100 is not conservative (damping and lift do work): the check bites
    F = sp.lambdify([nu], remus.f[:6, :].xreplace(
        {s: 0 for s in remus.u} | {remus.state("phi"): 0, remus.state("theta"): 0}), "numpy")
    power = n0 @ M @ np.asarray(F(n0), dtype=float).ravel()
    assert power < -1e-2


def test_restoring_forces_vanish_when_neutral_and_cg_below_cb(tmp_path):
    text = re.sub(r"^B = \{ value = 306.0", "B = { value = 299.0", REMUS, flags=re.M)
    path = tmp_path / "neutral.toml"
    path.write_text(text)
    model = load(path)
    phi, theta = model.state("phi"), model.state("theta")
    g0 = numeric(model.g.xreplace({phi: 0, theta: 0}))
    np.testing.assert_allclose(g0, 0, atol=1e-12)
    # the same from the symbolic layer's restoring_forces directly
    g = restoring_forces(299.0, 299.0, [0, 0, 0.0196], [0, 0, 0], phi, theta)
    np.testing.assert_allclose(numeric(g.xreplace({phi: 0, theta: 0})), 0, atol=1e-12)


@pytest.mark.parametrize("angle, row", [("phi", 3), ("theta", 4)])
def test_roll_and_pitch_offsets_give_righting_moments(remus, angle, row):
    """g is on the left of M nu_dot + ... + g = tau, so the moment on the body is -g."""
    for offset in (0.1, -0.2):
        g = numeric(
            remus.g.xreplace(
                {remus.state("phi"): 0, remus.state("theta"): 0} | {remus.state(angle): offset}
            )
        )
        moment = -g[row, 0]
        assert np.sign(moment) == -np.sign(offset)
        # W z_g sin(angle) for the small offsets used here
        assert abs(moment) == pytest.approx(299.0 * 0.0196 * abs(np.sin(offset)), rel=1e-9)


def _autopilot_run(model, duration):
    f = sp.lambdify([sp.Matrix(model.x), sp.Matrix(model.u)], model.f, "numpy")
    lim = model.input_bounds["rudder"][1]
    thrust = model.metadata["nominal_thrust"]

    def inputs(x):
        r, q, z, theta, psi = x[5], x[4], x[8], x[10], x[11]
        rudder = np.clip(2.0 * psi + 1.0 * r, -lim, lim)  # N_uudr < 0
        theta_ref = np.clip(0.5 * z, -0.3, 0.3)  # deeper than z = 0: pitch up
        stern = np.clip(2.0 * (theta - theta_ref) + 1.0 * q, -lim, lim)  # M_uuds < 0
        return [thrust, rudder, stern]

    x0 = np.zeros(12)
    x0[0] = 0.5
    sol = solve_ivp(
        lambda t, x: np.asarray(f(x, inputs(x)), dtype=float).ravel(),
        (0, duration), x0, method="LSODA", rtol=1e-8, atol=1e-10,
    )  # fmt: skip
    assert sol.success
    return sol


def test_straight_and_level_run_settles_near_cruise_speed(remus):
    """Nominal thrust 3.86 N, heading and depth held by a PD autopilot on the fins
    (Prestero's field runs were autopiloted; open loop the yaw mode is unstable and
    the propeller's roll torque starts a spiral).

    Tolerance: Prestero reports ~1.5 m/s at 1500 rpm. The axial drag balance alone
    gives sqrt(3.86/1.62) = 1.544 m/s; holding depth against the 7 N net buoyancy
    needs a ~3 deg nose-down pitch whose along-body component (W - B) sin(theta)
    costs ~0.3 N, i.e. ~1.48 m/s. |u - 1.5| < 0.1 m/s (7 %) covers both; the final
    speed is also checked to 1 % against that surge force balance.
    """
    sol = _autopilot_run(remus, 120.0)
    u, w, q, r = sol.y[0, -1], sol.y[2, -1], sol.y[4, -1], sol.y[5, -1]
    theta = sol.y[10, -1]
    assert abs(u - 1.5) < 0.1
    late = sol.t > 90
    assert np.ptp(sol.y[0, late]) < 0.01  # settled
    assert abs(sol.y[11, -1]) < 0.05 and abs(sol.y[8, -1]) < 0.5  # straight and level
    balance = np.sqrt((3.86 - (299.0 - 306.0) * np.sin(theta)) / 1.62)  # X = -(W-B) sin(theta)
    assert u == pytest.approx(balance, rel=0.01)
    assert abs(w * q) < 1e-3 and abs(r) < 1e-2


def test_reduction_states_inputs_and_mass_matrix(remus):
    m3 = load("remus100-3dof")
    assert m3.states == ["u", "v", "r", "psi", "x", "y"]
    assert m3.inputs == ["thrust", "rudder"]
    assert m3.input_bounds == {k: remus.input_bounds[k] for k in ("thrust", "rudder")}
    np.testing.assert_allclose(numeric(m3.M), numeric(remus.M)[np.ix_([0, 1, 5], [0, 1, 5])])


def test_reduction_equals_constrained_6dof_dynamics(remus):
    """Independent check: solve the 6DOF equations with the constraint forces as
    Lagrange multipliers, [M E^T; E 0][nu_dot; lam] = [F; 0] with E selecting w p q,
    and compare with the reduced model. Dropping rows of M^-1 F would differ."""
    m3 = load("remus100-3dof")
    M = numeric(remus.M)
    F = sp.lambdify([sp.Matrix(remus.x), sp.Matrix(remus.u)], remus.metadata["forces"], "numpy")
    f3 = sp.lambdify([sp.Matrix(m3.x), sp.Matrix(m3.u)], m3.f, "numpy")
    E = np.zeros((3, 6))
    E[[0, 1, 2], [2, 3, 4]] = 1
    K = np.block([[M, E.T], [E, np.zeros((3, 3))]])
    rng = np.random.default_rng(3)
    worst_naive = 0.0
    for _ in range(5):
        u, v, r, psi = 1 + rng.random(), rng.normal() * 0.3, rng.normal() * 0.2, rng.normal()
        thrust, rudder = 4 * rng.random(), 0.2 * rng.normal()
        x12 = np.array([u, v, 0, 0, 0, r, 0, 0, 0, 0, 0, psi])
        Fx = np.asarray(F(x12, [thrust, rudder, 0]), dtype=float).ravel()
        constrained = np.linalg.solve(K, np.concatenate([Fx, np.zeros(3)]))[:6]
        reduced = np.asarray(f3([u, v, r, psi, 0, 0], [thrust, rudder]), dtype=float).ravel()
        np.testing.assert_allclose(reduced[:3], constrained[[0, 1, 5]], rtol=1e-10, atol=1e-12)
        naive = np.linalg.solve(M, Fx)[[0, 1, 5]]
        worst_naive = max(worst_naive, np.max(np.abs(naive - reduced[:3])))
    assert worst_naive > 1e-3


def test_reduction_linearization_against_finite_differences():
    m3 = load("remus100-3dof")
    lin = augment_path_following(m3, 1.5)
    f = sp.lambdify([sp.Matrix(m3.x), sp.Matrix(m3.u)], m3.f, "numpy")
    x0, u0, h = np.array([1.5, 0, 0, 0, 0, 0.0]), lin.trim.u, 1e-8  # |v|v terms: O(h)
    A = np.column_stack(
        [(f(x0 + h * e, u0) - f(x0 - h * e, u0)).ravel() / (2 * h) for e in np.eye(6)]
    )
    B = np.column_stack(
        [(f(x0, u0 + h * e) - f(x0, u0 - h * e)).ravel() / (2 * h) for e in np.eye(2)]
    )
    np.testing.assert_allclose(lin.A[:3, :3], A[:3, :3], atol=1e-6)
    np.testing.assert_allclose(lin.B[:3], B[:3], atol=1e-6)
    # the trim thrust balances the axial drag: 1.62 * 1.5^2
    assert lin.trim.u[0] == pytest.approx(1.62 * 2.25, rel=1e-12)


# ---------------------------------------------------------------- bad 6DOF files
def _bad(tmp_path, pattern, replacement):
    text, n = re.subn(pattern, replacement, REMUS, count=1, flags=re.M)
    assert n == 1
    path = tmp_path / "bad_auv.toml"
    path.write_text(text)
    with pytest.raises(ModelError) as info:
        load(path)
    msg = str(info.value)
    assert "\n" not in msg and str(path.resolve()) in msg
    return msg


def test_missing_mass(tmp_path):
    assert "missing required key coefficients.m " in _bad(tmp_path, r"^m = .*$", "")


def test_negative_inertia(tmp_path):
    msg = _bad(tmp_path, r"^Ixx = \{ value = 0.177", "Ixx = { value = -0.177")
    assert "coefficients.Ixx.value" in msg and "positive" in msg


def test_negative_mass(tmp_path):
    msg = _bad(tmp_path, r"^m = \{ value = 30.48", "m = { value = -30.48")
    assert "coefficients.m.value" in msg and "wrong sign" in msg


def test_added_mass_sign(tmp_path):
    msg = _bad(tmp_path, r"^Yvdot = \{ value = -35.5", "Yvdot = { value = 35.5")
    assert "coefficients.Yvdot.value" in msg and "negative" in msg


def test_asymmetric_added_mass(tmp_path):
    msg = _bad(tmp_path, r"^Nvdot = \{ value = 1.93", "Nvdot = { value = 2.5")
    assert "not symmetric" in msg and "Yrdot must equal Nvdot" in msg


def test_added_mass_coupling_that_makes_M_indefinite(tmp_path):
    """Signs and symmetry can be right and M still not positive definite: named, one line."""
    text = re.sub(r"^Yrdot = \{ value = 1.93", "Yrdot = { value = 30.0", REMUS, flags=re.M)
    text = re.sub(r"^Nvdot = \{ value = 1.93", "Nvdot = { value = 30.0", text, flags=re.M)
    path = tmp_path / "indefinite.toml"
    path.write_text(text)
    with pytest.raises(ModelError) as info:
        load(path)
    msg = str(info.value)
    assert "\n" not in msg and str(path.resolve()) in msg
    assert "not positive definite" in msg and "added-mass" in msg


def test_string_for_a_number(tmp_path):
    msg = _bad(tmp_path, r"^Xuu = \{ value = -1.62", 'Xuu = { value = "-1.62"')
    assert "coefficients.Xuu.value must be a number" in msg


def test_nan_coefficient(tmp_path):
    assert "not finite" in _bad(tmp_path, r"^Kpp = \{ value = -0.130", "Kpp = { value = nan")


def test_reduction_of_a_missing_base(tmp_path):
    path = tmp_path / "planar.toml"
    path.write_text((DATA_DIR / "remus100-3dof.toml").read_text().replace('"remus100"', '"nope"'))
    with pytest.raises(ModelError, match="unknown vehicle 'nope'"):
        load(path)


def test_path_following_of_the_6dof_model_is_refused_with_a_reason(remus):
    with pytest.raises(ModelError, match="horizontal-plane model such as remus100-3dof"):
        augment_path_following(remus, 1.5)


def test_user_reduction_of_a_user_6dof_file(tmp_path):
    """A user's 6DOF file next to a reduction that names it by relative path."""
    (tmp_path / "my_auv.toml").write_text(REMUS.replace('name = "remus100"', 'name = "my-auv"'))
    text = (DATA_DIR / "remus100-3dof.toml").read_text().replace('"remus100"', '"my_auv.toml"')
    (tmp_path / "my_auv_planar.toml").write_text(text)
    planar = load(tmp_path / "my_auv_planar.toml")
    assert planar.metadata["base"] == "my-auv" and planar.states[:3] == ["u", "v", "r"]


def test_editing_the_base_file_reloads_the_reduction(tmp_path):
    import os

    base = tmp_path / "my_auv.toml"
    base.write_text(REMUS)
    text = (DATA_DIR / "remus100-3dof.toml").read_text().replace('"remus100"', '"my_auv.toml"')
    (tmp_path / "planar.toml").write_text(text)
    first = load(tmp_path / "planar.toml")
    base.write_text(re.sub(r"^Xuu = \{ value = -1.62", "Xuu = { value = -3.0", REMUS, flags=re.M))
    st = base.stat()
    os.utime(base, ns=(st.st_atime_ns, st.st_mtime_ns + 10_000_000))
    second = load(tmp_path / "planar.toml")
    assert second.f[0] != first.f[0]


def test_sway_yaw_linearization_matches_the_hand_formula():
    """Independent check of the whole chain (C_A, lift split, reduction): at straight
    trim the sway-yaw block is M2^-1 [[Yuv U, (Yur - m) U], [Nuv U, Nur U]] with
    Prestero's combined coefficients and M2 = [[m - Yvdot, -Yrdot], [-Nvdot, Izz - Nrdot]]
    (x_g = 0); with his numbers it has one unstable (positive) eigenvalue."""
    U, m, Izz = 1.5, 30.48, 3.45
    M2 = np.array([[m + 35.5, -1.93], [-1.93, Izz + 4.88]])
    F2 = np.array([[-28.6 * U, (5.22 - m) * U], [-24.0 * U, -2.0 * U]])
    expected = np.linalg.solve(M2, F2)
    lin = augment_path_following(load("remus100-3dof"), U)
    np.testing.assert_allclose(lin.A[1:3, 1:3], expected, rtol=1e-12)
    np.testing.assert_allclose(lin.B[1:3, 1], np.linalg.solve(M2, [9.64 * U**2, -6.15 * U**2]))
    assert np.linalg.eigvals(expected).real.max() > 0.5


def test_reduction_through_symform_vehicle_matches_the_symbolic_linearization():
    """Two independent linearizations of remus100-3dof agree: the numeric layer's
    (CasADi AD of the path-following model, augment_path_following) and SymPy's
    Jacobian of the reduced model at the same trim."""
    import symform

    numeric_model = symform.vehicle("remus100-3dof", cache=False)
    trim = numeric_model.trim(speed=1.5)
    lin = augment_path_following(load("remus100-3dof"), 1.5)
    np.testing.assert_allclose(trim.u, lin.trim.u, rtol=1e-12)
    m3 = load("remus100-3dof").substituted()
    A_sym, B_sym = m3.jacobians()
    point = dict(zip(m3.x, trim.x)) | dict(zip(m3.u, trim.u))
    A = np.array(A_sym.xreplace(point).evalf(), dtype=float)
    B = np.array(B_sym.xreplace(point).evalf(), dtype=float)
    np.testing.assert_allclose(np.asarray(lin.A)[:4, :4], A[:4, :4], atol=1e-12)
    np.testing.assert_allclose(np.asarray(lin.B)[:4], B[:4], atol=1e-12)


def test_coefficients_can_stay_symbols_until_the_data_fills_them(remus):
    """assemble_body with every coefficient a Symbol gives a model whose f keeps them
    (params holds the values); substituting gives the loaded remus100 at any point."""
    from symform.vehicles.prestero import FORM

    values = {k: v["value"] for k, v in remus.metadata["coefficients"].items()}
    symbols = {k: sp.Symbol(k, real=True) for k in FORM.coefficients}
    body = assemble_body(symbols)
    params = {symbols[k]: values[k] for k in symbols}
    model = body.model("remus100-symbolic", inputs=list(INPUT_SYMBOLS), params=params)
    assert {symbols["Nuv"], symbols["m"], symbols["zg"]} <= model.f.free_symbols
    point = dict(zip(remus.states, [1.4, 0.1, -0.05, 0.02, 0.03, -0.04, 1, 2, 3, 0.1, 0.2, 0.3]))
    u = [3.0, 0.05, -0.02]
    a = np.array(model.evaluate(point, u).evalf(), dtype=float)
    b = np.array(remus.evaluate(point, u).evalf(), dtype=float)
    np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12)
