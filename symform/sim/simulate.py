"""Nonlinear fleet simulation of the hybrid leader-follower algorithm (paper Section IV).

``simulate`` takes explicit models, gains and initial conditions; ``simulate_spec``
builds them from a :class:`symform.fleet.spec.FleetSpec` (vehicle, trim speed,
decentralized LQR design, desired distance, path spacing) and a seed, as the
paper's Figs 2 and 3 do: the default reproduces the paper's setup.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from symform._checks import describe
from symform._progress import progress as progress_bar
from symform.errors import SimulationError
from symform.limits import check_count, check_memory
from symform.sim.dopri5 import integrate_dopri5
from symform.sim.guidance import HybridGuidance
from symform.sim.initial import InitialEnvelope, sample_initial_state
from symform.sim.integrate import METHODS
from symform.sim.ivp import integrate_casadi, integrate_scipy
from symform.sim.result import SimulationResult, rounded
from symform.sim.rk4 import integrate_rk4, integrate_rk4_casadi
from symform.sim.trajectory import MAX_CHUNK, Trajectory, output_grid

__all__ = ["simulate", "simulate_spec", "guidance_for_spec", "check_seed", "check_times",
           "check_tolerances", "check_budget", "check_initial_state", "AUTO_ADAPTIVE_FROM",
           "MAX_STEPS", "MAX_INITIAL_STATE"]

#: From this many vehicles on, ``method="auto"`` integrates adaptively with
#: ``solve_ivp`` RK45 on the stacked closed loop (``scipy``), which needs several times
#: fewer RHS evaluations than RK4 at dt = 0.05 s for the same accuracy; below it CasADi
#: RK4 (``rk4``) is fastest and keeps ``--dt`` as the step. The compiled ``dopri5`` is
#: not the default: it wins only for mid-sized fleets, by little, and needs a C
#: compiler. Timings: ``benchmarks/RESULTS.md`` (``benchmarks/bench_sim_fleet.py``).
AUTO_ADAPTIVE_FROM = 10


#: Most integration steps (``duration / dt``) or output samples one simulation may take:
#: ~15 min of RK4 for the paper's 3 vehicles. Longer runs: a larger ``dt``, or split them.
MAX_STEPS = 100_000_000
#: Largest initial state magnitude (m, rad, m/s) accepted: far below the divergence
#: threshold :data:`~symform.sim.integrate.OVERFLOW`, where float64 still resolves the
#: formation errors to ~1e-10 m.
MAX_INITIAL_STATE = 1e6


def check_seed(seed: Any) -> int:
    """``seed`` as a non-negative int (NumPy integers accepted), else :class:`SimulationError`."""
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, numbers.Integral):
        raise SimulationError(
            f"seed must be a non-negative integer, got {describe(seed)} "
            f"({type(seed).__name__}); pass e.g. --seed 3"
        )
    if seed < 0:
        raise SimulationError(f"seed must be a non-negative integer, got {seed}; pass e.g. 0")
    return int(seed)


def _positive(name: str, value: Any, option: str, unit: str = " of seconds") -> float:
    """A positive finite real (strings are refused, never parsed)."""
    if isinstance(value, (bool, np.bool_, str, bytes)) or not isinstance(value, numbers.Real):
        raise SimulationError(f"{name} must be a number, got {describe(value)}; set {option}")
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise SimulationError(
            f"{name} must be a positive finite number{unit}, got {value:g}; "
            f"set {option} to a value > 0"
        )
    return value


def check_tolerances(rtol: Any, atol: Any) -> tuple[float, float]:
    """``rtol`` in (0, 1) and ``atol`` > 0, both finite; else :class:`SimulationError`."""
    rtol = _positive("relative tolerance rtol", rtol, "--rtol", unit="")
    if rtol >= 1.0:
        raise SimulationError(f"relative tolerance rtol must lie in (0, 1), got {rtol:g}; "
                              "set --rtol to e.g. 1e-6")
    atol = _positive("absolute tolerance atol", atol, "--atol", unit="")
    return rtol, atol


def check_times(duration: Any, dt: Any, comm_loss_at: Any = None,
                record_dt: Any = None) -> tuple[float, float, float | None, float]:
    """Validate the time options; returns ``(duration, dt, comm_loss_at, record_dt)``.

    ``duration`` and ``dt`` must be positive and finite with ``dt <= duration`` and at
    most :data:`MAX_STEPS` steps ``duration / dt``; ``comm_loss_at`` must lie in
    ``[0, duration]``; ``record_dt`` (default ``dt``) is positive and at least ``dt``.
    """
    duration = _positive("duration", duration, "--duration")
    dt = _positive("time step dt", dt, "--dt")
    if dt > duration:
        raise SimulationError(
            f"time step dt = {dt:g} s exceeds the duration {duration:g} s; use a smaller --dt"
        )
    check_count(duration / dt, MAX_STEPS, f"the number of integration steps duration / dt = "
                f"{duration:g} s / {dt:g} s", hint="use a larger --dt or a shorter --duration")
    if comm_loss_at is not None:
        if (isinstance(comm_loss_at, (bool, np.bool_, str, bytes))
                or not isinstance(comm_loss_at, numbers.Real)):
            raise SimulationError(
                f"communication-loss time must be a number, got {describe(comm_loss_at)}"
            )
        comm_loss_at = float(comm_loss_at)
        if not (0.0 <= comm_loss_at <= duration):
            raise SimulationError(
                f"communication-loss time {comm_loss_at:g} s must lie within the run "
                f"[0, {duration:g}] s; set --comm-loss-at to a time within the run"
            )
    record_dt = dt if record_dt is None else _positive("record interval", record_dt,
                                                       "record_dt")
    return duration, dt, comm_loss_at, max(record_dt, dt)


def check_budget(duration: float, dt: float, record_dt: float, method: str, nx: int, nu: int,
                 n_vehicles: int) -> None:
    """Refuse, before any allocation, a run whose samples or work arrays exceed the budget.

    The estimate counts the stored trajectory (``samples x nx x N``), the inputs and
    errors derived from it, the integrator's copy of its output (the adaptive methods)
    and one RK4 call's work array, 8 bytes each.

    Raises
    ------
    symform.errors.ResourceLimitError
        Too many output samples or too much memory (see :mod:`symform.limits`).
    """
    samples = math.floor(duration / record_dt) + 2
    check_count(samples, MAX_STEPS, "the number of recorded samples",
                hint="use a shorter --duration")
    per_sample = n_vehicles * (2 * nx + nu + 8)  # X and its transpose, U, path errors
    if method not in ("rk4", "rk4-numpy"):
        per_sample += 2 * n_vehicles * nx  # solve_ivp / CVODES output and its reshape
    work = 0
    if method == "rk4":
        every = min(max(1, round(record_dt / dt)), MAX_CHUNK)
        work = 2 * every * nx * n_vehicles
    check_memory(8.0 * (samples * per_sample + work),
                 f"simulating {n_vehicles} vehicles for {duration:g} s ({samples:,} samples)",
                 hint="use a shorter --duration or fewer followers")


def check_initial_state(X0: np.ndarray) -> None:
    """Refuse non-finite or absurdly large initial states (:data:`MAX_INITIAL_STATE`)."""
    if not np.isfinite(X0).all():
        raise SimulationError("initial state contains non-finite values; give finite numbers")
    biggest = float(np.abs(X0).max()) if X0.size else 0.0
    if biggest > MAX_INITIAL_STATE:
        raise SimulationError(
            f"initial state reaches {biggest:.3g} in magnitude, above {MAX_INITIAL_STATE:g} "
            "(m, rad, m/s); use a smaller desired_distance, path_spacing or initial offset"
        )


def simulate(
    guidance: HybridGuidance,
    initial_state: np.ndarray,
    *,
    duration: float = 600.0,
    dt: float = 0.05,
    comm_loss_at: float | None = None,
    method: str = "auto",
    rtol: float = 1e-6,
    atol: float = 1e-8,
    record_dt: float | None = 0.5,
    tolerance: float = 0.1,
    seed: int | None = None,
    progress: bool = False,
    design_info: dict[str, Any] | None = None,
) -> SimulationResult:
    """Simulate the nonlinear fleet under the hybrid leader-follower guidance.

    Parameters
    ----------
    guidance : HybridGuidance
        Plant, trim, gains (Eq 28 ff.), paths and guidance saturation.
    initial_state : numpy.ndarray
        ``(nx, N)`` stacked initial states (column 0 = leader).
    duration, dt : float
        Simulated time and RK4 step (s). ``dt`` is ignored by the adaptive methods.
    comm_loss_at : float, optional
        Time (s) from which the followers lose the leader's broadcast.
    method : {"auto", "rk4", "rk4-numpy", "dopri5", "cvodes", "scipy"}
        Fixed-step RK4 as one CasADi function stepping many steps per call (``rk4``),
        the same RK4 over stacked NumPy arrays (``rk4-numpy``), adaptive
        Dormand-Prince 5(4) with the fleet's step compiled to C (``dopri5``), CasADi
        CVODES, or ``scipy.integrate.solve_ivp`` RK45 on the stacked NumPy RHS; the
        adaptive ones use ``rtol``/``atol`` and ignore ``dt``. ``auto`` (default)
        takes ``rk4`` below :data:`AUTO_ADAPTIVE_FROM` vehicles and ``scipy`` from
        there on, the fastest at equal accuracy by the benchmark (``dopri5`` for a
        6DOF fleet: its costlier right-hand side favours the compiled step, 7x faster
        than ``scipy`` for 1,000 REMUS 100, ``benchmarks/bench_sim_6dof.py``).
    record_dt : float
        Output interval (s), rounded to whole steps for RK4.
    tolerance : float
        Convergence threshold on the cross-track and formation errors (m).
    progress : bool
        Show a progress bar (rich, on stderr; every method but ``cvodes``).

    Returns
    -------
    SimulationResult
        A run whose state overflows is reported as diverged (``diverged_at``), never
        as converged.

    Raises
    ------
    SimulationError
        Out-of-range options (see :func:`check_times`, :func:`check_tolerances`),
        a wrong-shaped, non-finite or absurdly large initial state
        (:data:`MAX_INITIAL_STATE`).
    symform.errors.ResourceLimitError
        More than :data:`MAX_STEPS` steps or samples, or more memory than the budget
        (:func:`check_budget`), refused before anything is allocated.

    Notes
    -----
    Ctrl-C stops the integration: the progress bar is closed and the
    ``KeyboardInterrupt`` propagates.
    """
    duration, dt, comm_loss_at, record_dt = check_times(duration, dt, comm_loss_at, record_dt)
    rtol, atol = check_tolerances(rtol, atol)
    tolerance = _positive("convergence tolerance", tolerance, "tolerance", unit=" of metres")
    if not isinstance(method, str):
        raise SimulationError(f"integration method must be a string, got {describe(method)}")
    if method == "auto":
        large = getattr(guidance, "large_fleet_method", "scipy")
        method = "rk4" if guidance.n_vehicles < AUTO_ADAPTIVE_FROM else large
    if method not in METHODS:
        raise SimulationError(f"unknown integration method {method!r}; use one of {METHODS}")
    try:
        X0 = np.asarray(initial_state, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise SimulationError("initial state must be an array of real numbers") from None
    p = guidance.plant
    if X0.shape != (p.nx, guidance.n_vehicles):
        raise SimulationError(
            f"initial state has shape {X0.shape}; expected ({p.nx}, {guidance.n_vehicles}) "
            "(states x vehicles)"
        )
    check_initial_state(X0)
    check_budget(duration, dt, record_dt, method, p.nx, p.nu, guidance.n_vehicles)

    with progress_bar(progress, total=duration, description="simulating") as bar:
        advance = bar.update if progress else None
        if method == "rk4":
            traj = integrate_rk4_casadi(guidance.casadi_closed_loop_cached, X0, duration, dt,
                                        record_dt, comm_loss_at, progress=advance,
                                        cache=guidance.rk4_chunk_cache)
        elif method == "rk4-numpy":
            traj = integrate_rk4(guidance.closed_loop, X0, duration, dt, record_dt,
                                 comm_loss_at, progress=advance)
        elif method == "dopri5":
            step = guidance.compiled_dopri5
            grid = output_grid(duration, record_dt)
            if step is None:  # no C compiler: the same Dormand-Prince pair in SciPy
                traj = integrate_scipy(guidance.closed_loop, X0, grid, comm_loss_at, rtol, atol,
                                       progress=advance)
            else:
                traj = integrate_dopri5(step, X0, grid, comm_loss_at, rtol, atol,
                                        progress=advance)
        elif method == "cvodes":
            traj = integrate_casadi(guidance.casadi_closed_loop(), X0,
                                    output_grid(duration, record_dt), comm_loss_at, rtol, atol)
        else:
            traj = integrate_scipy(guidance.closed_loop, X0, output_grid(duration, record_dt),
                                   comm_loss_at, rtol, atol, progress=advance)
    return _result(guidance, traj, duration, dt, comm_loss_at, tolerance, seed, design_info)


def _result(guidance, traj: Trajectory, duration, dt, comm_loss_at, tolerance, seed,
            design_info) -> SimulationResult:
    if hasattr(guidance, "path_errors_3d"):
        from symform.sim.result3d import result_3d

        return result_3d(guidance, traj, duration, dt, comm_loss_at, tolerance, seed,
                         design_info)
    p = guidance.plant
    # The whole trajectory at once: states as (nx, T, N), vehicles on the last axis.
    XT = np.transpose(traj.X, (1, 0, 2))
    if comm_loss_at is None:
        comm = 1.0
    else:
        comm = (traj.t < comm_loss_at).astype(float)[:, None]
    with np.errstate(all="ignore"):
        along, cross, theta = guidance.path_errors(XT)
        form = guidance.formation_error(along)
        U = np.transpose(p.saturate(np.asarray(guidance.control(XT, comm)).reshape(p.nu, -1))
                         .reshape((p.nu,) + cross.shape), (1, 0, 2))
    cross, theta, form = (np.array(a, dtype=float) for a in (cross, theta, form))
    if not (np.isfinite(cross[0]).all() and np.isfinite(form[0]).all()):
        raise SimulationError("the initial path or formation errors are not finite numbers; "
                              "use a smaller desired_distance, path_spacing or initial offset")
    info = guidance.info()
    return SimulationResult(
        t=traj.t, X=traj.X, U=U, state_names=list(p.states), input_names=list(p.inputs),
        cross_track_error=cross, heading_error=theta, formation_error=form[:, 1:],
        path_offset=guidance.path_offset, path_heading=guidance.path_heading,
        tolerance=float(tolerance), duration=float(duration), dt=float(dt),
        method=traj.method, seed=seed, comm_loss_at=comm_loss_at,
        diverged_at=traj.diverged_at, guidance=info, design=design_info or {},
    )


def guidance_for_spec(spec, *, saturate: bool = True, approach_angle_deg: float = 30.0,
                      speed_margin: float = 0.3) -> tuple[HybridGuidance, dict[str, Any]]:
    """Plant, trim, decentralized LQR design and guidance from a fleet spec.

    The plant is the spec's vehicle as a :class:`~symform.numeric.NumericModel`. The
    gains are the design's output feedback ``K_i`` (Eq 15-16) times the output matrix
    ``C_i`` (so ``measure_distance = false`` drops the ``e_x`` column), acting on the
    blocks' named states. The leader-speed feedforward is on only when the spec asks
    for it (``leader_speed_feedforward``, default off): the simulated law is then the
    designed one in both cases.
    """
    from symform.sim.plant import VehiclePlant, is_planar

    if spec.is_6dof:  # the 3D path guidance of a fleet of 6DOF vehicles
        from symform.sim.guidance3d import guidance_for_spec_3d

        return guidance_for_spec_3d(spec, saturate=saturate,
                                    approach_angle_deg=approach_angle_deg,
                                    speed_margin=speed_margin)
    model = spec.vehicle_model
    if not is_planar(model.states):
        raise SimulationError(
            f"vehicle {spec.model!r} is a 6DOF model (states {list(model.states)}); the planar "
            "guidance simulates 3DOF horizontal-plane vehicles (states u v r psi x y), such "
            "as 'paper-remus-3dof' or 'remus100-3dof'"
        )
    plant = VehiclePlant(model)
    vehicles = _planar_vehicles(spec, plant) if getattr(spec, "heterogeneous", False) else None
    design = spec.design()
    fleet = design.fleet
    leader = fleet.leader
    K0 = np.asarray(design.leader_gain, dtype=float) @ np.asarray(leader.C, dtype=float)
    gains, names = [], None
    for block, K in zip(fleet.followers, design.follower_gains):
        gains.append(np.asarray(K, dtype=float) @ np.asarray(block.C, dtype=float))
        names = tuple(block.states) + tuple(block.error_names)
    guidance = HybridGuidance.build(
        plant, float(spec.speed), K0, gains,
        desired_distance=float(spec.desired_distance), path_spacing=float(spec.path_spacing),
        topology=str(spec.topology), saturate=saturate,
        approach_angle_deg=approach_angle_deg, speed_margin=speed_margin,
        leader_states=tuple(leader.states), follower_states=names,
        leader_speed_feedforward=bool(getattr(spec, "leader_speed_feedforward", False)),
        vehicles=vehicles,
    )
    return guidance, _design_info(design)


def _planar_vehicles(spec, leader_plant) -> list:
    """``(plant, trim speed)`` of every vehicle of a heterogeneous planar spec (leader
    first; one plant per distinct model)."""
    from symform.sim.guidance3d import _models_of
    from symform.sim.plant import VehiclePlant, is_planar

    models = _models_of(spec)  # leader first, loaded once per name
    plants = {id(models[0]): leader_plant}
    out = [(leader_plant, float(spec.speed))]
    for k, entry in enumerate(spec.follower_specs):
        for _ in range(int(entry["count"])):
            model = models[len(out)]
            if id(model) not in plants:
                if not is_planar(model.states):
                    raise SimulationError(
                        f"[[followers]] entry {k + 1}: {entry.get('model', spec.model)!r} is "
                        f"not a planar model (states {list(model.states)}); a planar fleet "
                        "needs 3DOF followers such as 'paper-remus-3dof' or 'remus100-3dof'")
                plants[id(model)] = VehiclePlant(model)
            out.append((plants[id(model)], float(entry.get("speed", spec.speed))))
    return out


def _design_info(design) -> dict[str, Any]:
    worst = float(np.max(np.asarray(design.eigenvalues()).real))
    return {"fleet_max_real_eigenvalue": rounded(worst), "stable": bool(worst < 0)}


def simulate_spec(
    spec,
    seed: int = 0,
    duration: float = 600.0,
    comm_loss_at: float | None = None,
    dt: float = 0.05,
    progress: bool = False,
    *,
    envelope: InitialEnvelope | None = None,
    saturate: bool = True,
    method: str = "auto",
    rtol: float = 1e-6,
    atol: float = 1e-8,
    record_dt: float | None = 0.5,
    tolerance: float = 0.1,
    initial_state: np.ndarray | None = None,
) -> SimulationResult:
    """Simulate the fleet of ``spec`` from a random initial condition (paper Figs 2, 3).

    Parameters
    ----------
    spec : symform.fleet.spec.FleetSpec
        Vehicle, trim speed, followers, design (Q, R or explicit gains), desired
        distance (default 10 m) and path spacing (default 40 m).
    seed : int
        Seed of the initial condition drawn inside ``envelope``
        (:class:`~symform.sim.initial.InitialEnvelope`: +-20 m cross- and
        along-track, +-60 deg heading).
    duration, dt, comm_loss_at, progress
        As :func:`simulate`.
    saturate : bool
        Guidance saturation on (default) or the raw linear law.
    method, rtol, atol
        Integrator and the adaptive methods' tolerances, as :func:`simulate`.

    Returns
    -------
    SimulationResult
        ``to_dict()`` has ``final_formation_error``, ``final_cross_track_error``,
        ``max_abs_formation_error_last_60s``, ``converged``, ``diverged``, ...

    Raises
    ------
    SimulationError, symform.errors.ResourceLimitError
        As :func:`simulate`; the time options, tolerances and seed are checked before
        the design is built.
    """
    seed = check_seed(seed)
    check_times(duration, dt, comm_loss_at, record_dt)
    check_tolerances(rtol, atol)
    guidance, info = guidance_for_spec(spec, saturate=saturate)
    if initial_state is None:
        initial_state = sample_initial_state(guidance, envelope or InitialEnvelope(), seed)
    return simulate(guidance, initial_state, duration=duration, dt=dt, comm_loss_at=comm_loss_at,
                    method=method, rtol=rtol, atol=atol, record_dt=record_dt,
                    tolerance=tolerance, seed=seed, progress=progress, design_info=info)
