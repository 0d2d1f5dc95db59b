"""Monte Carlo sweeps on Dask: store, resume, killed worker, bad scheduler/store, ROA."""

import json
import os
import signal
import threading
import time

import numpy as np
import pytest

from symform._jsonutil import dumps
from symform.errors import SweepError
from symform.sim import RunParams, region_of_attraction, run_sweep, sweep_parameters
from symform.sim.sweep import LOCAL_CLUSTER_OPTIONS, execute, load_stored, write_atomic


def _short(runs, seed=0, duration=120.0):
    return sweep_parameters(runs, seed, duration=duration)


def test_parameters_are_deterministic_and_keys_unique():
    a, b = _short(12), _short(12)
    assert a == b
    assert len({p.key for p in a}) == 12
    assert a[0].speed == 1.5 and a[0].followers == 2 and a[0].comm_loss_at is None
    assert {p.followers for p in a} <= {2, 4}
    assert _short(3, seed=1) != _short(3, seed=0)


def test_execute_matches_a_direct_simulation():
    from symform.fleet.spec import FleetSpec
    from symform.sim import simulate_spec

    p = RunParams(seed=7, duration=120.0)
    summary = execute(p)
    direct = simulate_spec(FleetSpec(), seed=7, duration=120.0, record_dt=1.0).to_dict()
    assert summary["final_formation_error"] == direct["final_formation_error"]
    assert summary["converged"] == direct["converged"]


def test_atomic_write_and_corrupt_entries_are_redone(tmp_path):
    run = RunParams(seed=1, duration=5.0)
    record = execute(run)
    path = tmp_path / f"{run.key}.json"
    write_atomic(path, record)
    assert load_stored(tmp_path, run.key) == json.loads(json.dumps(record))
    path.write_text("{truncated")
    assert load_stored(tmp_path, run.key) is None
    assert list(tmp_path.glob("*.tmp")) == []


def test_sweep_local_cluster_and_resume(tmp_path):
    store = tmp_path / "store"
    params = _short(4)
    first = run_sweep(parameters=params, store=store, workers=2)
    d = first.to_dict()
    assert d["runs"] == 4 and d["completed"] == 4 and d["resumed"] == 0
    assert d["store"] == str(store)
    assert 0 <= d["converged"] <= 4 and d["settling_time"]["count"] == d["converged"]
    files = sorted(store.glob("*.json"))
    assert [f.stem for f in files] == sorted(p.key for p in params)
    again = run_sweep(parameters=params, store=store, workers=2)
    assert again.resumed == 4
    assert dumps(again) == dumps(first).replace('"resumed": 0', '"resumed": 4')
    assert "converged" in first.format_table()
    written = first.plot(tmp_path / "hist")
    assert [p.suffix for p in written] == [".png", ".svg"]
    serial = run_sweep(parameters=params, store=tmp_path / "serial", workers=0)
    assert serial.results == first.results  # in-process mode: the same runs, same numbers
    assert sorted(f.read_bytes() for f in (tmp_path / "serial").glob("*.json")) == sorted(
        f.read_bytes() for f in files)


def test_killed_worker_loses_no_results(tmp_path):
    from dask.distributed import Client, LocalCluster

    store = tmp_path / "store"
    params = _short(14, seed=3, duration=600.0)
    with LocalCluster(n_workers=2, **LOCAL_CLUSTER_OPTIONS) as cluster:
        with Client(cluster) as client:  # only to learn the worker processes' ids
            pids = list(client.run(os.getpid).values())
        killed = []

        def killer():
            deadline = time.time() + 60
            while time.time() < deadline and len(list(store.glob("*.json"))) < 2:
                time.sleep(0.05)
            os.kill(pids[0], signal.SIGKILL)
            killed.append(len(list(store.glob("*.json"))))

        thread = threading.Thread(target=killer)
        thread.start()
        result = run_sweep(parameters=params, store=store, scheduler=cluster.scheduler_address)
        thread.join()
    assert killed and killed[0] < 14  # the kill happened mid-sweep
    assert result.completed == 14 and result.runs == 14
    files = sorted(store.glob("*.json"))
    assert len(files) == 14
    stored = [json.loads(f.read_text()) for f in files]
    assert sorted(s["key"] for s in stored) == sorted(p.key for p in params)
    assert all(s["status"] != "error" for s in stored)


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:9", "not-an-address"])
def test_unreachable_scheduler_fails_fast(tmp_path, address):
    start = time.perf_counter()
    with pytest.raises(SweepError, match="cannot reach the Dask scheduler"):
        run_sweep(runs=2, scheduler=address, store=tmp_path / "s")
    assert time.perf_counter() - start < 15.0


def test_unwritable_store(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    with pytest.raises(SweepError, match="not a writable directory"):
        run_sweep(runs=2, store=blocker)
    with pytest.raises(SweepError, match="not a writable directory"):
        run_sweep(runs=2, store=blocker / "sub")


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write into read-only directories")
def test_read_only_store(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    with pytest.raises(SweepError, match="not a writable directory"):
        run_sweep(runs=2, store=ro)


@pytest.mark.parametrize("kwargs, match", [
    ({"runs": -1}, "runs"), ({"workers": -1}, "workers"), ({"workers": 1.5}, "workers"),
    ({"seed": 1.5}, "seed"),
])
def test_bad_counts(tmp_path, kwargs, match):
    with pytest.raises(SweepError, match=match):
        run_sweep(store=tmp_path / "s", **kwargs)


def test_region_of_attraction_small_grid(tmp_path):
    roa = region_of_attraction(cross_track=(0.5, 20.0), heading_deg=(0.0, 60.0), samples=1,
                               duration=300.0, store=tmp_path / "roa", workers=0)
    sat = roa.fraction["guidance saturation"]
    raw = roa.fraction["raw linear feedback"]
    assert sat.shape == (2, 2)
    np.testing.assert_array_equal(sat, 1.0)  # saturation: all converge
    assert raw[0, 0] == 1.0                 # near the path the raw law is the same design
    assert raw.mean() < sat.mean()          # ... but far off it fails
    d = roa.to_dict()
    assert set(d["fraction_converged"]) == {"guidance saturation", "raw linear feedback"}
    assert "fraction converged" in roa.format_table() and "|" in roa.to_markdown()
    assert len(roa.plot(tmp_path / "roa-map")) == 2
    again = region_of_attraction(cross_track=(0.5, 20.0), heading_deg=(0.0, 60.0), samples=1,
                                 duration=300.0, store=tmp_path / "roa2", workers=0)
    assert dumps(again) == dumps(roa)


def test_region_of_attraction_map_cells_are_centred_on_the_grid(tmp_path, monkeypatch):
    # a cell of the drawn map is centred on its grid point, halfway to its neighbours, as
    # cells_meeting assumes (an imshow extent from first to last value shifts the cells)
    import matplotlib.pyplot as plt

    from symform.sim.roa import RegionOfAttraction, cell_edges

    cross, heading = np.array([0.5, 2.0, 8.0]), np.array([0.0, 30.0, 60.0, 90.0])
    frac = np.arange(12, dtype=float).reshape(3, 4) / 11
    roa = RegionOfAttraction(cross_track=cross, heading_deg=heading,
                             fraction={"guidance saturation": frac}, samples=1, duration=1.0)
    captured = []
    monkeypatch.setattr(plt, "close", lambda fig=None: captured.append(fig))
    roa.plot(tmp_path / "map")
    mesh = captured[-1].axes[0].collections[0]
    corners = mesh.get_coordinates()  # (rows + 1, cols + 1, 2): x = heading, y = cross-track
    np.testing.assert_allclose(corners[0, :, 0], cell_edges(heading))
    np.testing.assert_allclose(corners[:, 0, 1], cell_edges(cross))
    np.testing.assert_allclose(np.asarray(mesh.get_array()).reshape(3, 4), frac)
