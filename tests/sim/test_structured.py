"""The structured (leader first, followers in chunks) simulation equals the stacked one."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from symform.fleet.spec import FleetSpec
from symform.limits import memory_limit
from symform.sim import simulate_spec
from symform.sim.structured import (
    MAX_CHUNK_VEHICLES,
    chunk_size_for,
    simulate_spec_structured,
    simulate_structured,
)

TIGHT = {"rtol": 1e-8, "atol": 1e-10}


@pytest.mark.parametrize("topology, comm_loss_at, feedforward", [
    ("star", None, False), ("chain", None, False), ("chain", 60.0, False),
    ("star", 60.0, False), ("chain", None, True)])
def test_structured_equals_stacked_for_50_followers(topology, comm_loss_at, feedforward):
    spec = FleetSpec(followers=50, topology=topology, leader_speed_feedforward=feedforward)
    options = dict(seed=1, duration=120.0, comm_loss_at=comm_loss_at, **TIGHT)
    stacked = simulate_spec(spec, method="scipy", **options).to_dict()
    # chunks of 7: the chain's broadcast crosses seven chunk boundaries
    structured = simulate_spec_structured(spec, chunk_size=7, **options)
    assert structured.chunks == 8
    got = structured.to_dict()
    for key in ("final_formation_error", "initial_formation_error"):
        np.testing.assert_allclose(got[key], stacked[key], rtol=0, atol=2e-4)
    for key in ("final_cross_track_error", "initial_cross_track_error"):
        np.testing.assert_allclose(got[key], stacked[key], rtol=0, atol=1e-6)
    np.testing.assert_allclose(got["final_heading_error_deg"], stacked["final_heading_error_deg"],
                               rtol=0, atol=1e-5)
    for key in ("max_abs_formation_error_last_60s", "peak_formation_error",
                "max_abs_cross_track_error_last_60s"):
        assert got[key] == pytest.approx(stacked[key], abs=2e-4)
    for key in ("converged", "diverged", "status", "settling_time", "followers"):
        assert got[key] == stacked[key]
    summary = got["summary"]["final_formation_error"]
    assert summary["max"] == pytest.approx(np.max(np.abs(stacked["final_formation_error"])),
                                           abs=2e-4)
    assert summary["p50"] <= summary["p99"] <= summary["max"]
    # the worst vehicle by its fleet index (follower i is vehicle i)
    assert summary["worst"] == 1 + int(np.argmax(np.abs(stacked["final_formation_error"])))


MIXED_FLEET = Path(__file__).resolve().parents[2] / "examples" / "remus100-mixed-fleet.toml"


def _assert_6dof_equal(spec, chunk_size, **options):
    stacked = simulate_spec(spec, method="scipy", **options, **TIGHT).to_dict()
    result = simulate_spec_structured(spec, chunk_size=chunk_size, **options, **TIGHT)
    got = result.to_dict()
    assert result.chunks == -(-spec.followers // chunk_size)
    for key in ("final_formation_error", "initial_formation_error", "final_depth_error",
                "initial_depth_error"):
        np.testing.assert_allclose(got[key], stacked[key], rtol=0, atol=2e-4, err_msg=key)
    for key in ("final_cross_track_error", "initial_cross_track_error"):
        np.testing.assert_allclose(got[key], stacked[key], rtol=0, atol=1e-5, err_msg=key)
    np.testing.assert_allclose(got["final_heading_error_deg"], stacked["final_heading_error_deg"],
                               rtol=0, atol=1e-4)
    for key in ("max_abs_formation_error_last_60s", "peak_formation_error",
                "max_abs_cross_track_error_last_60s", "max_abs_depth_error_last_60s"):
        assert got[key] == pytest.approx(stacked[key], abs=2e-4), key
    for key in ("converged", "diverged", "status", "settling_time", "followers"):
        assert got[key] == stacked[key], key
    depth = got["summary"]["final_depth_error"]
    assert depth["max"] == pytest.approx(np.max(np.abs(stacked["final_depth_error"])), abs=2e-4)
    assert depth["worst"] == int(np.argmax(np.abs(stacked["final_depth_error"])))
    assert got["guidance"]["depth_limit"] == stacked["guidance"]["depth_limit"]
    return got


@pytest.mark.parametrize("topology, comm_loss_at", [
    ("star", None), ("chain", None), ("chain", 40.0)])
def test_structured_equals_stacked_6dof(topology, comm_loss_at):
    """50 REMUS 100 (6DOF, 3D guidance) in chunks of 7: the chain's broadcast crosses seven
    chunk boundaries; the depth errors are regulated and reported too."""
    spec = FleetSpec(followers=50, model="remus100", topology=topology)
    _assert_6dof_equal(spec, 7, seed=1, duration=60.0, comm_loss_at=comm_loss_at)


@pytest.mark.parametrize("topology", ["star", "chain"])
def test_structured_equals_stacked_heterogeneous_6dof(topology):
    """A mixed fleet (REMUS 100 and a ballasted REMUS 100, each with its own model, trim
    and gain): a follower reads its reference's trim speed, which its chunk does not hold."""
    spec = dataclasses.replace(FleetSpec.from_toml(MIXED_FLEET), topology=topology,
                               leader_speed_feedforward=True)
    got = _assert_6dof_equal(spec, 1, seed=2, duration=40.0)
    assert got["guidance"]["models"] == ["remus100", "remus100-ballasted"]


@pytest.mark.parametrize("topology", ["star", "chain"])
def test_structured_equals_stacked_heterogeneous_planar(tmp_path, topology):
    """Planar followers of two models and two trim speeds, in chunks of 3."""
    path = tmp_path / "mixed.toml"
    path.write_text(f'''[fleet]
followers = 7
topology = "{topology}"

[[followers]]
count = 4
speed = 1.3

[[followers]]
count = 3
model = "remus100-3dof"
''')
    spec = FleetSpec.from_cli(spec_path=path)
    options = dict(seed=1, duration=120.0, **TIGHT)
    stacked = simulate_spec(spec, method="scipy", **options).to_dict()
    structured = simulate_spec_structured(spec, chunk_size=3, **options)
    assert structured.chunks == 3
    got = structured.to_dict()
    for key in ("final_formation_error", "initial_formation_error"):
        np.testing.assert_allclose(got[key], stacked[key], rtol=0, atol=2e-4)
    for key in ("final_cross_track_error", "initial_cross_track_error"):
        np.testing.assert_allclose(got[key], stacked[key], rtol=0, atol=1e-6)


def test_a_non_guidance_is_refused_in_one_line():
    from symform.errors import SimulationError

    with pytest.raises(SimulationError, match="fleet guidance") as info:
        simulate_structured(object(), np.zeros((12, 3)))
    assert "\n" not in str(info.value)


def test_chunking_does_not_change_the_answer():
    spec = FleetSpec(followers=12, topology="chain")
    one = simulate_spec_structured(spec, seed=3, duration=60.0, chunk_size=12, **TIGHT)
    many = simulate_spec_structured(spec, seed=3, duration=60.0, chunk_size=5, **TIGHT)
    assert (one.chunks, many.chunks) == (1, 3)
    np.testing.assert_allclose(many.final_formation_error, one.final_formation_error, atol=1e-5)
    np.testing.assert_allclose(many.data["peak_e"], one.data["peak_e"], atol=1e-5)


@pytest.mark.parametrize("link", [None, "sampled"])
def test_a_chain_in_time_windows_is_the_same_run(link):
    """The wavefront (chunks x time windows) continues each chunk where it stopped."""
    from symform.sim.broadcast import BroadcastLink

    link = BroadcastLink(rate=2.0, delay=0.7, packet_loss=0.3) if link else None
    spec = FleetSpec(followers=6, topology="chain")
    options = dict(seed=3, duration=60.0, chunk_size=2, link=link, comm_loss_at=50.0, **TIGHT)
    whole = simulate_spec_structured(spec, windows=1, **options)
    cut = simulate_spec_structured(spec, windows=4, **options)
    for key in ("final_e", "final_cross", "peak_e", "window_e", "settle", "initial_e"):
        np.testing.assert_allclose(cut.data[key], whole.data[key], atol=1e-5, err_msg=key)


def test_a_6dof_chain_over_a_sampled_link_in_time_windows_is_the_same_run(tmp_path):
    """The link model (rate, delay, loss) holds 12-state packets; a 6DOF chain cut into
    time windows continues each chunk where it stopped; ``save`` writes 12 states."""
    from symform.sim import guidance_for_spec
    from symform.sim.broadcast import BroadcastLink

    link = BroadcastLink(rate=2.0, delay=0.7, packet_loss=0.3)
    spec = FleetSpec(followers=4, model="remus100", topology="chain")
    options = dict(seed=3, duration=30.0, chunk_size=2, link=link, comm_loss_at=25.0, **TIGHT)
    whole = simulate_spec_structured(spec, windows=1, save=tmp_path, **options)
    cut = simulate_spec_structured(spec, windows=3, **options)
    for key in ("final_e", "final_cross", "final_depth", "window_depth", "settle"):
        np.testing.assert_allclose(cut.data[key], whole.data[key], atol=1e-5, err_msg=key)
    continuous = simulate_spec_structured(spec, **{**options, "link": None})
    assert not np.allclose(continuous.data["final_e"], whole.data["final_e"], atol=1e-3)
    with np.load(tmp_path / "chunk-00001.npz") as chunk:
        assert chunk["X"].shape == (61, 12, 2)
        ids = chunk["vehicles"]
        z = chunk["X"][-1, list(chunk["state_names"]).index("z")]
    depth = guidance_for_spec(spec)[0].path_depth[ids]
    np.testing.assert_allclose(z - depth, whole.data["final_depth"][ids], atol=1e-9)


def test_chunk_size_follows_the_memory_budget(tmp_path):
    assert chunk_size_for(6, 1201, 1, budget=10**12) == MAX_CHUNK_VEHICLES
    small = chunk_size_for(6, 1201, 1, budget=2 * 8 * 40 * 6 * 100)
    assert small == 100
    assert chunk_size_for(6, 1201, 2, budget=2 * 8 * 40 * 6 * 100) == 50
    # saving trajectories makes each vehicle cost its samples too
    assert chunk_size_for(6, 1201, 1, save=True, budget=2 * 8 * 40 * 6 * 100) < small
    # and a slow link's packets in flight (delay x rate + 2 of them)
    assert chunk_size_for(6, 1201, 1, in_flight=40, budget=2 * 8 * 40 * 6 * 100) == 50
    # a saved 20 s run: 41 samples, 8 * (40 * 6 + 41 * 6) bytes a vehicle; room for 4
    with memory_limit(2 * 8 * (40 * 6 + 41 * 6) * 4):
        result = simulate_spec_structured(FleetSpec(followers=9), seed=0, duration=20.0,
                                          save=tmp_path)
    assert result.chunk_size == 4 and result.chunks == 3


def test_save_writes_chunk_trajectories(tmp_path):
    out = tmp_path / "run"
    spec = FleetSpec(followers=5)
    result = simulate_spec_structured(spec, seed=0, duration=10.0, chunk_size=3, save=out)
    files = sorted(p.name for p in out.iterdir())
    assert files == ["chunk-00000.npz", "chunk-00001.npz", "leader.npz", "vehicles.json"]
    with np.load(out / "chunk-00001.npz") as chunk:
        assert chunk["X"].shape == (21, 6, 2)
        assert list(chunk["vehicles"]) == [4, 5]
    stacked = simulate_spec(spec, seed=0, duration=10.0, method="scipy", record_dt=0.5)
    assert result.saved == str(out)
    np.testing.assert_allclose(np.load(out / "chunk-00000.npz")["X"][-1],
                               stacked.X[-1][:, 1:4], atol=1e-4)


def test_large_saved_fleet_keeps_its_per_vehicle_lists_in_the_store(tmp_path, monkeypatch):
    import json

    from symform.sim import structured

    out = tmp_path / "run"
    small = simulate_spec_structured(FleetSpec(followers=3), seed=0, duration=5.0).to_dict()
    assert len(small["final_formation_error"]) == 3 and small["per_vehicle_file"] is None
    monkeypatch.setattr(structured, "STDOUT_VEHICLES", 2)  # "large" = more than 2 followers
    data = simulate_spec_structured(FleetSpec(followers=3), seed=0, duration=5.0,
                                    save=out).to_dict()
    assert data["final_formation_error"] is None and data["final_cross_track_error"] is None
    assert data["per_vehicle_file"] == str(out / "vehicles.json")
    stored = json.loads((out / "vehicles.json").read_text())
    assert max(abs(v) for v in stored["final_e"][1:]) == pytest.approx(
        data["summary"]["final_formation_error"]["max"], rel=1e-6)
    assert max(small["final_formation_error"], key=abs) == pytest.approx(
        max(stored["final_e"][1:], key=abs), rel=1e-6)


@pytest.mark.slow
def test_dask_workers_give_the_in_process_answer():
    spec = FleetSpec(followers=8, topology="chain")
    here = simulate_spec_structured(spec, seed=2, duration=30.0, chunk_size=3, **TIGHT)
    # a wavefront of 3 chunks x 8 time windows on 2 workers
    there = simulate_spec_structured(spec, seed=2, duration=30.0, chunk_size=3, workers=2,
                                     **TIGHT)
    assert there.workers == 2 and there.chunks == 3
    np.testing.assert_allclose(there.final_formation_error, here.final_formation_error,
                               atol=1e-4)
    np.testing.assert_allclose(there.data["peak_e"], here.data["peak_e"], atol=1e-4)


def test_cli_chooses_the_structured_simulation_for_large_fleets(monkeypatch, capsys, tmp_path):
    import json

    import symform.sim.structured as structured
    from symform import cli

    argv = ["simulate", "--followers", "3", "--duration", "10", "--json"]
    assert cli.main(argv) == 0
    stacked = json.loads(capsys.readouterr().out)
    assert "summary" not in stacked
    monkeypatch.setattr(structured, "STRUCTURED_FROM", 3)
    assert cli.main(argv + ["--save", str(tmp_path / "out")]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["method"] == "structured" and got["workers"] == 0
    assert got["summary"]["final_formation_error"]["max"] == pytest.approx(
        max(abs(v) for v in got["final_formation_error"]))
    np.testing.assert_allclose(got["final_formation_error"], stacked["final_formation_error"],
                               atol=1e-3)
    assert (tmp_path / "out" / "vehicles.json").is_file()
    assert (tmp_path / "out" / "chunk-00000.npz").is_file()


@pytest.mark.parametrize("topology", ["star", "chain"])
def test_progress_counts_the_chunks(monkeypatch, capsys, topology):
    """``progress=True`` opens one bar over the leader and the chunks and advances it once
    per chunk (a chain's time windows count once); without it nothing is drawn."""
    from contextlib import contextmanager

    import symform.sim.structured as structured

    calls = []

    @contextmanager
    def recorder(enabled, *, total=None, description=""):
        calls.append({"enabled": enabled, "total": total, "advanced": 0})

        class Bar:
            def advance(self, n=1):
                calls[-1]["advanced"] += n

        yield Bar()

    monkeypatch.setattr(structured, "progress_bar", recorder)
    spec = FleetSpec(followers=7, topology=topology)
    result = simulate_spec_structured(spec, seed=0, duration=10.0, chunk_size=3, windows=3,
                                      progress=True)
    assert result.chunks == 3
    assert calls == [{"enabled": True, "total": 4, "advanced": 4}]
    monkeypatch.undo()
    simulate_spec_structured(spec, seed=0, duration=10.0, chunk_size=3)
    assert capsys.readouterr().err == ""
