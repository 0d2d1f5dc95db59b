"""Save and load of a :class:`SimulationResult`: dict/JSON round trip, .npz and .csv files."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from symform import cli
from symform._jsonutil import dumps
from symform.sim.result import SimulationResult


def synthetic_result(n: int = 3, T: int = 7, diverged: bool = False) -> SimulationResult:
    """A small result with awkward numbers (tiny, negative, NaN after a divergence)."""
    rng = np.random.default_rng(5)
    X = rng.normal(size=(T, 6, n)) * np.array([1, 1e-20, 3, 1, 100, 0.1])[None, :, None]
    U = rng.normal(size=(T, 2, n))
    cross = rng.normal(size=(T, n))
    form = rng.normal(size=(T, n - 1))
    if diverged:
        X[-1] = np.nan
        cross[-1] = np.nan
    return SimulationResult(
        t=np.linspace(0.0, 0.3, T), X=X, U=U, state_names=["u", "v", "r", "psi", "x", "y"],
        input_names=["thrust", "rudder"], cross_track_error=cross,
        heading_error=rng.normal(size=(T, n)), formation_error=form,
        path_offset=np.arange(n) * 40.0, path_heading=0.1, tolerance=0.5, duration=0.3,
        dt=0.05, method="rk4", seed=7, comm_loss_at=None,
        diverged_at=0.3 if diverged else None, guidance={"speed": 1.5}, design={"stable": True})


def same(a: SimulationResult, b: SimulationResult) -> bool:
    return dumps(a.to_dict(series=True)) == dumps(b.to_dict(series=True))


@pytest.mark.parametrize("diverged", [False, True])
def test_dict_and_json_round_trip_is_exact(diverged):
    r = synthetic_result(diverged=diverged)
    again = SimulationResult.from_dict(r.to_dict(series=True))
    assert same(r, again)
    from_json = SimulationResult.from_json(dumps(r.to_dict(series=True)))
    assert same(r, from_json)
    np.testing.assert_array_equal(from_json.X, r.X)  # NaN where it diverged, bit for bit
    assert from_json.status == r.status


def test_the_summary_dict_is_unchanged_by_default():
    r = synthetic_result()
    assert "series" not in r.to_dict()
    assert r.to_dict(series=True)["series"]["X"] == r.X.tolist()


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_save_and_load_give_back_the_same_result(tmp_path, suffix):
    r = synthetic_result(diverged=True)
    path = r.save(tmp_path / f"run{suffix}")
    assert path.exists()
    assert same(SimulationResult.load(path), r)


def test_csv_has_named_columns(tmp_path):
    r = synthetic_result(n=3)
    path = r.save(tmp_path / "run.csv")
    lines = path.read_text().splitlines()
    assert lines[0].startswith("# symform-simulation {")
    header = next(csv.reader([lines[1]]))
    assert header[:4] == ["t", "u_0", "v_0", "r_0"]
    assert {"thrust_0", "d_perp_0", "theta_p_0", "e_x_1", "e_x_2"} <= set(header)
    assert "e_x_0" not in header
    assert len(lines) == 2 + r.t.size


def test_npz_has_named_columns(tmp_path):
    r = synthetic_result(n=2)
    path = r.save(tmp_path / "run.npz")
    with np.load(path, allow_pickle=False) as data:
        assert {"t", "u_0", "thrust_1", "e_x_1", "meta"} <= set(data.files)
        np.testing.assert_array_equal(data["y_1"], r.X[:, 5, 1])
        assert json.loads(str(data["meta"]))["n_vehicles"] == 2


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_cli_simulate_save(tmp_path, capsys, suffix):
    path = tmp_path / f"run{suffix}"
    code = cli.main(["simulate", "--duration", "5", "--save", str(path)])
    capsys.readouterr()
    assert code == 0
    loaded = SimulationResult.load(path)
    assert loaded.n_vehicles == 3 and loaded.duration == 5.0
    assert loaded.t[-1] == pytest.approx(5.0)
