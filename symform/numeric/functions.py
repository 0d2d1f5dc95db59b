"""The CasADi functions of a model: built from its substituted SymPy form, or loaded
from the on-disk cache (:mod:`symform.numeric.cache`) under the expression key.

This module and :mod:`symform.numeric.translate` are the code whose source is part of
every cache key (:func:`symform.numeric.cache.translator_fingerprint`): a change here
makes older entries stale.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import casadi as ca

from symform.numeric.cache import FunctionCache, default_cache_dir
from symform.numeric.translate import to_casadi

__all__ = ["build_functions", "checked_jacobian", "load_or_build", "shapes"]


def shapes(nx: int, nu: int) -> dict[str, tuple[list, list]]:
    """Input and output shapes of the cached functions of a model with nx states, nu inputs."""
    ins = [[nx, 1], [nu, 1]]
    return {
        "rhs": (ins, [[nx, 1]]),
        "jacobian": (ins, [[nx, nx], [nx, nu]]),
        "jac_x": (ins, [[nx, nx]]),
        "jac_u": (ins, [[nx, nu]]),
    }


def load_or_build(
    key: str, cache: bool | str | os.PathLike | None, nx: int, nu: int,
    build: Callable[[], dict[str, ca.Function]],
) -> tuple[dict[str, ca.Function], str, Path | None]:
    """``(functions, cache_status, cache_path)``: from the cache under ``key`` or built.

    Parameters
    ----------
    key : str
        Expression key (:func:`symform.numeric.cache.cache_key`).
    cache : bool, path-like or None
        ``False``/``None``: build without the cache; ``True``: the default directory.
    nx, nu : int
        Numbers of states and inputs (the shapes a cached entry must have).
    build : callable
        Builds the functions on a miss (then they are stored).
    """
    if cache is False or cache is None:
        return build(), "disabled", None
    store = FunctionCache(default_cache_dir() if cache is True else Path(cache))
    if store.problem is not None:  # untrusted directory: neither read nor written
        return build(), f"disabled ({store.problem})", None
    functions = store.load(key, shapes(nx, nu))
    if functions is not None:
        return functions, "hit", store.path(key)
    status = "built" if store.last_status == "miss" else f"rebuilt ({store.last_status})"
    functions = build()
    store.store(key, functions)
    return functions, status, store.path(key)


def build_functions(sub, name: str) -> dict[str, ca.Function]:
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


def checked_jacobian(jacobian: ca.Function) -> ca.Function:
    """``(x, u) -> (A, B, total)`` where ``total`` (sum of all entries) is finite iff
    A and B are: the finiteness check costs a few additions inside the function
    instead of a numpy reduction per call."""
    x = ca.SX.sym("x", jacobian.size1_in(0))
    u = ca.SX.sym("u", jacobian.size1_in(1))
    A, B = jacobian(x, u)
    total = ca.sum1(ca.sum2(A)) + ca.sum1(ca.sum2(B))
    return ca.Function(
        "jacobian_checked", [x, u], [A, B, total], ["x", "u"], ["A", "B", "total"]
    )
