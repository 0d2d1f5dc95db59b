"""Batches: Function.map linearizations and warm-started trim grids."""

from __future__ import annotations

import numpy as np
import pytest

import symform
from symform.errors import GimbalLockError, SpecError, TrimError
from symform.numeric import BatchLinearization, TrimBatch

from .conftest import require_vehicle


def _random_batch(model, n, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-0.4, 0.4, (n, model.nx))
    X[:, 0] = rng.uniform(0.5, 2.3, n)
    U = rng.uniform(-0.2, 0.2, (n, model.nu))
    return X, U


@pytest.mark.parametrize("mode", ["serial", "thread"])
def test_batch_equals_loop(toy6, mode):
    X, U = _random_batch(toy6, 37)
    batch = toy6.linearize_batch((X, U), mode=mode)
    assert isinstance(batch, BatchLinearization)
    assert batch.A.shape == (37, 12, 12) and batch.B.shape == (37, 12, 3)
    for i in (0, 1, 17, 36):
        lin = toy6.linearize((X[i], U[i]))
        np.testing.assert_array_equal(batch.A[i], lin.A)
        np.testing.assert_array_equal(batch.B[i], lin.B)
        np.testing.assert_array_equal(batch[i].A, lin.A)


def test_serial_and_thread_agree(toy6):
    X, U = _random_batch(toy6, 200, seed=4)
    s = toy6.linearize_batch((X, U), mode="serial")
    t = toy6.linearize_batch((X, U), mode="thread")
    np.testing.assert_array_equal(s.A, t.A)
    np.testing.assert_array_equal(s.B, t.B)


def test_batch_of_trims(toy6):
    trims = [toy6.trim(speed=s, yaw_rate=r) for s in (1.0, 1.5) for r in (0.0, 0.05)]
    batch = toy6.linearize_batch(trims)
    assert len(batch) == 4 and batch.trims == trims
    np.testing.assert_array_equal(batch.A[3], toy6.linearize(trims[3]).A)
    assert batch[2].trim is trims[2]


def test_list_of_trims_and_stacked_arrays_give_identical_batches(toy6):
    """The README's list-of-Trims form (stacked without per-item conversions), a
    TrimBatch and the (X, U) arrays are the same batch, bit for bit."""
    grid = toy6.trim_batch({"speed": [1.0, 1.5, 2.0], "yaw_rate": [-0.05, 0.0, 0.05]})
    trims = list(grid.trims)
    X = np.array([t.x for t in trims])
    U = np.array([t.u for t in trims])
    from_list = toy6.linearize_batch(trims)
    from_arrays = toy6.linearize_batch((X, U))
    from_grid = toy6.linearize_batch(grid)
    for other in (from_arrays, from_grid):
        np.testing.assert_array_equal(from_list.A, other.A)
        np.testing.assert_array_equal(from_list.B, other.B)
        np.testing.assert_array_equal(from_list.X, other.X)
    assert from_list.trims == trims and from_arrays.trims is None


def test_list_of_trims_fast_path_keeps_the_checks(toy6):
    """Solver-made Trims skip per-item conversion but not the checks: a NaN written
    into one, a Trim of the wrong size, or a duck-typed point are handled as before."""
    from dataclasses import replace

    good = [toy6.trim(speed=s) for s in (1.0, 1.5, 2.0)]
    bad = replace(good[1], x=good[1].x.copy())
    bad.x[2] = np.nan
    with pytest.raises(SpecError, match=r"state batch .* NaN or inf at index 1 \(w\)"):
        toy6.linearize_batch([good[0], bad, good[2]])
    short = replace(good[1], x=good[1].x[:-1])
    with pytest.raises(SpecError, match="state batch"):
        toy6.linearize_batch([good[0], short])

    class Point:
        def __init__(self, trim):
            self.x, self.u = list(trim.x), list(trim.u)

    mixed = toy6.linearize_batch([good[0], Point(good[1])])
    np.testing.assert_array_equal(mixed.A, toy6.linearize_batch(good[:2]).A)


def test_list_of_trims_of_another_model_with_the_same_row_length(toy6):
    """The fast path checks the rows as a whole, not their lengths one by one: Trims of
    a model with 11 states and 4 inputs (rows as long as this model's 12 + 3), or a
    position of exactly 12.0 (the row length the old marker held), are not mistaken
    for this model's rows."""
    from dataclasses import replace

    from symform.numeric.trim import Trim

    good = [toy6.trim(speed=s) for s in (1.0, 1.5)]
    other = Trim(model="other", states=[f"s{i}" for i in range(11)],
                 inputs=["a", "b", "c", "d"], x=np.full(11, 0.5), u=np.zeros(4),
                 x_dot=np.zeros(11), residual=0.0, speed=1.0, yaw_rate=0.0,
                 dive_angle=0.0, free=[], fixed={}, equations=[], solver="none")
    with pytest.raises(SpecError, match="state batch"):
        toy6.linearize_batch([good[0], other])
    at_twelve = replace(good[1], x=np.where(np.arange(12) == 6, 12.0, good[1].x))
    batch = toy6.linearize_batch([good[0], at_twelve])
    np.testing.assert_array_equal(batch.X[1], at_twelve.x)
    np.testing.assert_array_equal(batch.A[1], toy6.linearize(at_twelve).A)
    assert type(at_twelve._row) is bytearray  # stacked by the fast path


def test_trim_row_is_a_slot_rebuilt_by_pickle_copy_and_replace(toy6):
    """The private row lives in a slot (read without the instance dict by the fast
    path); pickling, copying and ``replace`` rebuild it, and writes through ``x`` are
    what the batch sees."""
    import copy
    import pickle
    from dataclasses import replace

    t = toy6.trim(speed=1.5)
    assert "_row" not in vars(t) and type(t._row) is bytearray
    for c in (pickle.loads(pickle.dumps(t)), copy.deepcopy(t), copy.copy(t),
              replace(t, residual=0.0)):
        assert type(c._row) is bytearray and c._row is not t._row
        np.testing.assert_array_equal(c.x, t.x)
        c.x[0] = 1.7
        assert toy6.linearize_batch([c, t]).X[0, 0] == 1.7


def test_evaluate_batch(toy6):
    X, U = _random_batch(toy6, 9)
    F = toy6.evaluate_batch(X, U)
    for i in range(9):
        np.testing.assert_array_equal(F[i], toy6.evaluate(X[i], U[i]))


def test_empty_batch(toy6):
    batch = toy6.linearize_batch([])
    assert batch.A.shape == (0, 12, 12) and batch.B.shape == (0, 12, 3)


def test_gimbal_lock_names_the_index(toy6):
    X, U = _random_batch(toy6, 50)
    X[31, toy6.states.index("theta")] = np.pi / 2
    with pytest.raises(GimbalLockError, match="at index 31 of the batch"):
        toy6.linearize_batch((X, U))


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda X, U: (X[:, :11], U), r"shape \(N, 12\)"),
        (lambda X, U: (X, U[:, :2]), r"shape \(N, 3\)"),
        (lambda X, U: (X, U[:5]), "rows"),
        (lambda X, U: (X[None], U), r"shape \(N, 12\)"),
        (lambda X, U: (np.where(np.arange(12) == 4, np.nan, X), U), r"index 0 \(q\)"),
        (lambda X, U: (X, np.where(np.arange(len(U))[:, None] == 7, np.inf, U)), "index 7"),
        (lambda X, U: [X[0], U[0]], "not a Trim"),
    ],
)
def test_bad_batches(toy6, make, match):
    X, U = _random_batch(toy6, 10)
    with pytest.raises(SpecError, match=match):
        toy6.linearize_batch(make(X, U))


def test_bad_map_mode(toy6):
    X, U = _random_batch(toy6, 3)
    with pytest.raises(SpecError, match="map mode"):
        toy6.linearize_batch((X, U), mode="gpu")


def test_trim_grid_cartesian_and_list(toy6):
    grid = {"speed": [1.0, 1.5, 2.0], "yaw_rate": [0.0, 0.05]}
    tb = toy6.trim_batch(grid)
    assert isinstance(tb, TrimBatch) and len(tb) == 6 and tb.fraction_converged == 1.0
    assert tb.points[1] == {"speed": 1.0, "yaw_rate": 0.05}  # last key varies fastest
    for point, t in zip(tb.points, tb.trims):
        single = toy6.trim(**point)
        np.testing.assert_allclose(t.x, single.x, atol=1e-9)
    tl = toy6.trim_batch(tb.points)
    np.testing.assert_allclose(tl.X, tb.X, atol=1e-12)
    lin = toy6.linearize_batch(tb)
    assert lin.A.shape == (6, 12, 12)


def test_trim_grid_warm_start_gives_the_same_trims(toy6):
    points = [{"speed": s} for s in np.linspace(0.6, 2.2, 17)]
    warm = toy6.trim_batch(points)
    cold = toy6.trim_batch(points, warm_start=False)
    np.testing.assert_allclose(warm.X, cold.X, atol=1e-9)
    assert sum(t.iterations for t in warm) <= sum(t.iterations for t in cold)


def test_remus100_warm_start_uses_fewer_newton_iterations():
    require_vehicle("remus100")
    m = symform.vehicle("remus100")
    points = [{"speed": s} for s in np.linspace(1.5, 2.3, 9)]
    warm = m.trim_batch(points)
    cold = m.trim_batch(points, warm_start=False)
    np.testing.assert_allclose(warm.X, cold.X, atol=1e-9)
    assert sum(t.iterations for t in warm) < sum(t.iterations for t in cold)


def test_trim_grid_failures_raise_or_are_recorded(toy3):
    points = [{"speed": 1.0}, {"speed": 30.0}, {"speed": 1.5}]
    with pytest.raises(TrimError, match=r"trim_batch point 1 .*thrust at its upper bound"):
        toy3.trim_batch(points)
    tb = toy3.trim_batch(points, on_error="record")
    assert tb.converged.tolist() == [True, False, True]
    assert tb.trims[1] is None and "thrust" in tb.errors[1] and np.isnan(tb.X[1]).all()
    assert tb.fraction_converged == pytest.approx(2 / 3)
    with pytest.raises(TrimError, match="failed trims"):
        toy3.linearize_batch(tb)


@pytest.mark.parametrize(
    "grid, match",
    [
        ({"velocity": [1.0]}, "unknown keys"),
        ([{"speed": "fast"}], "must be a number"),
        ([1.0, 2.0], "must be a dict"),
        ({"speed": [[1.0, 2.0]]}, "1-D"),
    ],
)
def test_bad_grids(toy3, grid, match):
    with pytest.raises(SpecError, match=match):
        toy3.trim_batch(grid)


def test_bad_on_error(toy3):
    with pytest.raises(SpecError, match="on_error"):
        toy3.trim_batch([{"speed": 1.0}], on_error="ignore")


def test_remus100_grid_linearizations():
    require_vehicle("remus100")
    m = symform.vehicle("remus100")
    tb = m.trim_batch({"speed": [1.5, 2.0], "yaw_rate": [-0.1, 0.0, 0.1]})
    assert tb.fraction_converged == 1.0
    lin = m.linearize_batch(tb)
    assert lin.A.shape == (6, 12, 12) and lin.B.shape == (6, 12, 3)
    np.testing.assert_array_equal(lin.A[4], m.linearize(tb.trims[4]).A)


def test_numeric_model_pickles(toy6):
    import pickle

    t = toy6.trim(speed=1.5, yaw_rate=0.05)
    toy6.linearize(t)  # creates the (unpicklable) call buffer
    clone = pickle.loads(pickle.dumps(toy6))
    np.testing.assert_array_equal(clone.linearize(t).A, toy6.linearize(t).A)
    np.testing.assert_allclose(clone.trim(speed=1.5, yaw_rate=0.05).x, t.x, atol=1e-12)
    lin = pickle.loads(pickle.dumps(toy6.linearize(t)))
    np.testing.assert_array_equal(lin.B, toy6.linearize(t).B)


def test_gimbal_lock_in_a_trim_grid_names_the_point(toy6):
    grid = [{"speed": 1.5}, {"speed": 1.5, "psi": 0.2}, {"speed": 1.5, "theta": -np.pi / 2}]
    for on_error in ("raise", "record"):
        with pytest.raises(GimbalLockError, match="trim_batch point 2 .*gimbal lock"):
            toy6.trim_batch(grid, on_error=on_error)


def test_gimbal_lock_in_evaluations(toy6):
    X, U = _random_batch(toy6, 20)
    X[13, toy6.states.index("theta")] = -np.pi / 2
    with pytest.raises(GimbalLockError, match="at index 13 of the batch"):
        toy6.evaluate_batch(X, U)
    with pytest.raises(GimbalLockError, match="gimbal lock"):
        toy6.evaluate(X[13], U[13])
    assert np.isfinite(toy6.evaluate(X[12], U[12])).all()
