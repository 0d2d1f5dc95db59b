"""``NumericModel``: a symbolic model compiled to CasADi functions (the facade).

The right-hand side ``x_dot = f(x, u)`` (Eq 1 with Eq 3-4 for a 6DOF vehicle) is
translated once into a CasADi ``SX`` graph; ``A = df/dx`` and ``B = df/du`` come
from ``casadi.jacobian`` (automatic differentiation, exact to rounding). The work is
done by the modules behind this class:

- :mod:`symform.numeric.functions` builds the functions or loads them from the disk
  cache (:mod:`symform.numeric.cache`);
- :mod:`symform.numeric.trim` solves trims;
- :mod:`symform.numeric.batch` evaluates and linearizes N points with ``Function.map``
  and runs trim grids;
- :mod:`symform.numeric.native` loads or compiles C versions of the functions
  (:mod:`symform.numeric.compiled`), in the background for hot loops;
- :mod:`symform.numeric.points` validates the numbers handed in.
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from symform._checks import check_options
from symform.errors import InputTypeError, ModelError, SpecError
from symform.numeric import batch as _batch
from symform.numeric.batch import DEFAULT_MAP_MODE
from symform.numeric.cache import (
    FunctionCache,
    cache_key,
    default_cache_dir,
    expression_fingerprint,
)
from symform.numeric.functions import build_functions, checked_jacobian, load_or_build, shapes
from symform.numeric.linear import BatchLinearization, LinearModel
from symform.numeric.native import (
    NATIVE_HOT_CALLS,
    NATIVE_THRESHOLD,
    NativeFunctions,
)
from symform.numeric.points import vector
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
]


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
        functions, status, path = load_or_build(
            key, cache, len(states), len(inputs),
            lambda: build_functions(sub, symbolic_model.name),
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
                manifest["key"], shapes(len(manifest["states"]), len(manifest["inputs"]))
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
            native_dir = None  # libraries go to a private per-process directory
        else:
            native_dir = default_cache_dir() if cache is True else Path(cache)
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
        self._checked: ca.Function | None = None
        self._buffer_lock = threading.Lock()
        self._trim_solver = TrimSolver(
            self.name, self.states, self.inputs, self.rhs, dependency, self.input_bounds,
            reference_speed,
        )
        self._maps: dict[tuple, ca.Function] = {}
        self._compile = bool(native)
        self._native = NativeFunctions(key, native_dir, self._compile, self._native_references)

    def _native_references(self, name: str) -> list[ca.Function]:
        """The virtual-machine functions compiled into the library of ``name``."""
        functions = [getattr(self, name)]
        if name == "jacobian":
            functions.append(self._checked_jacobian())
        return functions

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

    # ------------------------------------------------------------ evaluate
    def evaluate(self, x, u) -> np.ndarray:
        """``f(x, u)`` as a numpy vector."""
        x = vector(x, self.states, "state vector", self.name)
        u = vector(u, self.inputs, "input vector", self.name)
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
        return _batch.trim_batch(self, grid, on_error=on_error, warm_start=warm_start, tol=tol)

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
        self._native.count_single_call()  # a hot loop compiles in the background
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

    def _jacobian_at(self, x: np.ndarray, u: np.ndarray):
        """Dense ``(A, B, total)`` through CasADi's low-overhead ``Function.buffer``.

        Uses the compiled function once it is loaded (a batch of
        :data:`NATIVE_THRESHOLD` points, a background compile after
        :data:`NATIVE_HOT_CALLS` single calls or a background load of a library already
        in the cache, an explicit :meth:`native` call), else the virtual machine; the
        switch happens between two calls and never waits.
        """
        buffer = self._buffer
        if buffer is None or (not buffer[0] and self._native.loaded("jacobian") is not None):
            buffer = self._jacobian_buffer()
        _, evaluate, xb, ub, out, _ = buffer
        with self._buffer_lock:
            xb[:] = x
            ub[:] = u
            evaluate()
            J = out.copy()
        nx = self.nx
        A = J[: nx * nx].reshape((nx, nx), order="F")
        B = J[nx * nx : -1].reshape((nx, self.nu), order="F")
        return A, B, J[-1]

    def _jacobian_buffer(self):
        """(Re)build the single-call buffer on the compiled Jacobian if loaded, else the VM."""
        if self._native.available("jacobian"):
            # Compiled earlier: load and verify it in the background (tens of ms for a
            # 6DOF model); this call and the next ones run on the VM until it is ready.
            self._native.compile_in_background("jacobian")
        nx, nu = self.nx, self.nu
        with self._buffer_lock:
            lib = self._native.loaded("jacobian")
            fun = lib["jacobian_checked"] if lib else self._checked_jacobian()
            buf, evaluate = fun.buffer()
            xb, ub = np.zeros(nx), np.zeros(nu)
            out = np.zeros(nx * (nx + nu) + 1)  # A then B (column-major), then total
            buf.set_arg(0, memoryview(xb))
            buf.set_arg(1, memoryview(ub))
            buf.set_res(0, memoryview(out[: nx * nx]))
            buf.set_res(1, memoryview(out[nx * nx : -1]))
            buf.set_res(2, memoryview(out[-1:]))
            # ``buf`` must stay alive as long as ``evaluate`` is used.
            self._buffer = (lib is not None, evaluate, xb, ub, out, buf)
            return self._buffer

    def _checked_jacobian(self) -> ca.Function:
        """The Jacobian with its finiteness total (built once, see ``checked_jacobian``)."""
        if self._checked is None:
            self._checked = checked_jacobian(self.jacobian)
        return self._checked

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
        return (vector(x, self.states, "state vector", self.name),
                vector(u, self.inputs, "input vector", self.name))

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

        The library also holds ``<name>_strided``, the compiled loop over the points of
        a batch that the batch methods use (:mod:`symform.numeric.strided`).
        ``None`` if native compilation is off or impossible (no C compiler, see
        :mod:`symform.numeric.compiled` for ``$CC`` and ``$SYMFORM_NATIVE``); the batch
        methods then use CasADi's virtual machine. Waits for a background compile of
        the same function instead of starting another.
        """
        lib = self._native.library(name)
        return None if lib is None else lib[name]

    def mapped(
        self, name: str, n: int, mode: str | None = None, backend: str | None = None
    ) -> ca.Function:
        """``Function.map`` of ``rhs``/``jacobian`` over ``n`` points (cached).

        Parameters
        ----------
        name : {"rhs", "jacobian"}
        n : int
            Number of points.
        mode : {"auto", "serial", "thread"}, optional
            Default :data:`DEFAULT_MAP_MODE` ("auto" maps serially); "thread" uses one
            thread per core.
        backend : {"auto", "native", "vm"}, optional
            "auto" uses the compiled function from :data:`NATIVE_THRESHOLD` points on.
        """
        return _batch.mapped(self, name, n, mode, backend)

    def linearize_batch(
        self, trims, *, mode: str | None = None, backend: str | None = None
    ) -> BatchLinearization:
        """Linearize at N points at once with ``Function.map``.

        Parameters
        ----------
        trims : sequence of Trim, TrimBatch, or (X, U)
            Operating points; ``X`` shaped (N, nx) and ``U`` shaped (N, nu).
        mode : {"auto", "serial", "thread"}, optional
            Parallelisation (default :data:`DEFAULT_MAP_MODE`): on the compiled code,
            "thread" splits a batch into blocks of
            :data:`~symform.numeric.strided.BLOCK` points taken by up to
            :func:`symform.limits.cpu_count` threads (same numbers, bit for bit; a long
            list of Trims is joined block by block while the threads compute), "auto"
            does so from two blocks on; on the virtual machine "thread" is
            ``Function.map``'s thread mode and "auto" is serial.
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
        return _batch.linearize_batch(self, trims, mode=mode, backend=backend)

    def evaluate_batch(
        self, X, U, *, mode: str | None = None, backend: str | None = None
    ) -> np.ndarray:
        """``f`` at N points: ``X`` (N, nx), ``U`` (N, nu) -> (N, nx)."""
        return _batch.evaluate_batch(self, X, U, mode=mode, backend=backend)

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
