"""One guidance law: its formula, every back end evaluating it, and the designed loop."""

import ast
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from symform.fleet.spec import FleetSpec
from symform.sim import closed_loop_linearization, guidance_for_spec, initial_state, simulate
from symform.sim.guidance import wrap_angle

SIM = Path(__file__).resolve().parents[2] / "symform" / "sim"


def _random_states(g, rng, spread=30.0):
    n = g.n_vehicles
    X = initial_state(g, cross=rng.uniform(-spread, spread, n),
                      along=rng.uniform(-spread, spread, n), heading=rng.uniform(-4, 4, n))
    X[0] += rng.uniform(-0.5, 0.5, n)
    X[1] += rng.uniform(-0.2, 0.2, n)
    X[2] += rng.uniform(-0.2, 0.2, n)
    return X


def _formula(g, X, comm):
    """mu = mu_trim + K zeta, written out independently of the CasADi law."""
    p = g.plant
    iu, iv, ir, ipsi, ix, iy = (p.index(s) for s in ("u", "v", "r", "psi", "x", "y"))
    cb, sb = np.cos(g.path_heading), np.sin(g.path_heading)
    out = []
    for i in range(g.n_vehicles):
        ref = g.reference[i]
        along = X[ix, i] * cb + X[iy, i] * sb
        cross = -X[ix, i] * sb + X[iy, i] * cb - g.path_offset[i]
        e = 0.0 if ref == i else (X[ix, ref] * cb + X[iy, ref] * sb - g.desired_distance
                                  - along)
        du = X[iu, i] - g.trim_state[iu]
        if g.leader_speed_feedforward and ref != i:
            du -= comm * (X[iu, ref] - g.trim_state[iu])
        theta = (X[ipsi, i] - g.path_heading + np.pi) % (2 * np.pi) - np.pi
        zeta = [du, X[iv, i] - g.trim_state[iv], X[ir, i] - g.trim_state[ir], theta,
                np.clip(cross, -g.cross_track_limit[i], g.cross_track_limit[i]),
                comm * np.clip(e, -g.along_track_limit[i], g.along_track_limit[i])]
        out.append(g.trim_input + g.gains[i] @ np.array(zeta))
    return np.array(out).T


@pytest.mark.parametrize("feedforward", [False, True])
@pytest.mark.parametrize("topology", ["star", "chain"])
def test_law_at_random_states_is_the_explicit_formula(feedforward, topology):
    g, _ = guidance_for_spec(FleetSpec().with_overrides(topology=topology, followers=3))
    g = replace(g, leader_speed_feedforward=feedforward)
    rng = np.random.default_rng(11)
    for _ in range(5):
        X = _random_states(g, rng)
        for comm in (1.0, 0.0):
            np.testing.assert_allclose(g.control(X, comm), _formula(g, X, comm),
                                       rtol=1e-12, atol=1e-12)


def test_wrap_angle_agrees_between_numpy_and_casadi():
    import casadi as ca

    a = np.linspace(-10, 10, 41)
    s = ca.SX.sym("a")
    f = ca.Function("w", [s], [wrap_angle(s)])
    np.testing.assert_allclose(np.array(f.map(a.size)(a.reshape(1, -1))).ravel(),
                               wrap_angle(a), atol=1e-15)
    assert np.all(wrap_angle(a) <= np.pi) and np.all(wrap_angle(a) > -np.pi)


def test_every_back_end_evaluates_the_same_law(paper_guidance):
    """Right-hand sides agree to rounding; integrators to their tolerances."""
    g = paper_guidance
    X = _random_states(g, np.random.default_rng(3))
    want = g.plant.f(X, g.plant.saturate(g.control(X, 1.0)))
    np.testing.assert_allclose(g.closed_loop(X, 1.0), want, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.array(g.casadi_closed_loop()(X, 1.0)), want, rtol=1e-12,
                               atol=1e-12)
    X0 = _random_states(g, np.random.default_rng(4), spread=15.0)
    runs = {m: simulate(g, X0, duration=60.0, method=m, record_dt=1.0, rtol=1e-8, atol=1e-10,
                        comm_loss_at=30.0)
            for m in ("rk4", "rk4-numpy", "dopri5", "scipy", "cvodes")}
    np.testing.assert_allclose(runs["rk4"].X, runs["rk4-numpy"].X, rtol=0, atol=1e-9)
    for m in ("dopri5", "scipy", "cvodes"):
        np.testing.assert_allclose(runs[m].X, runs["scipy"].X, rtol=0, atol=1e-4, err_msg=m)
    # RK4 at dt = 0.05 s against the adaptive ones: the step's error, not another law.
    np.testing.assert_allclose(runs["rk4"].X, runs["scipy"].X, rtol=0, atol=5e-3)


# ------------------------------------------------- the designed law, exactly
_SPECS = {
    "paper": {},
    "chain": {"topology": "chain"},
    "chain-4": {"topology": "chain", "followers": 4},
}


@pytest.mark.parametrize("name", list(_SPECS))
def test_simulated_loop_is_the_designed_loop(name):
    spec = FleetSpec().with_overrides(**_SPECS[name])
    lin = closed_loop_linearization(spec)
    assert lin.state_names == list(spec.fleet().state_names)
    assert not lin.leader_speed_feedforward
    np.testing.assert_allclose(lin.A, spec.design().closed_loop.Fc.toarray(), rtol=0,
                               atol=1e-9)


@pytest.mark.parametrize("name", list(_SPECS))
def test_simulated_loop_with_feedforward_is_the_designed_loop(name):
    """The spec's ``[design] leader_speed_feedforward = true`` reaches both sides."""
    spec = FleetSpec().with_overrides(**_SPECS[name], leader_speed_feedforward=True)
    lin = closed_loop_linearization(spec)
    assert lin.leader_speed_feedforward
    design = spec.design()
    assert design.leader_speed_feedforward
    np.testing.assert_allclose(lin.A, design.closed_loop.Fc.toarray(), rtol=0, atol=1e-9)
    # ... and it is a different loop from the paper's (the check can fail).
    plain = FleetSpec().with_overrides(**_SPECS[name]).design().closed_loop.Fc.toarray()
    assert np.abs(lin.A - plain).max() > 0.07


def test_feedforward_adds_exactly_the_leader_speed_column():
    """-B_i K_i[:, u] in follower i's rows, column u of its reference: +0.0747 on u_i."""
    spec = FleetSpec()
    off = closed_loop_linearization(spec)
    on = closed_loop_linearization(spec, leader_speed_feedforward=True)
    g, _ = guidance_for_spec(spec)
    _, B = g.plant.linearize(g.trim_state, g.trim_input)
    names = off.state_names
    want = np.zeros_like(off.A)
    for i in (1, 2):
        col = -B @ g.gains[i][:, 0]
        for s in ("u", "v", "r"):
            want[names.index(f"{s}_{i}"), names.index("u_0")] = col[g.plant.index(s)]
    np.testing.assert_allclose(on.A - off.A, want, atol=1e-12)
    assert want[names.index("u_1"), names.index("u_0")] == pytest.approx(0.0747, abs=5e-5)


REMUS_FLEET = Path(__file__).resolve().parents[2] / "examples" / "remus100-fleet.toml"
MIXED_FLEET = REMUS_FLEET.with_name("remus100-mixed-fleet.toml")


@pytest.mark.parametrize("feedforward", [False, True])
@pytest.mark.parametrize("topology", ["star", "chain"])
def test_6dof_closed_loop_linearization(topology, feedforward):
    """The simulated 6DOF loop (12 plant states per vehicle, path coordinates) linearized
    at the formation equilibrium is the design's F_c."""
    spec = FleetSpec.from_toml(REMUS_FLEET).with_overrides(
        topology=topology, leader_speed_feedforward=feedforward)
    lin = closed_loop_linearization(spec)
    assert lin.state_names == list(spec.fleet().state_names)
    assert lin.leader_speed_feedforward is feedforward
    assert "d_z_2" in lin.state_names and "e_x_2" in lin.state_names
    np.testing.assert_allclose(lin.A, spec.design().closed_loop.Fc.toarray(), rtol=0,
                               atol=1e-9)


def test_6dof_feedforward_changes_the_simulated_loop():
    spec = FleetSpec.from_toml(REMUS_FLEET)
    off = closed_loop_linearization(spec)
    on = closed_loop_linearization(spec, leader_speed_feedforward=True)
    names = off.state_names
    assert abs(on.A - off.A)[names.index("u_1"), names.index("u_0")] > 1e-3


def test_heterogeneous_6dof_closed_loop_linearization():
    """Each follower with its own model, trim and gain: still the designed F_c."""
    spec = FleetSpec.from_toml(MIXED_FLEET)
    lin = closed_loop_linearization(spec)
    np.testing.assert_allclose(lin.A, spec.design().closed_loop.Fc.toarray(), rtol=0,
                               atol=1e-9)


# ------------------------------------------------------------- one numeric path
def test_sim_has_no_numeric_path_of_its_own():
    for path in SIM.glob("*.py"):
        text = path.read_text(encoding="utf-8")
        for banned in ("lambdify", "least_squares", "sp.solve", "nsolve", "_CASADI_FUNCTIONS",
                       "import sympy"):
            assert banned not in text, f"{path.name} uses {banned}"


def test_sim_modules_import_no_cycle():
    graph = {}
    for path in SIM.glob("*.py"):
        deps = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module and node.col_offset == 0 \
                    and node.module.startswith("symform.sim."):
                deps.add(node.module.rsplit(".", 1)[1])
        graph[path.stem] = deps

    def visit(m, stack):
        assert m not in stack, f"import cycle {' -> '.join(stack + [m])}"
        for d in graph.get(m, ()):
            visit(d, stack + [m])

    for m in graph:
        visit(m, [])


def test_jit_options_honour_cc_and_symform_native(monkeypatch):
    import shutil

    from symform.numeric.compiled import jit_options

    gcc = shutil.which("gcc") or shutil.which("cc")
    if gcc is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv("CC", gcc)
    monkeypatch.delenv("SYMFORM_NATIVE", raising=False)
    assert jit_options()["jit_options"]["compiler"] == gcc
    monkeypatch.setenv("CC", "/nonexistent/cc")
    assert jit_options() == {}  # $CC names no compiler: interpreted
    monkeypatch.setenv("CC", gcc)
    monkeypatch.setenv("SYMFORM_NATIVE", "0")
    assert jit_options() == {}


def test_native_off_still_simulates(monkeypatch, paper_spec):
    monkeypatch.setenv("SYMFORM_NATIVE", "0")
    g, _ = guidance_for_spec(paper_spec)
    assert g.compiled_closed_loop is None and g.compiled_dopri5 is None
    X0 = _random_states(g, np.random.default_rng(5), spread=10.0)
    a = simulate(g, X0, duration=20.0, method="dopri5", record_dt=1.0)  # falls back to scipy
    b = simulate(g, X0, duration=20.0, method="scipy", record_dt=1.0)
    np.testing.assert_allclose(a.X, b.X, atol=1e-12)
