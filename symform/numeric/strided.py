"""A C loop over the points of a batch, compiled into a model's native library.

CasADi's ``map`` calls the compiled function once per point through its own machinery
and needs the points as contiguous columns; the loop here (``<name>_strided``, appended
to the generated C code of ``<name>``) takes the rows of ``X`` and ``U`` with any row
stride (so the rows of a list of Trims are read where they lie), writes every output in
place and reports the first point with a non-finite output (the finiteness check of
``linearize_batch`` without a second pass over the result). It is called through
:mod:`ctypes`, which releases the GIL, so blocks of one batch can run on several
threads; each point is computed by the same code either way, so the results are
bitwise identical to a serial run and to CasADi's virtual machine (see
:data:`symform.numeric.compiled._FLAGS`).
"""

from __future__ import annotations

import ctypes
import itertools
import os
import threading
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor, wait

import casadi as ca
import numpy as np

__all__ = ["driver_source", "StridedDriver", "BLOCK"]

#: Points per block of a threaded batch (each thread takes the next block when it is
#: done; below two blocks a batch runs on the caller's thread alone).
BLOCK = 1000

_TEMPLATE = r"""
/* symform: loop of NAME over n points with row strides (see symform/numeric/strided.py). */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

CASADI_SYMBOL_EXPORT int64_t NAME_strided(int64_t n, const casadi_real* x, int64_t sx,
    const casadi_real* u, int64_t su, casadi_real* const* out, const int64_t* out_len,
    int64_t n_out) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w, k, j;
  const casadi_real** arg;
  casadi_real** res;
  casadi_int* iw;
  casadi_real* w;
  int64_t i, first = n;
  uint64_t acc, bits;
  if (NAME_work(&sz_arg, &sz_res, &sz_iw, &sz_w)) return -1;
  if (sz_arg < 2 || sz_res < n_out) return -1;
  arg = (const casadi_real**)malloc(sizeof(*arg) * sz_arg);
  res = (casadi_real**)malloc(sizeof(*res) * sz_res);
  iw = (casadi_int*)malloc(sizeof(*iw) * (sz_iw > 0 ? sz_iw : 1));
  w = (casadi_real*)malloc(sizeof(*w) * (sz_w > 0 ? sz_w : 1));
  if (!arg || !res || !iw || !w) { first = -1; goto done; }
  for (k = 0; k < sz_res; ++k) res[k] = 0;
  for (i = 0; i < n; ++i) {
    arg[0] = x + i * sx;
    arg[1] = u + i * su;
    for (k = 0; k < n_out; ++k) res[k] = out[k] + i * out_len[k];
    if (NAME(arg, res, iw, w, 0)) { first = -1; goto done; }
    if (first == n) {
      /* Non-finite iff the exponent bits are all ones: then adding one to the exponent
         field carries into bit 63 (integer operations, so the loop vectorizes). */
      acc = 0;
      for (k = 0; k < n_out; ++k) {
        for (j = 0; j < out_len[k]; ++j) {
          memcpy(&bits, res[k] + j, sizeof bits);
          acc |= (bits & 0x7ff0000000000000ULL) + 0x0010000000000000ULL;
        }
      }
      if (acc >> 63) first = i;
    }
  }
done:
  free(arg); free(res); free(iw); free(w);
  return first;
}
"""

_POOL: tuple[int, int, ThreadPoolExecutor] | None = None  # (pid, workers, pool)
_POOL_LOCK = threading.Lock()


def _pool(workers: int) -> ThreadPoolExecutor:
    """A process-wide pool for the extra threads (the caller's thread works too).

    A new pool after ``fork``: the child has none of the parent's threads, and an
    inherited pool would never run what is submitted to it.
    """
    global _POOL
    with _POOL_LOCK:
        if _POOL is None or _POOL[0] != os.getpid() or _POOL[1] < workers:
            if _POOL is not None and _POOL[0] == os.getpid():
                _POOL[2].shutdown(wait=False)
            _POOL = (os.getpid(), workers,
                     ThreadPoolExecutor(workers, thread_name_prefix="symform-batch"))
        return _POOL[2]


def driver_source(name: str) -> str:
    """C source of ``<name>_strided``, to append to CasADi's generated code of ``name``."""
    return _TEMPLATE.replace("NAME", name)


class StridedDriver:
    """``<name>_strided`` of a loaded library, called through :mod:`ctypes`.

    Parameters
    ----------
    library : ctypes.CDLL
        The native library (already verified, see :mod:`symform.numeric.compiled`).
    reference : casadi.Function
        The function the loop evaluates (two column-vector inputs, dense outputs).
    """

    def __init__(self, library: ctypes.CDLL, reference: ca.Function) -> None:
        fun = getattr(library, f"{reference.name()}_strided")
        fun.restype = ctypes.c_int64
        p, i = ctypes.c_void_p, ctypes.c_int64
        fun.argtypes = [i, p, i, p, i, p, p, i]
        self._fun = fun
        self._library = library  # keeps the library loaded while the driver lives
        self.name = reference.name()
        self.n_in = (reference.nnz_in(0), reference.nnz_in(1))
        self.out_len = [reference.nnz_out(k) for k in range(reference.n_out())]
        if any(reference.sparsity_out(k).nnz() != reference.sparsity_out(k).numel()
               for k in range(reference.n_out())):
            raise ValueError(f"{self.name}: the strided loop needs dense outputs")

    def __call__(self, X: np.ndarray, U: np.ndarray, results: Sequence[np.ndarray],
                 threads: int = 1) -> int:
        """Evaluate at the rows of ``X``, ``U`` into ``results``; first non-finite row.

        Parameters
        ----------
        X, U : numpy.ndarray
            (N, nx) and (N, nu) float64 arrays whose rows are contiguous (any row stride).
        results : sequence of numpy.ndarray
            One C-contiguous float64 array per output, N times the output's size.
        threads : int
            Threads at most (the caller's plus ``threads - 1`` from a pool), each taking
            the next block of :data:`BLOCK` points until none is left.

        Returns
        -------
        int
            Index of the first row with a non-finite output, N if there is none.
        """
        n = X.shape[0]
        for arr, width in ((X, self.n_in[0]), (U, self.n_in[1])):
            if (arr.dtype != np.float64 or arr.ndim != 2 or arr.shape != (n, width)
                    or (width > 1 and arr.strides[1] != 8) or arr.strides[0] % 8):
                raise ValueError(f"{self.name}_strided: rows must be contiguous float64")
        for res, size in zip(results, self.out_len):
            if (res.dtype != np.float64 or not res.flags.c_contiguous
                    or res.size != n * size):
                raise ValueError(f"{self.name}_strided: outputs must be C-contiguous float64")
        if n == 0:
            return 0
        sx, su = X.strides[0] // 8, U.strides[0] // 8
        x0, u0 = X.ctypes.data, U.ctypes.data
        bases = [r.ctypes.data for r in results]
        lens = (ctypes.c_int64 * len(self.out_len))(*self.out_len)
        blocks = -(-n // BLOCK)
        threads = max(1, min(int(threads), blocks))

        def run(lo: int, hi: int) -> int:
            outs = (ctypes.c_void_p * len(bases))(*[b + 8 * lo * s for b, s in
                                                    zip(bases, self.out_len)])
            got = self._fun(hi - lo, x0 + 8 * lo * sx, sx, u0 + 8 * lo * su, su, outs,
                            lens, len(bases))
            if got < 0:
                raise RuntimeError(f"{self.name}_strided failed")
            return lo + got if got < hi - lo else n

        if threads == 1:
            return run(0, n)
        # Blocks are handed out one at a time (``next`` on a shared counter is atomic
        # under the GIL): a thread that gets no core leaves its blocks to the others,
        # so a busy machine costs at most a block's worth of waiting, not half the batch.
        counter = itertools.count()

        def worker() -> int:
            first = n
            while (k := next(counter)) < blocks:
                first = min(first, run(k * BLOCK, min(n, (k + 1) * BLOCK)))
            return first

        futures = [_pool(threads - 1).submit(worker) for _ in range(threads - 1)]
        try:
            first = worker()
        finally:
            wait(futures)  # never return (or raise) while a block still writes
        return min([first] + [f.result() for f in futures])
