"""Guidance errors, signs, limits and the CasADi/NumPy closed loops."""

import numpy as np
import pytest

from symform.errors import SimulationError
from symform.sim import HybridGuidance, initial_state, simulate


def test_formation_error_positive_behind(paper_guidance):
    g = paper_guidance
    X = initial_state(g, cross=np.zeros(3), along=np.array([0.0, -3.0, 2.0]),
                      heading=np.zeros(3))
    along, cross, theta = g.path_errors(X)
    e = g.formation_error(along)
    np.testing.assert_allclose(e, [0.0, 3.0, -2.0], atol=1e-12)  # 3 m behind, 2 m ahead
    np.testing.assert_allclose(cross, 0.0, atol=1e-12)
    np.testing.assert_allclose(g.path_offset, [0.0, 40.0, 80.0])


def test_heading_error_wraps(paper_guidance):
    g = paper_guidance
    X = initial_state(g, cross=np.zeros(3), along=np.zeros(3),
                      heading=np.array([3 * np.pi / 2, -3 * np.pi / 2, np.pi]))
    _, _, theta = g.path_errors(X)
    np.testing.assert_allclose(theta, [-np.pi / 2, np.pi / 2, np.pi], atol=1e-12)


def test_inside_limits_the_law_is_the_linear_lqr(paper_guidance):
    g = paper_guidance
    X = initial_state(g, cross=np.array([0.3, -0.2, 0.1]), along=np.array([0, 0.5, -0.4]),
                      heading=np.radians([2.0, -3.0, 1.0]))
    X[0] += [0.1, -0.05, 0.2]  # speeds off the trim: no leader-speed term in the designed law
    U = np.asarray(g.control(X))
    along, cross, theta = g.path_errors(X)
    e = g.formation_error(along)
    for i in range(3):
        dev = np.array([X[0, i] - 1.5, X[1, i], X[2, i], theta[i], cross[i], e[i]])
        np.testing.assert_allclose(U[:, i], g.trim_input + g.gains[i] @ dev, rtol=1e-12)


def test_casadi_closed_loop_equals_numpy(paper_guidance):
    g = paper_guidance
    rng = np.random.default_rng(5)
    X = initial_state(g, cross=rng.uniform(-30, 30, 3), along=rng.uniform(-30, 30, 3),
                      heading=rng.uniform(-3, 3, 3))
    X[0] += rng.uniform(-0.5, 0.5, 3)
    X[1] += rng.uniform(-0.2, 0.2, 3)
    f = g.casadi_closed_loop()
    for comm in (1.0, 0.0):
        np.testing.assert_allclose(np.array(f(X, comm)), g.closed_loop(X, comm),
                                   rtol=1e-12, atol=1e-12)


def test_compiled_closed_loop_equals_numpy(paper_guidance):
    g = paper_guidance
    rng = np.random.default_rng(6)
    X = initial_state(g, cross=rng.uniform(-30, 30, 3), along=rng.uniform(-30, 30, 3),
                      heading=rng.uniform(-3, 3, 3))
    X[1] += rng.uniform(-0.2, 0.2, 3)
    from symform.sim.guidance import CompiledClosedLoop

    f = g.compiled_closed_loop
    assert f is not None and f.compiled
    vm = CompiledClosedLoop(g, jit=False)  # the same function on CasADi's virtual machine
    assert not vm.compiled
    for comm in (1.0, 0.0):
        np.testing.assert_allclose(f(X, comm), vm(X, comm), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(f(X, comm), g.closed_loop(X, comm), rtol=0, atol=0)


def test_far_from_path_the_vehicle_approaches_at_the_approach_angle(paper_guidance):
    """Independent check of the d_max derivation: simulate a lone leader 200 m off."""
    g = paper_guidance
    X0 = initial_state(g, cross=np.array([200.0, 0.0, 0.0]), along=np.zeros(3),
                       heading=np.zeros(3))
    r = simulate(g, X0, duration=60.0, dt=0.05, record_dt=1.0)
    heading = np.degrees(r.heading_error[-10:, 0])
    np.testing.assert_allclose(heading, -np.degrees(g.approach_angle), atol=1.0)
    assert g.approach_angle == pytest.approx(np.radians(30.0))


def test_far_behind_the_follower_closes_in_at_the_speed_margin(paper_guidance):
    g = paper_guidance
    X0 = initial_state(g, cross=np.zeros(3), along=np.array([0.0, -150.0, 0.0]),
                       heading=np.zeros(3))
    r = simulate(g, X0, duration=60.0, dt=0.05, record_dt=1.0)
    u1 = r.X[-10:, 0, 1]
    # The margin is set on the linearization; the model's quadratic drag makes the
    # excess speed a little smaller (0.28 m/s for 0.3).
    np.testing.assert_allclose(u1 - r.X[-10:, 0, 0], g.speed_margin, atol=0.03)
    assert np.all(u1 - r.X[-10:, 0, 0] > 0)


def test_bad_guidance_options(paper_guidance):
    g = paper_guidance
    K0, K = g.gains[0, :, :5], g.gains[1]
    with pytest.raises(SimulationError, match="topology"):
        HybridGuidance.build(g.plant, 1.5, K0, [K], topology="ring")
    with pytest.raises(SimulationError, match="approach angle"):
        HybridGuidance.build(g.plant, 1.5, K0, [K], approach_angle_deg=95)
    with pytest.raises(SimulationError, match="columns"):
        HybridGuidance.build(g.plant, 1.5, np.zeros((2, 3)), [K])
