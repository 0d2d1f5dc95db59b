"""paper-remus-3dof and the Eq 24 / Eq 26 augmentation, derived from the model.

The vehicles layer gives the symbolic model; the numeric layer trims and linearizes the
path-following augmentation (``symform.fleet.vehicle``), by automatic differentiation, so
the paper's matrices come out to rounding (1e-12). The paper's printed numbers appear here
only, as the thing compared against.
"""

import numpy as np
import pytest
import sympy as sp

from symform.errors import InputTypeError, ModelError, TrimError
from symform.fleet.vehicle import (
    augment_formation_error,
    augment_path_following,
    paper_leader_follower,
)
from symform.vehicles import load

EQ19_A = np.array([[-0.37, 0, 0, 0], [0, -2.78, -0.63, 0], [0, -5.00, -1.97, 0], [0, 0, 1, 0]])
EQ19_B = np.array([[0.03, 0], [0, 0.28], [0, -1.60], [0, 0]])
EQ24_A = np.array(
    [
        [-0.37, 0, 0, 0, 0],
        [0, -2.78, -0.63, 0, 0],
        [0, -5.00, -1.97, 0, 0],
        [0, 0, 1, 0, 0],
        [0, 1, 0, 1.5, 0],
    ]
)
EQ24_B = np.array([[0.03, 0], [0, 0.28], [0, -1.60], [0, 0], [0, 0]])
EQ26_A = np.block([[EQ24_A, np.zeros((5, 1))], [np.array([[-1, 0, 0, 0, 0, 0]])]])
EQ26_B = np.vstack([EQ24_B, np.zeros((1, 2))])
EQ26_LEADER = np.array([[0, 0, 0, 0, 0, 1.0]]).T


def test_states_inputs_and_bounds():
    m = load("paper-remus-3dof")
    assert m.states == ["u", "v", "r", "psi", "x", "y"]
    assert m.inputs == ["thrust", "rudder"]
    lo, hi = m.input_bounds["rudder"]
    assert hi == pytest.approx(np.deg2rad(13.6)) and lo == -hi
    assert m.input_bounds["thrust"][0] == 0.0


def test_linearization_is_eq19_exactly():
    m = load("paper-remus-3dof")
    thrust = sp.Symbol("thrust", real=True)
    point = {"u": 1.5, "v": 0, "r": 0, "psi": 0, "x": 0, "y": 0}
    f_u = m.evaluate(point, {"thrust": thrust, "rudder": 0})[0]
    trim_thrust = float(sp.solve(f_u, thrust)[0])
    A, B = m.jacobians()
    subs = {m.state(k): v for k, v in point.items()}
    subs |= {m.input("thrust"): trim_thrust, m.input("rudder"): 0}
    A = np.array(A.xreplace(subs).evalf(), dtype=float)
    B = np.array(B.xreplace(subs).evalf(), dtype=float)
    np.testing.assert_allclose(A[:4, :4], EQ19_A, atol=1e-12, rtol=0)
    np.testing.assert_allclose(B[:4], EQ19_B, atol=1e-12, rtol=0)


def test_linearization_matches_finite_differences():
    """Independent check of the symbolic Jacobian: central differences of f."""
    m = load("paper-remus-3dof")
    fn = sp.lambdify([sp.Matrix(m.x), sp.Matrix(m.u)], m.f, "numpy")
    lin = augment_path_following(m, 1.5)
    x0 = np.array([1.5, 0, 0, 0, 0, 0.0])
    u0 = lin.trim.u
    h = 1e-6
    A = np.column_stack(
        [(fn(x0 + h * e, u0) - fn(x0 - h * e, u0)).ravel() / (2 * h) for e in np.eye(6)]
    )
    np.testing.assert_allclose(A[:4, :4], EQ19_A, atol=1e-7)


def test_speed_dependence_away_from_trim():
    """Rudder authority ~ u^2 and damping ~ u: at half speed they are 1/4 and 1/2."""
    m = load("paper-remus-3dof")
    rest = {"psi": 0, "x": 0, "y": 0}
    f = m.evaluate({"u": 0.75, "v": 0, "r": 0, **rest}, {"thrust": 0, "rudder": 1})
    assert float(f[2]) == pytest.approx(-1.60 / 4)
    f = m.evaluate({"u": 0.75, "v": 1, "r": 0, **rest}, {"thrust": 0, "rudder": 0})
    assert float(f[1]) == pytest.approx(-2.78 / 2)


def test_eq24_from_the_model():
    leader, _ = paper_leader_follower(1.5)
    assert leader.states == ["u", "v", "r", "theta_p", "d_perp"]
    assert leader.inputs == ["thrust", "rudder"]
    np.testing.assert_allclose(leader.A, EQ24_A, atol=1e-12, rtol=0)
    np.testing.assert_allclose(leader.B, EQ24_B, atol=1e-12, rtol=0)
    assert leader.trim.x[0] == 1.5
    # trim thrust balances the quadratic drag: 0.37/(2*1.5) * 1.5^2 / 0.03 N
    assert leader.trim.u[0] == pytest.approx(0.37 / 3 * 2.25 / 0.03, rel=1e-12)
    assert leader.trim.residual < 1e-12


def test_eq24_jacobian_is_the_symbolic_one():
    """Independent of the numeric path: the SymPy Jacobian of the path-following model
    (Eq 20-23), evaluated exactly at the straight trim, equals the AD linearization."""
    from symform.symbolic.path_following import augment_path_following_symbolic

    leader, _ = paper_leader_follower(1.5)
    aug = augment_path_following_symbolic(load("paper-remus-3dof"), beta=0).substituted()
    assert aug.states == leader.states
    thrust = sp.Rational(37, 300) * sp.Rational(9, 4) * sp.Rational(100, 3)  # u_dot = 0
    point = dict(zip(aug.x, [sp.Rational(3, 2), 0, 0, 0, 0])) | dict(zip(aug.u, [thrust, 0]))
    assert sp.simplify(aug.f.xreplace(point)) == sp.zeros(5, 1)
    A_sym, B_sym = aug.jacobians()
    np.testing.assert_allclose(leader.A, np.array(A_sym.xreplace(point), dtype=float),
                               atol=1e-12, rtol=0)
    np.testing.assert_allclose(leader.B, np.array(B_sym.xreplace(point), dtype=float),
                               atol=1e-12, rtol=0)


def test_eq26_from_the_model():
    _, follower = paper_leader_follower(1.5)
    np.testing.assert_allclose(follower.A, EQ24_A, atol=1e-12, rtol=0)
    np.testing.assert_allclose(follower.B, EQ24_B, atol=1e-12, rtol=0)
    np.testing.assert_allclose(follower.D, [[-1, 0, 0, 0, 0]], atol=1e-12, rtol=0)
    np.testing.assert_allclose(follower.E, [[1, 0, 0, 0, 0]], atol=1e-12, rtol=0)
    np.testing.assert_allclose(follower.A_aug, EQ26_A, atol=1e-12, rtol=0)
    np.testing.assert_allclose(follower.B_aug, EQ26_B, atol=1e-12, rtol=0)
    np.testing.assert_allclose(follower.leader_input, EQ26_LEADER, atol=1e-12, rtol=0)
    assert follower.augmented_states[-1] == "e_x"


def test_d_perp_row_scales_with_speed():
    """Eq 23 at another speed: d_perp_dot = v + U theta (not a typed 1.5)."""
    lin = augment_path_following(load("paper-remus-3dof"), 2.0)
    assert lin.A[4, 3] == pytest.approx(2.0, abs=1e-12)
    assert lin.A[0, 0] == pytest.approx(-0.37 * 2.0 / 1.5, abs=1e-12)


def test_formation_error_other_axis_and_bad_axis():
    leader, _ = paper_leader_follower()
    fy = augment_formation_error(leader, axis="y")
    np.testing.assert_allclose(fy.D, [[0, -1, 0, 0, 0]])
    with pytest.raises(ModelError, match="no state 'w'"):
        augment_formation_error(leader, axis="z")
    with pytest.raises(ModelError, match="axis must be"):
        augment_formation_error(leader, axis="q")


def test_unreachable_speed_is_a_trim_error():
    with pytest.raises(TrimError, match="thrust at its upper bound 20"):
        augment_path_following(load("paper-remus-3dof"), 5.0)


@pytest.mark.parametrize("speed, error", [(0.0, ModelError), (-1.0, ModelError),
                                          (float("nan"), ModelError), (1e3, ModelError),
                                          ("1.5", InputTypeError), (True, InputTypeError)])
def test_bad_speed_is_refused_before_the_trim(speed, error):
    with pytest.raises(error, match="speed"):
        augment_path_following(load("paper-remus-3dof"), speed)


def test_numpy_speed_is_accepted():
    lin = augment_path_following(load("paper-remus-3dof"), np.float32(1.5))
    np.testing.assert_allclose(lin.A, EQ24_A, atol=1e-6)


def test_to_dict_and_table():
    leader, follower = paper_leader_follower()
    d = leader.to_dict()
    assert d["states"] == leader.states and len(d["A"]) == 5
    assert "A_aug" in follower.to_dict()
    assert "theta_p" in leader.format_table()
    table = follower.format_table()
    assert "e_x" in table and "-2.78" in table and "u_0" in table


def test_formation_error_comes_from_the_symbolic_eq11(monkeypatch):
    """D, E and the leader column are Jacobians of Eq 11 as the symbolic layer states it
    (not a typed -u_i + u_0): a different Eq 11 gives different matrices."""
    import symform.symbolic
    from symform.symbolic import formation_error_rate_parallel

    leader, follower = paper_leader_follower()
    u_i, u_0 = sp.symbols("u_i u_0", real=True)
    assert follower.symbolic_error == sp.Matrix([u_0 - u_i])

    def doubled(x_v0, x_vi):
        return 2 * formation_error_rate_parallel(x_v0, x_vi)

    monkeypatch.setattr(symform.symbolic, "formation_error_rate_parallel", doubled)
    changed = augment_formation_error(leader, axis="x")
    np.testing.assert_allclose(changed.D, 2 * follower.D)
    np.testing.assert_allclose(changed.leader_input, 2 * follower.leader_input)
