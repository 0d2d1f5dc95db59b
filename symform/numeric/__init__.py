"""Numeric layer: SymPy -> CasADi compiled models, trim, linearization, batches, cache.

``NumericModel(symbolic_model)`` compiles ``x_dot = f(x, u)`` into CasADi functions
(right-hand side and the Jacobians ``A``, ``B`` by automatic differentiation),
caches them on disk, solves trims with input bounds and linearizes one point or
thousands at once (``Function.map``).
"""

from symform.numeric.cache import FunctionCache, cache_key, default_cache_dir
from symform.numeric.linear import BatchLinearization, LinearModel
from symform.numeric.model import (
    DEFAULT_MAP_MODE,
    NATIVE_HOT_CALLS,
    NATIVE_THRESHOLD,
    NumericModel,
)
from symform.numeric.translate import SympyToCasadi, to_casadi
from symform.numeric.trim import GIMBAL_LOCK_TOLERANCE, Trim, TrimBatch, check_gimbal_lock

__all__ = [
    "NumericModel",
    "Trim",
    "TrimBatch",
    "LinearModel",
    "BatchLinearization",
    "SympyToCasadi",
    "to_casadi",
    "FunctionCache",
    "cache_key",
    "default_cache_dir",
    "check_gimbal_lock",
    "GIMBAL_LOCK_TOLERANCE",
    "DEFAULT_MAP_MODE",
    "NATIVE_THRESHOLD",
    "NATIVE_HOT_CALLS",
]
