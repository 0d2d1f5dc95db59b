"""Bad input to the sim layer: refused early, on one line, and nothing is lost."""

import dataclasses
import json
import math
import os
import time
from pathlib import Path

import pytest

from symform.errors import (
    ResourceLimitError,
    SimulationError,
    SpecError,
    SweepError,
    SymformError,
)
from symform.fleet.spec import FleetSpec
from symform.limits import cpu_count, memory_limit
from symform.sim import (
    InitialEnvelope,
    RunParams,
    run_sweep,
    sample_initial_state,
    simulate,
    simulate_spec,
)
from symform.sim.plotting import check_plot_stem
from symform.sim.sweep import execute, load_stored, write_atomic


def _one_line(exc_info) -> str:
    text = str(exc_info.value)
    assert "\n" not in text and text
    assert isinstance(exc_info.value, SymformError)
    return text


# ------------------------------------------------------------------ simulate
@pytest.mark.parametrize("kwargs, match", [
    ({"dt": 1e-12, "duration": 1.0}, "integration steps"),
    ({"duration": 1e12}, "integration steps"),
    ({"duration": 1e6, "dt": 1e-3}, "integration steps"),
])
def test_unbounded_step_counts_are_refused_at_once(paper_spec, kwargs, match):
    start = time.perf_counter()
    with pytest.raises(ResourceLimitError, match=match) as exc:
        simulate_spec(paper_spec, **kwargs)
    assert "--dt" in _one_line(exc) and "--duration" in str(exc.value)
    assert time.perf_counter() - start < 2.0


def test_memory_of_the_stored_trajectory_is_checked_first(paper_guidance):
    X0 = sample_initial_state(paper_guidance, InitialEnvelope(), 0)
    with memory_limit("100K"), pytest.raises(ResourceLimitError, match="--max-memory") as exc:
        simulate(paper_guidance, X0, duration=600.0)
    assert "--duration" in _one_line(exc)


@pytest.mark.parametrize("kwargs, match", [
    ({"comm_loss_at": 1e9, "duration": 5.0}, "within the run"),
    ({"comm_loss_at": float("nan"), "duration": 5.0}, "within the run"),
    ({"comm_loss_at": "3", "duration": 5.0}, "communication-loss time must be a number"),
    ({"rtol": 10.0}, r"rtol must lie in \(0, 1\)"),
    ({"rtol": 1.0}, r"rtol must lie in \(0, 1\)"),
    ({"rtol": float("nan")}, "rtol"),
    ({"rtol": -1.0}, "rtol"),
    ({"atol": float("inf")}, "atol"),
    ({"rtol": "1e-6"}, "rtol must be a number"),
    ({"duration": "5"}, "duration must be a number"),
    ({"dt": True}, "time step dt must be a number"),
    ({"tolerance": float("nan")}, "convergence tolerance"),
    ({"tolerance": 0.0}, "convergence tolerance"),
])
def test_nonsense_options_are_refused(paper_spec, kwargs, match):
    with pytest.raises(SimulationError, match=match) as exc:
        simulate_spec(paper_spec, **kwargs)
    _one_line(exc)


@pytest.mark.parametrize("distance", [1e308, 1e12])
def test_absurd_separations_are_refused_not_converged(distance):
    # The spec refuses them at its door ...
    with pytest.raises(SpecError, match="desired_distance") as exc:
        FleetSpec().with_overrides(desired_distance=distance)
    _one_line(exc)
    # ... and the simulation refuses them too when a spec was built around the checks.
    spec = dataclasses.replace(FleetSpec(), desired_distance=distance)
    with pytest.raises(SimulationError, match="initial state reaches") as exc:
        simulate_spec(spec, duration=5.0)
    assert "desired_distance" in _one_line(exc)


def test_absurd_initial_state_is_refused(paper_guidance):
    X0 = sample_initial_state(paper_guidance, InitialEnvelope(), 0)
    X0[0, 0] = 1e300
    with pytest.raises(SimulationError, match="initial state reaches"):
        simulate(paper_guidance, X0, duration=5.0)
    with pytest.raises(SimulationError, match="array of real numbers"):
        simulate(paper_guidance, [["a"]], duration=5.0)


# ------------------------------------------------------------------ sweep
def test_a_billion_runs_is_refused_at_once(tmp_path):
    start = time.perf_counter()
    with pytest.raises(ResourceLimitError, match="sweep runs") as exc:
        run_sweep(runs=10**9, store=tmp_path / "s", workers=0)
    _one_line(exc)
    assert time.perf_counter() - start < 2.0
    with memory_limit("1M"), pytest.raises(ResourceLimitError, match="--max-memory"):
        run_sweep(runs=1000, store=tmp_path / "s", workers=0)


def test_parameters_must_be_run_params(tmp_path):
    with pytest.raises(SweepError, match="RunParams") as exc:
        run_sweep(parameters=[{"seed": 1}], store=tmp_path / "s", workers=0)
    _one_line(exc)


def test_workers_are_capped_at_the_cpu_count(tmp_path, monkeypatch):
    import symform.sim.sweep as sweep

    seen = []

    class Refused:
        def __init__(self, scheduler, workers):
            seen.append(workers)
            raise SweepError("no cluster in this test")

    monkeypatch.setattr(sweep, "_Cluster", Refused)
    params = [RunParams(seed=1, duration=5.0)]
    with pytest.raises(SweepError, match="no cluster"):
        run_sweep(parameters=params, store=tmp_path / "s", workers=1000)
    assert seen == [cpu_count()]
    # Everything already stored: no cluster is started, and the cap is reported.
    run_sweep(parameters=params, store=tmp_path / "s", workers=0)
    result = run_sweep(parameters=params, store=tmp_path / "s", workers=1000)
    assert result.resumed == 1 and len(seen) == 1
    assert any("capped" in n for n in result.to_dict()["notes"])
    assert "capped" in result.format_table()


def _valid_record():
    run = RunParams(seed=2, duration=5.0)
    return run, json.loads(json.dumps(execute(run)))


def _bad_records():
    run, good = _valid_record()
    nan_metric = json.dumps(good).replace(
        f'"peak_formation_error": {json.dumps(good["peak_formation_error"])}',
        '"peak_formation_error": NaN')
    assert "NaN" in nan_metric
    other = dict(good, key="0" * 24)
    wrong_type = dict(good, converged="yes")
    return {
        "list": "[]",
        "null": "null",
        "key and status only": json.dumps({"key": run.key, "status": "converged"}),
        "nan metric": nan_metric,
        "wrong type": json.dumps(wrong_type),
        "foreign key": json.dumps(other),
        "params of another run": json.dumps(dict(good, params=dict(good["params"], seed=3))),
        "truncated": json.dumps(good)[:50],
    }


@pytest.mark.parametrize("name", list(_bad_records()))
def test_invalid_store_records_are_kept_aside_and_rerun(tmp_path, name):
    run, good = _valid_record()
    content = _bad_records()[name]
    store = tmp_path / "store"
    store.mkdir()
    path = store / f"{run.key}.json"
    path.write_text(content)
    assert load_stored(store, run.key) is None
    result = run_sweep(parameters=[run], store=store, workers=0)
    d = result.to_dict()
    assert d["completed"] == 1 and d["resumed"] == 0 and d["invalid_records"] == 1
    entry = d["invalid_files"][0]
    assert entry["path"] == str(path) and entry["kept_as"] == str(path) + ".invalid-1"
    assert (store / f"{run.key}.json.invalid-1").read_text() == content  # never deleted
    assert json.loads(path.read_text()) == good  # re-run and stored again
    again = run_sweep(parameters=[run], store=store, workers=0).to_dict()
    assert again["resumed"] == 1 and again["invalid_records"] == 0  # reported once


def test_a_directory_in_place_of_a_record_is_moved_aside(tmp_path):
    run, good = _valid_record()
    store = tmp_path / "store"
    (store / f"{run.key}.json" / "inner").mkdir(parents=True)
    (store / f"{run.key}.json.invalid-1").write_text("older")
    result = run_sweep(parameters=[run], store=store, workers=0)
    assert result.completed == 1 and len(result.invalid_records) == 1
    assert "directory" in result.invalid_records[0]["reason"]
    assert (store / f"{run.key}.json.invalid-2" / "inner").is_dir()
    assert (store / f"{run.key}.json.invalid-1").read_text() == "older"
    assert json.loads((store / f"{run.key}.json").read_text()) == good


def test_cluster_start_failure_is_one_sweep_error(tmp_path, monkeypatch):
    import dask.distributed

    class Broken:
        def __init__(self, *args, **kwargs):
            raise RuntimeError("Nanny failed to start.\nworker died")

    monkeypatch.setattr(dask.distributed, "LocalCluster", Broken)
    with pytest.raises(SweepError, match="failed to start") as exc:
        run_sweep(parameters=[RunParams(seed=1, duration=5.0)], store=tmp_path, workers=1)
    assert "Nanny failed to start" in _one_line(exc) and "--workers 0" in str(exc.value)


def test_interrupt_during_cluster_start_closes_it(tmp_path, monkeypatch):
    import logging

    import dask.distributed
    from distributed.deploy.spec import SpecCluster

    real = dask.distributed.LocalCluster
    started = []

    class Interrupted(real):
        def __init__(self, *args, **kwargs):
            started.append(self)
            super().__init__(*args, **kwargs)
            raise KeyboardInterrupt

    monkeypatch.setattr(dask.distributed, "LocalCluster", Interrupted)
    before = set(SpecCluster._instances)
    try:
        with pytest.raises(KeyboardInterrupt):
            run_sweep(parameters=[RunParams(seed=1, duration=5.0)], store=tmp_path, workers=1)
        assert started and str(started[0].status) == "Status.closed"
        assert not set(SpecCluster._instances) - before  # nothing left for atexit
    finally:
        logging.getLogger("distributed").setLevel(logging.CRITICAL)
        for cluster in started:
            cluster.close()


# ------------------------------------------------------------------ plots
@pytest.fixture(scope="module")
def short_result():
    return simulate_spec(FleetSpec(), seed=0, duration=5.0)


def test_check_plot_stem_refuses_bad_targets(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    (tmp_path / "busy-trajectories.png").mkdir()
    cases = [("", "empty"), ("   ", "empty"), (str(tmp_path) + "/", "names a directory"),
             (tmp_path / ".", "names a directory"), (blocker / "run", "not a directory"),
             (tmp_path / "busy", "is a directory")]
    for stem, match in cases:
        with pytest.raises(SpecError, match=match) as exc:
            check_plot_stem(stem)
        _one_line(exc)
    with pytest.raises(SpecError, match="is a directory"):
        check_plot_stem(tmp_path / "busy-trajectories", kind="sweep")
    assert check_plot_stem(tmp_path / "new" / "run") == tmp_path / "new" / "run"
    assert not (tmp_path / "new").exists()  # checking creates nothing


def test_result_plot_validates_before_drawing(short_result, tmp_path):
    (tmp_path / "run-formation-errors.svg").mkdir()
    with pytest.raises(SpecError, match="is a directory"):
        short_result.plot(tmp_path / "run")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run-formation-errors.svg"]
    with pytest.raises(SpecError, match="empty"):
        short_result.plot("")


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write into read-only directories")
def test_plot_into_a_read_only_directory(short_result, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    with pytest.raises(SpecError, match="not writable"):
        short_result.plot(ro / "run")


def test_sweep_plot_validates_its_stem(tmp_path):
    run, good = _valid_record()
    write_atomic(tmp_path / f"{run.key}.json", good)
    result = run_sweep(parameters=[run], store=tmp_path, workers=0)
    with pytest.raises(SpecError, match="names a directory"):
        result.plot(tmp_path)
    assert math.isfinite(result.convergence_rate)


def test_parameters_are_consumed_lazily(tmp_path):
    """A parameter generator is read run by run, not listed first (streamed sweeps)."""
    first = RunParams(seed=1, duration=5.0)

    def runs():
        yield first
        assert (tmp_path / f"{first.key}.json").is_file()  # run 1 done before run 2 is drawn
        yield RunParams(seed=2, duration=5.0)

    result = run_sweep(parameters=runs(), store=tmp_path, workers=0)
    assert result.completed == 2


def test_progress_goes_to_stderr_and_scipy_reports_it(paper_guidance, monkeypatch):
    import itertools
    import sys

    import symform.sim.ivp as ivp
    from symform._progress import progress
    from symform.sim.integrate import integrate_scipy, output_grid

    with progress(True, total=5.0, description="simulating") as bar:
        assert bar._bar.console.file is sys.stderr  # stdout carries the table or JSON
    clock = itertools.count(step=1.0)
    monkeypatch.setattr(ivp.time, "monotonic", lambda: next(clock))
    seen = []
    X0 = sample_initial_state(paper_guidance, InitialEnvelope(), 0)
    integrate_scipy(paper_guidance.closed_loop, X0, output_grid(5.0, 1.0), progress=seen.append)
    assert seen and 0.0 <= min(seen) and max(seen) <= 5.0


def test_local_cluster_starts_without_port_warnings():
    """The dashboard's default port taken by another cluster gives no warning."""
    import socket
    import warnings

    from symform.sim.sweep import _Cluster

    blocker = socket.socket()
    try:
        try:
            blocker.bind(("127.0.0.1", 8787))
            blocker.listen()
        except OSError:
            pass  # already taken by someone else: the same situation
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            cluster = _Cluster(None, 1)
            try:
                assert cluster.client.submit(sum, [1, 2]).result() == 3
            finally:
                cluster.close()
        assert not [w for w in caught if "port" in str(w.message).lower()]
    finally:
        blocker.close()


# ------------------------------------------------- plant and linearization
def test_plant_of_a_wrong_type_is_a_clear_error():
    from symform.sim import VehiclePlant

    with pytest.raises(SimulationError, match="NumericModel or SymbolicModel") as exc:
        VehiclePlant("paper-remus-3dof")
    _one_line(exc)


def test_trim_beyond_the_thrust_bound_names_the_bound():
    from symform.sim import plant_for

    with pytest.raises(SimulationError, match="no straight trim at 5 m/s.*thrust at its upper"
                       ) as exc:
        plant_for("paper-remus-3dof").trim(5.0)
    _one_line(exc)


def test_6dof_spec_infeasible_trim_is_refused_by_simulate():
    with pytest.raises(SymformError, match="trim|bound") as exc:
        simulate_spec(FleetSpec().with_overrides(model="remus100", speed=8.0), seed=0,
                      duration=1.0)
    _one_line(exc)


def test_6dof_path_above_the_surface_is_refused_by_simulate():
    with pytest.raises(SymformError, match="above the surface|path_depth") as exc:
        simulate_spec(FleetSpec().with_overrides(model="remus100", path_depth=-3.0), seed=0,
                      duration=1.0)
    _one_line(exc)


def test_6dof_follower_without_stern_plane_is_refused_by_simulate(tmp_path):
    import symform.vehicles

    src = (Path(symform.vehicles.__file__).parent / "data" / "remus100.toml").read_text(
        encoding="utf-8")
    assert "stern_plane" in src
    (tmp_path / "nostern.toml").write_text(src.replace("stern_plane", "bow_plane"),
                                           encoding="utf-8")
    spec_file = tmp_path / "fleet.toml"
    spec_file.write_text('[vehicle]\nmodel = "remus100"\n[fleet]\npath_depth = 10.0\n'
                         '[[followers]]\nmodel = "nostern.toml"\ncount = 1\n',
                         encoding="utf-8")
    with pytest.raises(SymformError, match="stern") as exc:
        simulate_spec(FleetSpec.from_toml(spec_file), seed=0, duration=1.0)
    _one_line(exc)


def test_a_6dof_plant_lacking_states_is_refused():
    import symform
    from symform.sim import VehiclePlant

    with pytest.raises(SimulationError, match="6DOF") as exc:
        VehiclePlant(symform.vehicle("paper-remus-3dof"), six_dof=True)
    _one_line(exc)


def test_a_6dof_plant_is_refused_by_the_planar_guidance():
    import symform
    from symform.sim import VehiclePlant

    with pytest.raises(SimulationError, match="6DOF") as exc:
        VehiclePlant(symform.vehicle("remus100"))
    _one_line(exc)


# ------------------------------------------------------------ structured simulation
@pytest.mark.parametrize("kwargs, match", [
    ({"rate": 0}, "must be > 0"),
    ({"rate": -1.0}, "must be > 0"),
    ({"rate": 1.0, "packet_loss": 1.0}, r"\[0, 1\)"),
    ({"rate": 1.0, "packet_loss": -0.1}, r"\[0, 1\)"),
    ({"rate": 1.0, "delay": -1.0}, "delay"),
    ({"delay": 1.0}, "--comm-rate"),
    ({"packet_loss": 0.2}, "--comm-rate"),
])
def test_bad_broadcast_links_are_refused(kwargs, match):
    from symform.sim.broadcast import BroadcastLink

    with pytest.raises(SimulationError, match=match) as info:
        BroadcastLink(**kwargs)
    _one_line(info)


def test_a_rate_given_as_text_is_a_type_error_never_parsed():
    from symform.errors import InputTypeError
    from symform.sim.broadcast import BroadcastLink

    with pytest.raises(InputTypeError, match="communication rate") as info:
        BroadcastLink(rate="10")
    _one_line(info)


def test_a_delay_longer_than_the_run_is_refused_before_the_design():
    from symform.sim.broadcast import BroadcastLink
    from symform.sim.structured import simulate_spec_structured

    start = time.perf_counter()
    with pytest.raises(SimulationError, match="not shorter than the run") as info:
        simulate_spec_structured(FleetSpec(followers=10**5), duration=10.0,
                                 link=BroadcastLink(rate=1.0, delay=10.0))
    _one_line(info)
    assert time.perf_counter() - start < 1.0


@pytest.mark.parametrize("argv, match", [
    (["--comm-rate", "0"], "must be > 0"),
    (["--comm-rate", "1", "--packet-loss", "1"], r"\[0, 1\)"),
    (["--comm-rate", "1", "--comm-delay", "700"], "not shorter than the run"),
    (["--workers", "1", "--plot", "fig"], "--plot needs the stacked"),
    (["--workers", "1", "--method", "rk4"], "RK45"),
])
def test_structured_cli_errors_exit_2(argv, match, capsys):
    from symform import cli

    assert cli.main(["simulate", "--followers", "2", "--duration", "20", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ")
    assert pytest.importorskip("re").search(match, err[0])


def test_unreachable_scheduler_of_simulate_is_one_line_within_seconds(capsys):
    from symform import cli

    start = time.perf_counter()
    assert cli.main(["simulate", "--followers", "2", "--duration", "5",
                     "--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert time.perf_counter() - start < 15
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot reach the Dask scheduler" in err[0]


def test_simulate_workers_are_capped_with_a_note(monkeypatch, capsys):
    import symform.sim.structured as structured
    from symform import cli

    seen = []

    def refuse(tasks, lead, chain, scheduler, workers, windows=1, bar=None):
        seen.append(workers)
        raise SimulationError("no cluster in this test")

    monkeypatch.setattr(structured, "_run_dask", refuse)
    assert cli.main(["simulate", "--followers", "2", "--duration", "5",
                     "--workers", "1000"]) == 2
    assert seen == [cpu_count()]
    err = capsys.readouterr().err
    assert "note: --workers 1000 capped" in err and "no cluster in this test" in err


@pytest.mark.slow
def test_a_killed_worker_reruns_its_chunk(tmp_path):
    """A worker process that dies mid-chunk: Dask re-runs the chunk, nothing is lost."""
    from dask.distributed import Client, LocalCluster

    from symform.sim.structured import simulate_spec_structured
    from symform.sim.sweep import LOCAL_CLUSTER_OPTIONS

    spec = FleetSpec(followers=4)
    here = simulate_spec_structured(spec, seed=0, duration=20.0, chunk_size=2)
    cluster = LocalCluster(n_workers=2, **LOCAL_CLUSTER_OPTIONS)
    client = Client(cluster)
    try:
        marker = tmp_path / "killed"

        def kill_once(marker=str(marker)):
            import symform.sim.structured as s

            original = s.run_chunk

            def dying(task, upstream=None, carry=None):
                if task.index == 1 and not os.path.exists(marker):
                    open(marker, "w").close()
                    os._exit(1)
                return original(task, upstream, carry)

            s.run_chunk = dying

        client.run(kill_once)
        there = simulate_spec_structured(spec, seed=0, duration=20.0, chunk_size=2,
                                         scheduler=cluster.scheduler_address)
    finally:
        client.close()
        cluster.close()
    assert marker.exists()
    assert math.isclose(there.peak_formation_error, here.peak_formation_error, abs_tol=1e-12)
    assert list(there.final_formation_error) == list(here.final_formation_error)


# ------------------------------------------------------------------ save and load
def _small_result():
    from tests.sim.test_result_io import synthetic_result

    return synthetic_result()


@pytest.mark.parametrize("name, match", [
    ("run.txt", "must end in .npz or .csv"),
    ("run", "must end in .npz or .csv"),
    ("missing-dir/run.npz", "does not exist"),
])
def test_save_refuses_a_bad_path(tmp_path, name, match):
    with pytest.raises(SpecError, match=match) as exc:
        _small_result().save(tmp_path / name)
    _one_line(exc)


def test_save_refuses_a_non_path():
    from symform.errors import InputTypeError

    with pytest.raises(InputTypeError, match="must be a path, got int") as exc:
        _small_result().save(3)
    _one_line(exc)


@pytest.mark.parametrize("name, content, match", [
    ("missing.npz", None, "no such file"),
    ("bad.npz", b"not a zip", "not a readable .npz"),
    ("bad.csv", b"t,u_0\n1,2\n", "not a CSV written by SimulationResult.save"),
    ("bad2.csv", b'# symform-simulation {"format": "symform-simulation/1"}\nt,u_0\n1,x\n',
     "the CSV is damaged"),
    ("short.csv", b'# symform-simulation {"format": "symform-simulation/1", "n_vehicles": 1, '
     b'"state_names": ["u"], "input_names": []}\nt\n1\n', "column or setting 'u_0' is missing"),
    ("bad.txt", None, "must end in .npz or .csv"),
])
def test_load_refuses_a_file_it_did_not_write(tmp_path, name, content, match):
    from symform.sim.result import SimulationResult

    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(SpecError, match=match) as exc:
        SimulationResult.load(path)
    _one_line(exc)


def test_from_dict_of_a_summary_says_how_to_save_the_series():
    from symform.sim.result import SimulationResult

    with pytest.raises(SpecError, match=r"no 'series' .* to_dict\(series=True\)") as exc:
        SimulationResult.from_dict(_small_result().to_dict())
    _one_line(exc)
