"""``NumericModel``: a symbolic model compiled to CasADi functions.

The right-hand side ``x_dot = f(x, u)`` (Eq 1 with Eq 3-4 for a 6DOF vehicle) is
translated once into a CasADi ``SX`` graph; ``A = df/dx`` and ``B = df/du`` come
from ``casadi.jacobian`` (automatic differentiation, exact to rounding). The
functions are cached on disk (:mod:`symform.numeric.cache`) and evaluated in
batches with ``Function.map``.
"""

from __future__ import annotations

import itertools
import math
import os
import threading
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from symform._checks import as_real, check_options, describe
from symform.errors import GimbalLockError, InputTypeError, ModelError, SpecError, TrimError
from symform.numeric.cache import (
    FunctionCache,
    cache_key,
    default_cache_dir,
    expression_fingerprint,
)
from symform.numeric.linear import BatchLinearization, LinearModel
from symform.numeric.translate import to_casadi
from symform.numeric.trim import (
    GIMBAL_LOCK_TOLERANCE,
    Trim,
    TrimBatch,
    TrimSolver,
    check_gimbal_lock,
)
from symform.symbolic._safe import as_expr

__all__ = [
    "NumericModel",
    "DEFAULT_MAP_MODE",
    "NATIVE_THRESHOLD",
    "NATIVE_HOT_CALLS",
    "NATIVE_CHUNK",
]

#: ``Function.map`` parallelisation used by the batch methods. "serial" measured faster
#: than "thread" for the REMUS 100 Jacobian on the 2-core benchmark machine
#: (benchmarks/bench_numeric_batch.py, benchmarks/results/numeric.md).
DEFAULT_MAP_MODE = "serial"
#: Batches of at least this many points use the C-compiled functions (compiled once per
#: model and cached; compiling costs about a second, evaluating saves microseconds a point).
NATIVE_THRESHOLD = 1000
#: After this many single :meth:`NumericModel.linearize` calls the model compiles (or
#: loads the cached) native Jacobian, like a JIT for hot loops.
NATIVE_HOT_CALLS = 200
#: Points per call of the compiled, serially mapped ``<name>_chunk`` function.
NATIVE_CHUNK = 500
_TRIM_KEYS = ("speed", "yaw_rate", "dive_angle")


class NumericModel:
    """A vehicle model with compiled right-hand side, Jacobians, trim and linearization.

    Parameters
    ----------
    symbolic_model : symform.symbolic.SymbolicModel
        ``x_dot = f(x, u; params)``; parameters are substituted before compiling.
    cache : bool or path-like
        ``True``: use the on-disk cache in ``$SYMFORM_CACHE_DIR`` or the user cache
        directory; ``False``: always build; a path: use that directory.
    native : bool
        Allow C compilation of ``rhs``/``jacobian`` for large batches and hot loops of
        single linearizations (see :mod:`symform.numeric.compiled`; the library is
        cached beside the functions, and results equal the virtual machine's).

    Attributes
    ----------
    rhs : casadi.Function
        ``(x, u) -> x_dot``.
    jacobian : casadi.Function
        ``(x, u) -> (A, B)`` with ``A = df/dx``, ``B = df/du`` by automatic differentiation.
    jac_x, jac_u : casadi.Function
        ``(x, u) -> A`` and ``(x, u) -> B`` separately.
    cache_status : str
        ``"disabled"``, ``"hit"``, ``"built"`` (miss) or ``"rebuilt (<why>)"``.
    symbolic : SymbolicModel
        The model compiled; built lazily after a :meth:`from_source` cache hit (what
        ``symform.vehicle(name)`` uses), see :attr:`symbolic_built`.
    """

    def __init__(
        self, symbolic_model, cache: bool | str | os.PathLike = True, *, native: bool = True
    ) -> None:
        from symform.symbolic import SymbolicModel

        if not isinstance(symbolic_model, SymbolicModel):
            raise ModelError(
                f"NumericModel needs a symform.symbolic.SymbolicModel, got "
                f"{type(symbolic_model).__name__}; build one or use symform.vehicle(name)"
            )
        sub = symbolic_model.substituted()
        key = cache_key(expression_fingerprint(sub.x, sub.u, list(sub.f)))
        states, inputs = list(symbolic_model.states), list(symbolic_model.inputs)
        bounds = {k: (float(lo), float(hi)) for k, (lo, hi) in symbolic_model.input_bounds.items()}
        self._check_bounds(symbolic_model.name, bounds)
        functions, status, path = _load_or_build(
            key, cache, states, inputs, lambda: _build(sub, symbolic_model.name)
        )
        self._setup(
            symbolic_model.name, states, inputs, bounds,
            symbolic_model.metadata.get("reference_speed"), key, functions, status, path,
            cache, native,
        )
        self._symbolic = symbolic_model

    @classmethod
    def from_source(
        cls,
        fingerprint: str,
        build,
        cache: bool | str | os.PathLike = True,
        *,
        native: bool = True,
        reopen=None,
    ) -> NumericModel:
        """A model whose cache entry is found by a fingerprint of its *source*.

        On a cache hit the compiled functions are loaded without building the SymPy
        model at all; :attr:`symbolic` is then built by ``build()`` on first access
        (and checked to compile to the cached functions; if not, the model is rebuilt
        from it). On a miss, or if the entry is corrupt or stale, ``build()`` runs now
        and the entry is (re)written. ``symform.vehicle(name)`` uses this with
        :func:`symform.vehicles.fingerprint.source_fingerprint`.

        Parameters
        ----------
        fingerprint : str
            Identifies everything ``build`` reads (files, code versions).
        build : callable () -> SymbolicModel
            Builds the symbolic model.
        cache : bool or path-like
            As for :class:`NumericModel`; ``False`` builds at once, without the cache.
        native : bool
            As for :class:`NumericModel`.
        reopen : callable () -> NumericModel, optional
            Picklable recipe used to rebuild the model after unpickling (default: the
            symbolic model is built and pickled).
        """
        if cache is False or cache is None:
            model = cls(build(), cache=False, native=native)
            model._reopen = reopen
            return model
        store = FunctionCache(default_cache_dir() if cache is True else Path(cache))
        manifest = store.load_source(fingerprint)
        functions = None
        if manifest is not None:
            functions = store.load(
                manifest["key"], _shapes(len(manifest["states"]), len(manifest["inputs"]))
            )
        if functions is None:
            model = cls(build(), cache=cache, native=native)
            store.store_source(fingerprint, model._manifest())
        else:
            model = cls.__new__(cls)
            bounds = {k: (float(lo), float(hi)) for k, (lo, hi) in manifest["input_bounds"].items()}
            model._setup(
                manifest["name"], list(manifest["states"]), list(manifest["inputs"]), bounds,
                manifest["reference_speed"], manifest["key"], functions, "hit",
                store.path(manifest["key"]), cache, native,
            )
            model._symbolic_source = (build, fingerprint, store)
        model._reopen = reopen
        return model

    @staticmethod
    def _check_bounds(name: str, bounds: Mapping[str, tuple[float, float]]) -> None:
        for k, (lo, hi) in bounds.items():
            if not lo <= hi:
                raise ModelError(
                    f"model {name!r}: input bound of {k!r} has lower {lo} > upper {hi}; "
                    "swap or correct them"
                )

    def _setup(
        self, name, states, inputs, bounds, reference_speed, key, functions, status, path,
        cache, native,
    ) -> None:
        self.name = name
        self.states = states
        self.inputs = inputs
        self.input_bounds = bounds
        self.nx, self.nu = len(states), len(inputs)
        self._reference_speed = reference_speed
        self._key = key
        self._cache_arg = cache
        self.cache_status, self.cache_path = status, path
        if cache is False or cache is None or status.startswith("disabled"):
            self._native_dir = None  # libraries go to a private per-process directory
        else:
            self._native_dir = default_cache_dir() if cache is True else Path(cache)
        self._symbolic = None
        self._symbolic_source = None
        self._symbolic_lock = threading.Lock()
        self._reopen = None
        self.rhs: ca.Function = functions["rhs"]
        self.jacobian: ca.Function = functions["jacobian"]
        self.jac_x: ca.Function = functions["jac_x"]
        self.jac_u: ca.Function = functions["jac_u"]
        # Structural dependency of each derivative on each state/input (sparse Jacobians).
        dependency = np.hstack([
            ca.DM(self.jac_x.sparsity_out(0), 1).full() != 0,
            ca.DM(self.jac_u.sparsity_out(0), 1).full() != 0,
        ])
        self._theta = self.states.index("theta") if "theta" in self.states else None
        # Shared by every LinearModel with the default outputs, hence read-only.
        self._eye, self._zeros = np.eye(self.nx), np.zeros((self.nx, self.nu))
        self._eye.setflags(write=False)
        self._zeros.setflags(write=False)
        self._buffer = self._rhs_buffer = None
        self._single_calls = 0
        self._checked: ca.Function | None = None
        self._buffer_lock = threading.Lock()
        self._trim_solver = TrimSolver(
            self.name, self.states, self.inputs, self.rhs, dependency, self.input_bounds,
            reference_speed,
        )
        self._maps: dict[tuple, ca.Function] = {}
        self._compile = bool(native)
        self._native: dict[str, dict[str, ca.Function] | None] = {}

    def _manifest(self) -> dict[str, Any]:
        """What :meth:`from_source` needs to rebuild this model without its SymPy model."""
        return {
            "name": self.name,
            "key": self._key,
            "states": list(self.states),
            "inputs": list(self.inputs),
            "input_bounds": {k: [lo, hi] for k, (lo, hi) in self.input_bounds.items()},
            "reference_speed": (
                None if self._reference_speed is None else float(self._reference_speed)
            ),
        }

    @property
    def symbolic(self):
        """The :class:`~symform.symbolic.SymbolicModel` compiled into this model.

        After a source-fingerprint cache hit (:meth:`from_source`) it is built on first
        access; if it does not compile to the cached functions (a stale entry), the
        functions are rebuilt from it and the entry rewritten.
        """
        if self._symbolic is None:
            with self._symbolic_lock:
                if self._symbolic is None:
                    self._symbolic = self._build_symbolic()
        return self._symbolic

    @property
    def symbolic_built(self) -> bool:
        """Whether the SymPy model exists yet (False after a source-fingerprint hit)."""
        return self._symbolic is not None

    def _build_symbolic(self):
        build, fingerprint, store = self._symbolic_source
        symbolic_model = build()
        sub = symbolic_model.substituted()
        key = cache_key(expression_fingerprint(sub.x, sub.u, list(sub.f)))
        if key != self._key or list(symbolic_model.states) != self.states or list(
            symbolic_model.inputs
        ) != self.inputs:
            reopen = self._reopen
            fresh = NumericModel(symbolic_model, cache=self._cache_arg, native=self._compile)
            fresh.cache_status = "rebuilt (stale source entry)"
            store.store_source(fingerprint, fresh._manifest())
            lock = self._symbolic_lock
            self.__dict__.update(fresh.__dict__)
            self._symbolic_lock, self._reopen = lock, reopen
        self._symbolic_source = None
        return symbolic_model

    # -------------------------------------------------------------- checks
    def _real(self, value, what: str) -> np.ndarray:
        """``value`` as a float array; strings, ``None`` and complex values are refused."""
        if value is None or isinstance(value, (str, bytes)):
            raise InputTypeError(
                f"{what} of {self.name!r} must be numbers, got {describe(value)}"
            )
        try:
            raw = np.asarray(value)
        except (TypeError, ValueError):
            raise InputTypeError(f"{what} of {self.name!r} must be numbers") from None
        if np.iscomplexobj(raw) or (raw.dtype == object and any(
            isinstance(v, (complex, np.complexfloating)) for v in raw.ravel()
        )):
            raise InputTypeError(
                f"{what} of {self.name!r} must be real; complex values are refused (pass the "
                "real part explicitly if that is what you mean)"
            )
        if raw.dtype.kind not in "biuf":
            if raw.dtype.kind in "USV" or any(
                isinstance(v, (str, bytes)) or v is None for v in raw.ravel()
            ):
                raise InputTypeError(
                    f"{what} of {self.name!r} must be numbers, got dtype {raw.dtype} "
                    "(strings are never parsed)"
                )
            try:
                raw = raw.astype(float)
            except (TypeError, ValueError):
                raise InputTypeError(f"{what} of {self.name!r} must be numbers") from None
        return np.asarray(raw, dtype=float)

    def _vector(self, value, n: int, what: str) -> np.ndarray:
        arr = self._real(value, what)
        if arr.size != n or arr.ndim > 2 or (arr.ndim == 2 and 1 not in arr.shape):
            raise SpecError(
                f"{what} of {self.name!r} must have {n} entries, got shape {arr.shape}"
            )
        arr = arr.ravel()
        if not np.all(np.isfinite(arr)):
            names = self.states if n == self.nx and what.startswith("state") else self.inputs
            bad = [names[i] for i in np.flatnonzero(~np.isfinite(arr))]
            raise SpecError(
                f"{what} of {self.name!r} contains NaN or inf (in {bad}); pass finite values"
            )
        return arr

    def _stack(self, value, n: int, what: str, names: list[str]) -> np.ndarray:
        arr = self._real(value, what)
        if arr.ndim == 1 and arr.size == n:
            arr = arr[None, :]
        if arr.ndim != 2 or arr.shape[1] != n:
            raise SpecError(
                f"{what} of {self.name!r} must have shape (N, {n}), got {arr.shape}"
            )
        if not np.isfinite(arr).all():
            i, j = np.argwhere(~np.isfinite(arr))[0]
            raise SpecError(
                f"{what} of {self.name!r} contains NaN or inf at index {int(i)} ({names[j]}); "
                "pass finite values"
            )
        return arr

    # ------------------------------------------------------------ evaluate
    def evaluate(self, x, u) -> np.ndarray:
        """``f(x, u)`` as a numpy vector."""
        x = self._vector(x, self.nx, "state vector")
        u = self._vector(u, self.nu, "input vector")
        if self._theta is not None and abs(math.cos(x[self._theta])) < GIMBAL_LOCK_TOLERANCE:
            check_gimbal_lock(self.states, x)
        with self._buffer_lock:
            if self._rhs_buffer is None:
                buf, evaluate = self.rhs.buffer()
                xb, ub, out = np.zeros(self.nx), np.zeros(self.nu), np.zeros(self.nx)
                buf.set_arg(0, memoryview(xb))
                buf.set_arg(1, memoryview(ub))
                buf.set_res(0, memoryview(out))
                self._rhs_buffer = (buf, evaluate, xb, ub, out)
            _, evaluate, xb, ub, out = self._rhs_buffer
            xb[:] = x
            ub[:] = u
            evaluate()
            return out.copy()

    # ----------------------------------------------------------------- trim
    def trim(
        self,
        speed: float | None = None,
        yaw_rate: float = 0.0,
        dive_angle: float | None = 0.0,
        *,
        guess: Trim | tuple | None = None,
        tol: float = 1e-9,
        **fixed: float,
    ) -> Trim:
        """Solve for a trim (steady) point.

        Parameters
        ----------
        speed : float, optional
            Surge velocity ``u`` in m/s (the paper's operating condition ``x_o``);
            default: the model's ``reference_speed`` metadata.
        yaw_rate : float
            Heading rate ``psi_dot`` in rad/s (steady turn); 0 for a straight run.
        dive_angle : float or None
            Flight-path angle below the horizontal in rad (``z_dot = V sin(dive_angle)``
            with z down, so positive dives); 0 for level flight. ``None``: a straight
            (steady, not necessarily level) trim whose flight-path angle the solver
            chooses: level if that is feasible within the input bounds, else the steady
            climb or dive closest to level (smallest ``|sin(gamma)|``); the returned
            ``Trim.dive_angle`` is the angle found. Fixing one more name (e.g.
            ``stern_plane=0.0``) gives the path that setting flies instead.
        guess : Trim or (x, u), optional
            Initial guess (warm start); real arrays.
        tol : float
            Largest accepted residual of the constrained derivatives, in (0, 1].
        **fixed : float
            States or inputs held at given values (e.g. ``delta_s=0.0``).

        Every number must be a finite real (Python or NumPy; strings, booleans and
        complex values raise :class:`~symform.errors.InputTypeError`) within the ranges
        of :data:`symform.numeric.trim.TRIM_RANGES`: ``|speed| <= 100`` m/s,
        ``|yaw_rate| <= 2 pi`` rad/s, ``|dive_angle| < pi/2`` rad, fixed angles
        (``phi theta psi theta_p``) within ``[-2 pi, 2 pi]`` rad, fixed ``u v w`` within
        100 m/s, any other fixed value ``|value| <= 1e6``. Unknown keyword names raise
        :class:`~symform.errors.InputTypeError` listing the options and names. What
        CasADi/IPOPT print while solving is captured, not shown, and summarised in the
        :class:`TrimError` of a failed trim.

        Returns
        -------
        Trim

        Raises
        ------
        TrimError
            No trim within the input bounds (message names the active bounds and the
            remaining residual).
        SpecError
            Bad arguments (non-finite or out-of-range values).
        InputTypeError
            Wrong types or unknown names (a :class:`SpecError` too).
        GimbalLockError
            The trim has pitch at +-90 deg.
        """
        return self._trim_solver.solve(speed, yaw_rate, dive_angle, fixed, guess, tol)

    def trim_batch(
        self,
        grid: Sequence[Mapping[str, float]] | Mapping[str, Sequence[float]],
        *,
        on_error: str = "raise",
        warm_start: bool = True,
        tol: float = 1e-9,
    ) -> TrimBatch:
        """Trims along a grid, each warm-started from the previous converged one.

        Parameters
        ----------
        grid : sequence of dict, or dict of sequences
            Either one dict of :meth:`trim` arguments per point, or a dict mapping
            argument names to 1-D value lists whose Cartesian product (last key
            varying fastest) is the grid.
        on_error : {"raise", "record"}
            Raise the first failure's :class:`TrimError` (naming the index), or record
            it and continue.
        warm_start : bool
            Start each trim from the previous converged one.
        """
        if on_error not in ("raise", "record"):
            raise SpecError(f"on_error must be 'raise' or 'record', got {on_error!r}")
        points = self._grid_points(grid)
        trims: list[Trim | None] = []
        errors: list[str | None] = []
        previous: Trim | None = None
        for i, point in enumerate(points):
            kwargs = dict(point)
            try:
                trim = self.trim(guess=previous if warm_start else None, tol=tol, **kwargs)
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
        X = np.full((n, self.nx), np.nan)
        U = np.full((n, self.nu), np.nan)
        res = np.full(n, np.nan)
        for i, t in enumerate(trims):
            if t is not None:
                X[i], U[i], res[i] = t.x, t.u, t.residual
        return TrimBatch(
            points=points, trims=trims, X=X, U=U,
            converged=np.array([t is not None for t in trims], dtype=bool),
            residual=res, errors=errors, states=list(self.states), inputs=list(self.inputs),
        )

    def _grid_points(self, grid) -> list[dict[str, Any]]:
        allowed = set(_TRIM_KEYS) | set(self.states) | set(self.inputs)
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
                v = np.atleast_1d(self._real(raw, f"trim grid values of {k!r}"))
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
                    f"trim grid point {i} has unknown keys {unknown}; use {list(_TRIM_KEYS)} or "
                    "state/input names"
                )
        return points

    # ----------------------------------------------------------- linearize
    def linearize(self, trim, outputs=None, **options) -> LinearModel:
        """Linearize at a trim point: ``A = df/dx``, ``B = df/du`` (Eq 19 for the paper's model).

        Parameters
        ----------
        trim : Trim or (x, u)
            Operating point.
        outputs : None, sequence of str, or mapping name -> sympy expression
            ``None``: all states (C = I, D = 0). A list of state/input names selects
            them. A mapping gives output expressions in the model's state and input
            symbols, linearized by automatic differentiation too.

        Returns
        -------
        LinearModel

        Raises
        ------
        InputTypeError
            ``trim`` of the wrong type, complex or string values, or an unknown option.
        """
        check_options(options, ("trim", "outputs"), f"linearize of {self.name!r}")
        x, u = self._point(trim)
        self._single_calls += 1
        if self._single_calls == NATIVE_HOT_CALLS and self._compile:
            self.native("jacobian")  # a hot loop of single calls: switch to compiled code
        if self._theta is not None and abs(math.cos(x[self._theta])) < GIMBAL_LOCK_TOLERANCE:
            check_gimbal_lock(self.states, x)
        A, B, total = self._jacobian_at(x, u)
        if not math.isfinite(total):
            raise ModelError(
                f"linearization of {self.name!r} is not finite at this point (singular model "
                "expression); choose another operating point"
            )
        if outputs is None:
            names, C, D = self.states, self._eye, self._zeros
        else:
            names, C, D = self._outputs(outputs, x, u)
        return LinearModel(
            A=A, B=B, C=C, D=D, states=list(self.states), inputs=list(self.inputs),
            outputs=names, trim=trim, name=self.name,
        )

    def _checked_jacobian(self) -> ca.Function:
        """``(x, u) -> (A, B, total)`` where ``total`` (sum of all entries) is finite iff
        A and B are: the finiteness check costs a few additions inside the function
        instead of a numpy reduction per call."""
        if self._checked is None:
            x, u = ca.SX.sym("x", self.nx), ca.SX.sym("u", self.nu)
            A, B = self.jacobian(x, u)
            total = ca.sum1(ca.sum2(A)) + ca.sum1(ca.sum2(B))
            self._checked = ca.Function(
                "jacobian_checked", [x, u], [A, B, total], ["x", "u"], ["A", "B", "total"]
            )
        return self._checked

    def _jacobian_at(self, x: np.ndarray, u: np.ndarray):
        """Dense ``(A, B, total)`` through CasADi's low-overhead ``Function.buffer``.

        Uses the compiled function once :meth:`native` has provided it (a batch of
        :data:`NATIVE_THRESHOLD` points, :data:`NATIVE_HOT_CALLS` single calls, an
        explicit call, or a library already in the cache), else the virtual machine.
        """
        nx, nu = self.nx, self.nu
        if self._buffer is None and self._native_available("jacobian"):
            self.native("jacobian")  # already compiled earlier: load (and verify) it
        with self._buffer_lock:
            if self._buffer is None:
                lib = self._native.get("jacobian") or {}
                fun = lib.get("jacobian_checked") or self._checked_jacobian()
                buf, evaluate = fun.buffer()
                xb, ub = np.zeros(nx), np.zeros(nu)
                out = np.zeros(nx * (nx + nu) + 1)  # A then B (column-major), then total
                buf.set_arg(0, memoryview(xb))
                buf.set_arg(1, memoryview(ub))
                buf.set_res(0, memoryview(out[: nx * nx]))
                buf.set_res(1, memoryview(out[nx * nx : -1]))
                buf.set_res(2, memoryview(out[-1:]))
                self._buffer = (buf, evaluate, xb, ub, out)
            _, evaluate, xb, ub, out = self._buffer
            xb[:] = x
            ub[:] = u
            evaluate()
            J = out.copy()
        A = J[: nx * nx].reshape((nx, nx), order="F")
        B = J[nx * nx : -1].reshape((nx, nu), order="F")
        return A, B, J[-1]

    def _point(self, trim) -> tuple[np.ndarray, np.ndarray]:
        if (
            type(trim) is Trim
            and trim.model == self.name
            and trim.x.shape == (self.nx,)
            and trim.u.shape == (self.nu,)
        ):
            return trim.x, trim.u  # built by a trim solve: already validated
        if isinstance(trim, Trim) or (hasattr(trim, "x") and hasattr(trim, "u")):
            x, u = trim.x, trim.u
        elif isinstance(trim, (tuple, list)) and len(trim) == 2:
            x, u = trim
        else:
            raise InputTypeError(
                f"linearize of {self.name!r} needs a Trim or an (x, u) pair, got "
                f"{type(trim).__name__}"
            )
        return self._vector(x, self.nx, "state vector"), self._vector(u, self.nu, "input vector")

    def _outputs(self, outputs, x, u):
        nx, nu = self.nx, self.nu
        if outputs is None:
            return list(self.states), np.eye(nx), np.zeros((nx, nu))
        if isinstance(outputs, str):
            outputs = [outputs]
        if isinstance(outputs, Mapping):
            names = [str(k) for k in outputs]
            xs = ca.SX.sym("x", nx)
            us = ca.SX.sym("u", nu)
            symbols = {s: xs[i] for i, s in enumerate(self.symbolic.x)}
            symbols.update({s: us[j] for j, s in enumerate(self.symbolic.u)})
            params = dict(self.symbolic.params)
            exprs = [as_expr(e, f"output {k!r}").xreplace(params) for k, e in outputs.items()]
            y = to_casadi(exprs, symbols, context=f"outputs of {self.name!r}")
            fun = ca.Function("outputs", [xs, us], [ca.jacobian(y, xs), ca.jacobian(y, us)])
            C, D = fun(x, u)
            return names, np.asarray(C), np.asarray(D)
        names = list(outputs)
        C = np.zeros((len(names), nx))
        D = np.zeros((len(names), nu))
        for k, n in enumerate(names):
            if n in self.states:
                C[k, self.states.index(n)] = 1.0
            elif n in self.inputs:
                D[k, self.inputs.index(n)] = 1.0
            else:
                raise SpecError(
                    f"unknown output {n!r} of {self.name!r}; outputs must be state or input "
                    f"names ({self.states + self.inputs}) or a dict of expressions"
                )
        return names, C, D

    # ----------------------------------------------------------- batches
    def native(self, name: str = "jacobian") -> ca.Function | None:
        """The C-compiled version of ``rhs``/``jacobian`` (compiled on first use, cached).

        The library also holds ``<name>_chunk``, the function mapped over
        :data:`NATIVE_CHUNK` points, which serial batches use. ``None`` if native
        compilation is off or impossible (no C compiler); the batch methods then use
        CasADi's virtual machine.
        """
        lib = self._native_library(name)
        return None if lib is None else lib[name]

    def _native_library(self, name: str) -> dict[str, ca.Function] | None:
        if name not in ("rhs", "jacobian"):
            raise SpecError(f"native functions are 'rhs' and 'jacobian', not {name!r}")
        if not self._compile:
            return None
        if name not in self._native:
            from symform.numeric.compiled import (
                chunk_function,
                load_or_compile,
                session_directory,
            )

            directory = self._native_dir
            if directory is None:
                directory = session_directory()
                self._native_dir = directory
            reference = getattr(self, name)
            functions = [reference, chunk_function(reference, NATIVE_CHUNK)]
            if name == "jacobian":
                functions.append(self._checked_jacobian())
            self._native[name] = load_or_compile(functions, directory, self._native_stem(name))
            with self._buffer_lock:
                self._buffer = None  # single linearizations switch to the native code too
        return self._native[name]

    def _native_stem(self, name: str) -> str:
        return f"symform_{self._key[:32]}_{name}"  # a C identifier (CodeGenerator)

    def _native_available(self, name: str) -> bool:
        """A compiled library for ``name`` exists in the cache but is not loaded yet."""
        return (
            self._compile
            and name not in self._native
            and self._native_dir is not None
            and (self._native_dir / f"{self._native_stem(name)}.so").is_file()
            and (self._native_dir / f"{self._native_stem(name)}.so.json").is_file()
        )

    def _batch_backend(self, name: str, n: int, backend: str | None) -> ca.Function:
        backend = backend or "auto"
        if backend not in ("auto", "native", "vm"):
            raise SpecError(f"backend must be 'auto', 'native' or 'vm', got {backend!r}")
        if backend == "vm":
            return getattr(self, name)
        if (
            backend == "native"
            or n >= NATIVE_THRESHOLD
            or name in self._native
            or self._native_available(name)
        ):
            fun = self.native(name)
            if fun is not None:
                return fun
        return getattr(self, name)

    def mapped(
        self, name: str, n: int, mode: str | None = None, backend: str | None = None
    ) -> ca.Function:
        """``Function.map`` of ``rhs``/``jacobian`` over ``n`` points (cached).

        Parameters
        ----------
        name : {"rhs", "jacobian"}
        n : int
            Number of points.
        mode : {"serial", "thread"}, optional
            Default :data:`DEFAULT_MAP_MODE`; "thread" uses one thread per core.
        backend : {"auto", "native", "vm"}, optional
            "auto" uses the compiled function from :data:`NATIVE_THRESHOLD` points on.
        """
        mode = mode or DEFAULT_MAP_MODE
        if mode not in ("serial", "thread"):
            raise SpecError(f"map mode must be 'serial' or 'thread', got {mode!r}")
        base = self._batch_backend(name, n, backend)
        key = (name, n, mode, id(base))
        if key not in self._maps:
            if mode == "thread":
                self._maps[key] = base.map(n, "thread", os.cpu_count() or 1)
            else:
                self._maps[key] = base.map(n, "serial")
        return self._maps[key]

    def _map_call(self, name, X, U, mode, backend, outputs):
        """Evaluate the mapped function through ``Function.buffer`` into numpy arrays.

        ``X`` (N, nx) in C order is exactly the column-major (nx, N) matrix that the map
        expects, so no input is copied; each output (rows, N * cols) column-major is an
        (N, cols, rows) C-order array, returned transposed as (N, rows, cols) views.
        Serial native batches run the compiled ``<name>_chunk`` loop over blocks of
        :data:`NATIVE_CHUNK` points; the remainder and every other case use ``map``.
        """
        n = X.shape[0]
        X = np.ascontiguousarray(X, dtype=float)
        U = np.ascontiguousarray(U, dtype=float)
        results = [np.empty((n, cols, rows)) for rows, cols in outputs]
        done = 0
        mode = mode or DEFAULT_MAP_MODE
        if mode == "serial" and n >= NATIVE_CHUNK:
            base = self._batch_backend(name, n, backend)
            lib = self._native.get(name)
            if lib is not None and base is lib[name]:
                buf, evaluate = lib[f"{name}_chunk"].buffer()
                for start in range(0, n - NATIVE_CHUNK + 1, NATIVE_CHUNK):
                    block = slice(start, start + NATIVE_CHUNK)
                    buf.set_arg(0, memoryview(X[block].reshape(-1)))
                    buf.set_arg(1, memoryview(U[block].reshape(-1)))
                    for k, out in enumerate(results):
                        buf.set_res(k, memoryview(out[block].reshape(-1)))
                    evaluate()
                    done = start + NATIVE_CHUNK
        if done < n:
            rest = slice(done, n)
            F = self.mapped(name, n - done, mode, backend)
            buf, evaluate = F.buffer()
            buf.set_arg(0, memoryview(X[rest].reshape(-1)))
            buf.set_arg(1, memoryview(U[rest].reshape(-1)))
            for k, out in enumerate(results):
                buf.set_res(k, memoryview(out[rest].reshape(-1)))
            evaluate()
        return [r.transpose(0, 2, 1) for r in results]

    def linearize_batch(
        self, trims, *, mode: str | None = None, backend: str | None = None
    ) -> BatchLinearization:
        """Linearize at N points at once with ``Function.map``.

        Parameters
        ----------
        trims : sequence of Trim, TrimBatch, or (X, U)
            Operating points; ``X`` shaped (N, nx) and ``U`` shaped (N, nu).
        mode : {"serial", "thread"}, optional
            ``Function.map`` parallelisation (default :data:`DEFAULT_MAP_MODE`).
        backend : {"auto", "native", "vm"}, optional
            Compiled C (from :data:`NATIVE_THRESHOLD` points on, when a C compiler
            exists) or CasADi's virtual machine.

        Returns
        -------
        BatchLinearization
            ``A`` (N, nx, nx), ``B`` (N, nx, nu) (views of column-major buffers).

        Raises
        ------
        GimbalLockError
            Some point has pitch at +-90 deg (the message names its index).
        SpecError
            Wrong shapes or non-finite values (the message names the index).
        """
        X, U, trim_list = self._batch_points(trims)
        check_gimbal_lock(self.states, X, what="batch")
        n = X.shape[0]
        nx, nu = self.nx, self.nu
        if n == 0:
            return BatchLinearization(
                A=np.zeros((0, nx, nx)), B=np.zeros((0, nx, nu)),
                X=X, U=U, states=list(self.states), inputs=list(self.inputs), name=self.name,
                trims=trim_list,
            )
        A, B = self._map_call("jacobian", X, U, mode, backend, [(nx, nx), (nx, nu)])
        if not math.isfinite(A.sum() + B.sum()):
            bad = np.flatnonzero(
                ~(np.isfinite(A).all(axis=(1, 2)) & np.isfinite(B).all(axis=(1, 2)))
            )
            raise ModelError(
                f"linearization of {self.name!r} is not finite at index {int(bad[0])} of the "
                "batch (singular model expression); remove or move that point"
            )
        return BatchLinearization(
            A=A, B=B, X=X, U=U, states=list(self.states), inputs=list(self.inputs),
            name=self.name, trims=trim_list,
        )

    def evaluate_batch(
        self, X, U, *, mode: str | None = None, backend: str | None = None
    ) -> np.ndarray:
        """``f`` at N points: ``X`` (N, nx), ``U`` (N, nu) -> (N, nx)."""
        X = self._stack(X, self.nx, "state batch", self.states)
        U = self._stack(U, self.nu, "input batch", self.inputs)
        if X.shape[0] != U.shape[0]:
            raise SpecError(f"state batch has {X.shape[0]} rows but input batch {U.shape[0]}")
        check_gimbal_lock(self.states, X, what="batch")
        if X.shape[0] == 0:
            return np.zeros((0, self.nx))
        (out,) = self._map_call("rhs", X, U, mode, backend, [(self.nx, 1)])
        return out[:, :, 0]

    def _batch_points(self, trims):
        if isinstance(trims, TrimBatch):
            failed = np.flatnonzero(~trims.converged)
            if failed.size:
                raise TrimError(
                    f"cannot linearize a trim batch with failed trims (index {int(failed[0])}: "
                    f"{trims.errors[int(failed[0])]}); drop those points"
                )
            trims = list(trims.trims)
        if trims is None or isinstance(trims, (str, bytes, Mapping)) or not isinstance(
            trims, Iterable
        ):
            raise InputTypeError(
                f"linearize_batch of {self.name!r} needs Trims, a TrimBatch or stacked (X, U) "
                f"arrays, got {describe(trims)}"
            )
        if isinstance(trims, tuple) and len(trims) == 2 and not isinstance(trims[0], Trim):
            X = self._stack(trims[0], self.nx, "state batch", self.states)
            U = self._stack(trims[1], self.nu, "input batch", self.inputs)
            if X.shape[0] != U.shape[0]:
                raise SpecError(
                    f"state batch of {self.name!r} has {X.shape[0]} rows but the input batch "
                    f"has {U.shape[0]}; give one input row per state row"
                )
            return X, U, None
        trims = list(trims)
        for i, t in enumerate(trims):
            if not (hasattr(t, "x") and hasattr(t, "u")):
                raise InputTypeError(
                    f"linearize_batch item {i} is a {type(t).__name__}, not a Trim; pass Trims "
                    "or stacked (X, U) arrays"
                )
        X = self._stack([np.ravel(t.x) for t in trims] or np.zeros((0, self.nx)), self.nx,
                        "state batch", self.states)
        U = self._stack([np.ravel(t.u) for t in trims] or np.zeros((0, self.nu)), self.nu,
                        "input batch", self.inputs)
        return X, U, trims

    def __getstate__(self) -> dict[str, Any]:
        # CasADi buffers, locks and loaded libraries do not pickle; rebuild them (a cache
        # hit) on the other side, e.g. on a Dask worker.
        if self._reopen is not None:
            return {"reopen": self._reopen}
        return {"symbolic": self.symbolic, "cache": self._cache_arg, "native": self._compile}

    def __setstate__(self, state: dict[str, Any]) -> None:
        if "reopen" in state:
            self.__dict__.update(state["reopen"]().__dict__)
            return
        self.__init__(state["symbolic"], cache=state["cache"], native=state["native"])

    def __repr__(self) -> str:
        return (
            f"NumericModel({self.name!r}, states={self.states}, inputs={self.inputs}, "
            f"cache={self.cache_status})"
        )


def _number(key: str, value: Any, index: int) -> float:
    try:
        return as_real(value, f"trim grid point {index}: {key}")
    except InputTypeError:
        raise InputTypeError(
            f"trim grid point {index}: {key} must be a number, got {describe(value)}"
        ) from None


def _shapes(nx: int, nu: int) -> dict[str, tuple[list, list]]:
    """Input and output shapes of the cached functions of a model with nx states, nu inputs."""
    ins = [[nx, 1], [nu, 1]]
    return {
        "rhs": (ins, [[nx, 1]]),
        "jacobian": (ins, [[nx, nx], [nx, nu]]),
        "jac_x": (ins, [[nx, nx]]),
        "jac_u": (ins, [[nx, nu]]),
    }


def _load_or_build(key, cache, states, inputs, build):
    """``(functions, cache_status, cache_path)``: from the cache under ``key`` or built."""
    if cache is False or cache is None:
        return build(), "disabled", None
    directory = default_cache_dir() if cache is True else Path(cache)
    store = FunctionCache(directory)
    if store.problem is not None:  # untrusted directory: neither read nor written
        return build(), f"disabled ({store.problem})", None
    functions = store.load(key, _shapes(len(states), len(inputs)))
    if functions is not None:
        return functions, "hit", store.path(key)
    status = "built" if store.last_status == "miss" else f"rebuilt ({store.last_status})"
    functions = build()
    store.store(key, functions)
    return functions, status, store.path(key)


def _build(sub, name: str) -> dict[str, ca.Function]:
    """CasADi ``rhs``, ``jacobian``, ``jac_x``, ``jac_u`` of a substituted symbolic model."""
    nx, nu = len(sub.x), len(sub.u)
    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u", nu)
    symbols = {s: x[i] for i, s in enumerate(sub.x)}
    symbols.update({s: u[j] for j, s in enumerate(sub.u)})
    f = to_casadi(sub.f, symbols, context=f"model {name!r}")
    A, B = ca.cse([ca.jacobian(f, x), ca.jacobian(f, u)])
    names = (["x", "u"],)
    # ``jacobian`` has dense outputs so that its result buffers are plain column-major
    # matrices (fast single calls, simple reshapes after ``map``); ``jac_x``/``jac_u``
    # keep the structural sparsity.
    return {
        "rhs": ca.Function("rhs", [x, u], [f], *names, ["x_dot"]),
        "jacobian": ca.Function(
            "jacobian", [x, u], [ca.densify(A), ca.densify(B)], *names, ["A", "B"]
        ),
        "jac_x": ca.Function("jac_x", [x, u], [A], *names, ["A"]),
        "jac_u": ca.Function("jac_u", [x, u], [B], *names, ["B"]),
    }
