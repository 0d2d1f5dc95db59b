"""Batch evaluation of a :class:`~symform.numeric.NumericModel` at N points.

On the compiled code (:mod:`symform.numeric.native`) the library's own loop over the
points (:mod:`symform.numeric.strided`) reads the rows where they lie and writes the
results in place; on the virtual machine ``Function.map`` is evaluated through
``Function.buffer`` straight into numpy arrays. Trim grids are warm-started point by
point.
"""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from symform._checks import as_real, describe
from symform.errors import GimbalLockError, InputTypeError, ModelError, SpecError, TrimError
from symform.limits import cpu_count
from symform.numeric.linear import BatchLinearization
from symform.numeric.native import NATIVE_THRESHOLD
from symform.numeric.points import real_array, stack
from symform.numeric.strided import BLOCK, StridedDriver
from symform.numeric.trim import Trim, TrimBatch, check_gimbal_lock, row_marker

if TYPE_CHECKING:
    from symform.numeric.model import NumericModel

__all__ = ["DEFAULT_MAP_MODE", "mapped", "linearize_batch", "evaluate_batch", "trim_batch",
           "TRIM_KEYS"]

#: Parallelisation used by the batch methods: ``"auto"`` runs a compiled batch of at
#: least :data:`THREADED_FROM` points on up to :func:`symform.limits.cpu_count` threads
#: (same numbers as serial, bit for bit) and everything else serially (the
#: serial/thread comparison is in benchmarks/RESULTS.md).
DEFAULT_MAP_MODE = "auto"
#: Points from which mode ``"auto"`` uses threads (below, waking a thread costs about
#: as much as it saves).
THREADED_FROM = 5000
MAP_MODES = ("auto", "serial", "thread")


def _map_mode(mode: str | None) -> str:
    mode = mode or DEFAULT_MAP_MODE
    if mode not in MAP_MODES:
        raise SpecError(f"map mode must be 'auto', 'serial' or 'thread', got {mode!r}")
    return mode


def _threads(mode: str, n: int) -> int:
    """Threads for a compiled batch of ``n`` points in ``mode`` (validated)."""
    if mode == "serial" or (mode == "auto" and n < THREADED_FROM):
        return 1
    return cpu_count()
#: Trim arguments a grid point may give besides state and input names.
TRIM_KEYS = ("speed", "yaw_rate", "dive_angle")


def _backend(model: NumericModel, name: str, n: int, backend: str | None) -> ca.Function:
    backend = backend or "auto"
    if backend not in ("auto", "native", "vm"):
        raise SpecError(f"backend must be 'auto', 'native' or 'vm', got {backend!r}")
    if backend == "vm":
        return getattr(model, name)
    native = model._native
    if (backend == "native" or n >= NATIVE_THRESHOLD or native.attempted(name)
            or native.available(name)):
        fun = model.native(name)
        if fun is not None:
            return fun
    return getattr(model, name)


def mapped(model: NumericModel, name: str, n: int, mode: str | None = None,
           backend: str | None = None) -> ca.Function:
    """``Function.map`` of ``rhs``/``jacobian`` over ``n`` points (cached on the model)."""
    mode = _map_mode(mode)
    if mode == "auto":
        mode = "serial"
    base = _backend(model, name, n, backend)
    key = (name, n, mode, id(base))
    maps = model._maps
    if key not in maps:
        if mode == "thread":
            maps[key] = base.map(n, "thread", os.cpu_count() or 1)
        else:
            maps[key] = base.map(n, "serial")
    return maps[key]


def _evaluate(fun: ca.Function, X: np.ndarray, U: np.ndarray, results: list[np.ndarray],
              blocks: Sequence[slice]) -> None:
    """Run ``fun`` on each block of rows through one zero-copy buffer (built once)."""
    buf, run = fun.buffer()
    for block in blocks:
        buf.set_arg(0, memoryview(X[block].reshape(-1)))
        buf.set_arg(1, memoryview(U[block].reshape(-1)))
        for k, out in enumerate(results):
            buf.set_res(k, memoryview(out[block].reshape(-1)))
        run()


def _rows(arr: np.ndarray) -> np.ndarray:
    """``arr`` if its rows are contiguous float64 (any row stride), else a C-order copy."""
    if arr.dtype == np.float64 and (arr.shape[1] <= 1 or arr.strides[1] == 8) and (
        arr.strides[0] % 8 == 0
    ):
        return arr
    return np.ascontiguousarray(arr, dtype=float)


def _driver(model: NumericModel, name: str, n: int, backend: str | None
            ) -> StridedDriver | None:
    """The compiled strided loop of ``name`` if this batch runs on the compiled code."""
    base = _backend(model, name, n, backend)
    lib = model._native.loaded(name)
    if lib is not None and base is lib[name]:
        return lib.get(f"{name}_strided")
    return None


def map_call(model: NumericModel, name: str, X: np.ndarray, U: np.ndarray, mode: str | None,
             backend: str | None, outputs: Sequence[tuple[int, int]],
             ) -> tuple[list[np.ndarray], int | None]:
    """Evaluate ``name`` at the rows of ``X``, ``U``; one (N, rows, cols) array per output.

    Each output (rows, N * cols) column-major is an (N, cols, rows) C-order array,
    returned transposed as (N, rows, cols) views. With the native library loaded, the
    compiled ``<name>_strided`` loop (:mod:`symform.numeric.strided`) reads the rows
    where they lie and also finds the first point with a non-finite output (returned
    as the second item, N if none); mode ``"thread"`` splits the batch over
    :func:`symform.limits.cpu_count` threads. Otherwise ``Function.map`` runs on
    contiguous copies (``X`` (N, nx) in C order is exactly the column-major (nx, N)
    matrix that the map expects) and the second item is ``None`` (not checked).
    """
    n = X.shape[0]
    mode = _map_mode(mode)
    results = [np.empty((n, cols, rows)) for rows, cols in outputs]
    driver = _driver(model, name, n, backend)
    if driver is not None:
        first = driver(_rows(X), _rows(U), results, threads=_threads(mode, n))
        return [r.transpose(0, 2, 1) for r in results], first
    # the virtual machine: a compiled library always carries the strided loop
    X = np.ascontiguousarray(X, dtype=float)
    U = np.ascontiguousarray(U, dtype=float)
    if n:
        _evaluate(mapped(model, name, n, mode, backend), X, U, results, [slice(0, n)])
    return [r.transpose(0, 2, 1) for r in results], None


def linearize_batch(model: NumericModel, trims: Any, *, mode: str | None = None,
                    backend: str | None = None) -> BatchLinearization:
    """See :meth:`symform.numeric.NumericModel.linearize_batch`."""
    mode = _map_mode(mode)
    nx, nu = model.nx, model.nu
    piped = _pipelined_trims(model, trims, mode, backend)
    if piped is not None:
        X, U, (A, B), first = piped
        trim_list = list(trims)
        check_gimbal_lock(model.states, X, what="batch")
    else:
        X, U, trim_list = batch_points(model, trims)
        check_gimbal_lock(model.states, X, what="batch")
        if X.shape[0] == 0:
            A, B, first = np.zeros((0, nx, nx)), np.zeros((0, nx, nu)), 0
        else:
            (A, B), first = map_call(model, "jacobian", X, U, mode, backend,
                                     [(nx, nx), (nx, nu)])
    if X.shape[0]:
        if first is None:
            first = _first_nonfinite(A, B)
        if first < X.shape[0]:
            raise ModelError(
                f"linearization of {model.name!r} is not finite at index {first} of the "
                "batch (singular model expression); remove or move that point"
            )
    return BatchLinearization(
        A=A, B=B, X=X, U=U, states=list(model.states), inputs=list(model.inputs),
        name=model.name, trims=trim_list,
    )


def _first_nonfinite(A: np.ndarray, B: np.ndarray) -> int:
    """Index of the first point whose A or B has a NaN/inf entry, ``len(A)`` if none."""
    # A, B are transposed views of C-order arrays: sum them in memory order (a strided
    # pass over the views is several times slower); only a non-finite sum is looked into.
    with np.errstate(over="ignore", invalid="ignore"):
        total = float(A.transpose(0, 2, 1).sum() + B.transpose(0, 2, 1).sum())
    if math.isfinite(total):
        return A.shape[0]
    bad = np.flatnonzero(~(np.isfinite(A).all(axis=(1, 2)) & np.isfinite(B).all(axis=(1, 2))))
    return int(bad[0]) if bad.size else A.shape[0]  # a finite sum that overflowed


def evaluate_batch(model: NumericModel, X: Any, U: Any, *, mode: str | None = None,
                   backend: str | None = None) -> np.ndarray:
    """See :meth:`symform.numeric.NumericModel.evaluate_batch`."""
    X = stack(X, model.states, "state batch", model.name)
    U = stack(U, model.inputs, "input batch", model.name)
    if X.shape[0] != U.shape[0]:
        raise SpecError(f"state batch has {X.shape[0]} rows but input batch {U.shape[0]}")
    check_gimbal_lock(model.states, X, what="batch")
    if X.shape[0] == 0:
        return np.zeros((0, model.nx))
    (out,), _ = map_call(model, "rhs", X, U, mode, backend, [(model.nx, 1)])
    return out[:, :, 0]


def _pipelined_trims(model: NumericModel, trims: Any, mode: str, backend: str | None
                     ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray], int] | None:
    """``(X, U, [A, B], first non-finite)`` of a long list of Trims, or ``None``.

    With several threads, the compiled loop starts on the first block of rows while
    the rows of the next ones are still being joined (the joining needs the GIL, the
    loop does not). Each block is checked exactly as :func:`_stacked_trims` checks a
    whole list; a block that fails stops the loop and returns ``None``, so that the
    list goes the ordinary way (with its precise error). Results are bit for bit
    those of one serial pass.
    """
    n = len(trims) if isinstance(trims, list) else 0
    if n < 2 * BLOCK or _threads(mode, n) < 2:
        return None
    nx, nu = model.nx, model.nu
    if _stacked_rows(trims[:1], nx, nu) is None:  # not Trims: no compile, no threads
        return None
    driver = _driver(model, "jacobian", n, backend)
    if driver is None or not driver.threaded:
        return None
    XU = np.empty((n, nx + nu + 1))
    X, U = XU[:, :nx], XU[:, nx:-1]
    results = [np.empty((n, nx, nx)), np.empty((n, nu, nx))]
    job = driver.start(X, U, results, threads=_threads(mode, n), ready=0)
    try:  # the pool threads wake up while the first block is joined
        for k, lo in enumerate(range(0, n, BLOCK), start=1):
            rows = _stacked_rows(trims[lo:lo + BLOCK], nx, nu)
            if rows is None:
                return None  # the finally clause stops the threads first
            XU[lo:lo + BLOCK] = rows
            job.publish(k)
            if k == 1:
                job.let_in()
        first = job.finish()
    finally:
        job.abort()  # no-op after finish; stops the threads on any error
    return X, U, [r.transpose(0, 2, 1) for r in results], first


def _stacked_rows(trims: list, nx: int, nu: int) -> np.ndarray | None:
    """The checked ``[x, u, marker]`` rows of Trims as one (N, nx + nu + 1) array, or
    ``None`` (see :func:`_stacked_trims`)."""
    try:
        rows = [t._row for t in trims]
        XU = np.frombuffer(b"".join(rows), dtype=np.float64)
    except (AttributeError, TypeError, ValueError):
        return None
    width = nx + nu + 1
    if XU.size != len(rows) * width:
        return None
    XU = XU.reshape(len(rows), width)
    # The markers are NaN, so "finite everywhere else" is: exactly N non-finite values.
    if not (np.all(XU[:, -1].view(np.uint64) == row_marker(nx, nu))
            and np.count_nonzero(np.isfinite(XU)) == len(rows) * (width - 1)):
        return None
    return XU


def _stacked_trims(trims: list, nx: int, nu: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Checked finite ``(X, U)`` of Trims without per-item conversions, or ``None``.

    A :class:`Trim` holding float64 vectors keeps them as views of one private row
    ``[x, u, marker]`` (built in ``Trim.__post_init__``, the marker a NaN of its own
    bit pattern, :func:`~symform.numeric.trim.row_marker`); the rows are joined in one
    call and checked as a whole. The check is exact without looking at each row's
    length: every row ends with its marker, so if the joined data has the length of N
    rows of this model, the marker of ``(nx, nu)`` at every ``nx + nu + 1``-th place
    and finite numbers everywhere else, the N markers (the only non-finite values)
    sit exactly at the row ends: each row is one of this model's. Anything else
    (another model's Trims, NaN in a trim, other objects) returns ``None`` and goes the
    per-item way with its precise error. On 10,000 Trims the cost is one pass over
    the objects and memory traffic, not arithmetic.
    """
    XU = _stacked_rows(trims, nx, nu)
    return None if XU is None else (XU[:, :nx], XU[:, nx:-1])


def batch_points(model: NumericModel, trims: Any) -> tuple[np.ndarray, np.ndarray, list | None]:
    """``(X, U, trims or None)`` of the operating points given to ``linearize_batch``."""
    name, states, inputs = model.name, model.states, model.inputs
    if isinstance(trims, TrimBatch):
        failed = np.flatnonzero(~trims.converged)
        if failed.size:
            raise TrimError(
                f"cannot linearize a trim batch with failed trims (index {int(failed[0])}: "
                f"{trims.errors[int(failed[0])]}); drop those points"
            )
        X = stack(trims.X, states, "state batch", name)
        U = stack(trims.U, inputs, "input batch", name)
        return X, U, list(trims.trims)
    if trims is None or isinstance(trims, (str, bytes, Mapping)) or not isinstance(
        trims, Iterable
    ):
        raise InputTypeError(
            f"linearize_batch of {name!r} needs Trims, a TrimBatch or stacked (X, U) "
            f"arrays, got {describe(trims)}"
        )
    if isinstance(trims, tuple) and len(trims) == 2 and not isinstance(trims[0], Trim):
        X = stack(trims[0], states, "state batch", name)
        U = stack(trims[1], inputs, "input batch", name)
        if X.shape[0] != U.shape[0]:
            raise SpecError(
                f"state batch of {name!r} has {X.shape[0]} rows but the input batch "
                f"has {U.shape[0]}; give one input row per state row"
            )
        return X, U, None
    trims = list(trims)
    fast = _stacked_trims(trims, model.nx, model.nu) if trims else None
    if fast is not None:
        return fast[0], fast[1], trims
    for i, t in enumerate(trims):
        if not (hasattr(t, "x") and hasattr(t, "u")):
            raise InputTypeError(
                f"linearize_batch item {i} is a {type(t).__name__}, not a Trim; pass "
                "Trims or stacked (X, U) arrays"
            )
    X = [np.ravel(t.x) for t in trims] or np.zeros((0, model.nx))
    U = [np.ravel(t.u) for t in trims] or np.zeros((0, model.nu))
    X = stack(X, states, "state batch", name)
    U = stack(U, inputs, "input batch", name)
    return X, U, trims


def _number(key: str, value: Any, index: int) -> float:
    try:
        return as_real(value, f"trim grid point {index}: {key}")
    except InputTypeError:
        raise InputTypeError(
            f"trim grid point {index}: {key} must be a number, got {describe(value)}"
        ) from None


def grid_points(model: NumericModel, grid: Any) -> list[dict[str, Any]]:
    """The trim conditions of a grid (one dict per point, Cartesian product of a dict)."""
    allowed = set(TRIM_KEYS) | set(model.states) | set(model.inputs)
    if isinstance(grid, Mapping):
        keys = list(grid)
        values = []
        for k in keys:
            raw = grid[k]
            if k == "dive_angle" and (raw is None or (
                isinstance(raw, (list, tuple)) and any(r is None for r in raw)
            )):
                values.append([None] if raw is None else [
                    None if r is None else _number(k, r, i) for i, r in enumerate(raw)
                ])
                continue
            v = np.atleast_1d(real_array(raw, f"trim grid values of {k!r}", model.name))
            if v.ndim != 1:
                raise SpecError(f"trim grid values of {k!r} must be 1-D, got {v.shape}")
            values.append(v.tolist())
        points = [dict(zip(keys, combo)) for combo in itertools.product(*values)]
    else:
        points = []
        for i, point in enumerate(grid):
            if not isinstance(point, Mapping):
                raise SpecError(
                    f"trim grid point {i} must be a dict of trim arguments, got "
                    f"{type(point).__name__}"
                )
            points.append({
                k: None if (k == "dive_angle" and v is None) else _number(k, v, i)
                for k, v in point.items()
            })
    for i, point in enumerate(points):
        unknown = sorted(set(point) - allowed)
        if unknown:
            raise SpecError(
                f"trim grid point {i} has unknown keys {unknown}; use {list(TRIM_KEYS)} or "
                "state/input names"
            )
    return points


def trim_batch(model: NumericModel, grid: Any, *, on_error: str = "raise",
               warm_start: bool = True, tol: float = 1e-9) -> TrimBatch:
    """See :meth:`symform.numeric.NumericModel.trim_batch`."""
    if on_error not in ("raise", "record"):
        raise SpecError(f"on_error must be 'raise' or 'record', got {on_error!r}")
    points = grid_points(model, grid)
    trims: list[Trim | None] = []
    errors: list[str | None] = []
    previous: Trim | None = None
    for i, point in enumerate(points):
        try:
            trim = model.trim(guess=previous if warm_start else None, tol=tol, **point)
        except GimbalLockError as exc:  # bad input, not an infeasible trim: always raise
            raise GimbalLockError(f"trim_batch point {i} ({point}): {exc}") from exc
        except TrimError as exc:
            if on_error == "raise":
                raise TrimError(f"trim_batch point {i} ({point}): {exc}") from exc
            trims.append(None)
            errors.append(str(exc))
            continue
        trims.append(trim)
        errors.append(None)
        previous = trim
    n = len(points)
    X = np.full((n, model.nx), np.nan)
    U = np.full((n, model.nu), np.nan)
    res = np.full(n, np.nan)
    for i, t in enumerate(trims):
        if t is not None:
            X[i], U[i], res[i] = t.x, t.u, t.residual
    return TrimBatch(
        points=points, trims=trims, X=X, U=U,
        converged=np.array([t is not None for t in trims], dtype=bool),
        residual=res, errors=errors, states=list(model.states), inputs=list(model.inputs),
    )
