"""The symbolic model object shared by every layer: ``x_dot = f(x, u)``.

A :class:`SymbolicModel` is deliberately small (in the spirit of
``sympy.physics.mechanics``): the state and input symbols, the right-hand side
``f`` as a SymPy column matrix, optional parameters that are still symbols, and
the names and bounds the numeric layer needs. Vehicle loaders build one; the
numeric layer compiles one; the derivation scripts print one.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property

import sympy as sp

from symform.errors import InputTypeError, ModelError
from symform.symbolic._safe import as_expr
from symform.symbolic.kinematics import check_gimbal_lock

__all__ = ["SymbolicModel"]


@dataclass(frozen=True)
class SymbolicModel:
    """A continuous-time model ``x_dot = f(x, u; params)`` held symbolically.

    Parameters
    ----------
    name : str
        Short identifier (``"remus100"``, ``"paper-remus-3dof"``).
    x : sequence of sympy.Symbol
        State symbols, in order.
    u : sequence of sympy.Symbol
        Input symbols, in order.
    f : sympy.Matrix
        Right-hand side, shape ``(len(x), 1)``.
    params : mapping Symbol -> float, optional
        Values of parameters that still appear as symbols in ``f``. Empty when
        the numbers are already substituted.
    input_bounds : mapping str -> (float, float), optional
        Lower and upper bound of each input by name (saturation limits).
    M, C, D, g : sympy.Matrix, optional
        Fossen-form pieces for 6DOF rigid bodies (mass, Coriolis, damping,
        restoring), kept for reports and property tests.
    description : str
        One paragraph saying what the model is and where its numbers come from.
    metadata : mapping
        Free-form extras (reference speed, source file, units).
    """

    name: str
    x: tuple[sp.Symbol, ...]
    u: tuple[sp.Symbol, ...]
    f: sp.Matrix
    params: Mapping[sp.Symbol, float] = field(default_factory=dict)
    input_bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    M: sp.Matrix | None = None
    C: sp.Matrix | None = None
    D: sp.Matrix | None = None
    g: sp.Matrix | None = None
    description: str = ""
    metadata: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        x = tuple(self.x)
        u = tuple(self.u)
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "u", u)
        f = sp.Matrix(self.f)
        if f.shape[1] != 1 and f.shape[0] == 1:
            f = f.T
        object.__setattr__(self, "f", f)
        for sym in x + u:
            if not isinstance(sym, sp.Symbol):
                raise ModelError(
                    f"model {self.name!r}: states and inputs must be sympy Symbols, "
                    f"got {sym!r} ({type(sym).__name__}); pass sympy.Symbol objects"
                )
        names = [str(s) for s in x + u]
        if len(set(names)) != len(names):
            raise ModelError(
                f"model {self.name!r}: state and input names must be unique, got {names}"
            )
        if f.shape != (len(x), 1):
            raise ModelError(
                f"model {self.name!r}: f has shape {f.shape} but there are {len(x)} states; "
                "f must be a column with one entry per state"
            )
        allowed = set(x) | set(u) | set(self.params)
        unknown = sorted(map(str, f.free_symbols - allowed))
        if unknown:
            raise ModelError(
                f"model {self.name!r}: f uses unknown symbols {unknown}; declare them as "
                "states, inputs or params (with a value)"
            )
        for name in self.input_bounds:
            if name not in {str(s) for s in u}:
                raise ModelError(
                    f"model {self.name!r}: bound given for unknown input {name!r}; "
                    f"inputs are {[str(s) for s in u]}"
                )

    # ------------------------------------------------------------------ views
    @property
    def states(self) -> list[str]:
        """State names, in order."""
        return [str(s) for s in self.x]

    @property
    def inputs(self) -> list[str]:
        """Input names, in order."""
        return [str(s) for s in self.u]

    @property
    def nx(self) -> int:
        return len(self.x)

    @property
    def nu(self) -> int:
        return len(self.u)

    def state(self, name: str) -> sp.Symbol:
        """The state symbol called ``name``."""
        for s in self.x:
            if str(s) == name:
                return s
        raise ModelError(f"model {self.name!r} has no state {name!r}; states are {self.states}")

    def input(self, name: str) -> sp.Symbol:
        """The input symbol called ``name``."""
        for s in self.u:
            if str(s) == name:
                return s
        raise ModelError(f"model {self.name!r} has no input {name!r}; inputs are {self.inputs}")

    # ------------------------------------------------------------- transforms
    def substituted(self) -> SymbolicModel:
        """The same model with every parameter replaced by its value."""
        if not self.params:
            return self
        subs = dict(self.params)
        return replace(
            self,
            f=self.f.xreplace(subs),
            params={},
            M=None if self.M is None else self.M.xreplace(subs),
            C=None if self.C is None else self.C.xreplace(subs),
            D=None if self.D is None else self.D.xreplace(subs),
            g=None if self.g is None else self.g.xreplace(subs),
        )

    def jacobians(self) -> tuple[sp.Matrix, sp.Matrix]:
        """Symbolic ``(df/dx, df/du)``."""
        return self.f.jacobian(sp.Matrix(self.x)), self.f.jacobian(sp.Matrix(self.u))

    def evaluate(
        self, x: Mapping[str, float] | Sequence[float], u: Mapping[str, float] | Sequence[float]
    ) -> sp.Matrix:
        """``f`` at a point (slow, exact; for tests and reports, not for loops).

        Raises
        ------
        GimbalLockError
            If ``f`` contains the Euler-angle rates of Eq 4 (``tan(theta)``,
            ``1/cos(theta)``) and the pitch ``theta`` is at +-90 deg.
        """
        subs = dict(self.params)
        subs.update(self._point(self.x, x, "state"))
        subs.update(self._point(self.u, u, "input"))
        pitch = self._euler_rate_pitch
        if pitch is not None and subs[pitch].is_number:
            check_gimbal_lock(float(subs[pitch]))
        return self.f.xreplace(subs)

    @cached_property
    def _euler_rate_pitch(self) -> sp.Symbol | None:
        """The state ``theta`` if ``f`` divides by ``cos(theta)`` (J2, Eq 4), else None."""
        theta = next((s for s in self.x if str(s) == "theta"), None)
        if theta is None:
            return None
        singular = self.f.atoms(sp.tan, sp.sec) | {
            p.base for p in self.f.atoms(sp.Pow) if p.exp.is_negative
        }
        if sp.cos(theta) in singular or any(
            isinstance(a, (sp.tan, sp.sec)) and a.args[0] == theta for a in singular
        ):
            return theta
        return None

    def _point(self, symbols, values, kind):
        if isinstance(values, Mapping):
            missing = [str(s) for s in symbols if str(s) not in values]
            if missing:
                raise ModelError(f"model {self.name!r}: missing {kind} values {missing}")
            return {s: as_expr(values[str(s)], f"{kind} {s}", real=True) for s in symbols}
        if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
            raise InputTypeError(
                f"model {self.name!r}: {kind} values must be a mapping name -> number or a "
                f"sequence of numbers, got {type(values).__name__}"
            )
        values = list(values)
        if len(values) != len(symbols):
            raise ModelError(
                f"model {self.name!r}: expected {len(symbols)} {kind} values, got {len(values)}"
            )
        return {s: as_expr(v, f"{kind} {s}", real=True) for s, v in zip(symbols, values)}
