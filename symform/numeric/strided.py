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
import os
import threading
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor, wait

import casadi as ca
import numpy as np

__all__ = ["driver_source", "StridedDriver", "Job", "BLOCK", "DRIVER_VERSION"]

#: Version of the C loop below, part of the library's file name (change it with the code).
DRIVER_VERSION = 2
#: Points per block of a threaded batch (each thread takes the next block when it is
#: done).
BLOCK = 500

_TEMPLATE = r"""
/* symform: loop of NAME over n points with row strides (see symform/numeric/strided.py). */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#if defined(__GNUC__) || defined(__clang__)
#include <sched.h>
#define SYMFORM_LOAD(p) __atomic_load_n((p), __ATOMIC_ACQUIRE)
#define SYMFORM_STORE(p, v) __atomic_store_n((p), (v), __ATOMIC_RELEASE)
#define SYMFORM_CLAIM(p) __atomic_fetch_add((p), 1, __ATOMIC_ACQ_REL)
#define SYMFORM_YIELD() sched_yield()
#define SYMFORM_THREADS 1
#else /* no atomics: one thread only (NAME_strided_threads() says so) */
#define SYMFORM_LOAD(p) (*(volatile int64_t*)(p))
#define SYMFORM_STORE(p, v) (*(volatile int64_t*)(p) = (v))
#define SYMFORM_CLAIM(p) ((*(p))++)
#define SYMFORM_YIELD() ((void)0)
#define SYMFORM_THREADS 0
#endif

CASADI_SYMBOL_EXPORT int64_t NAME_strided_threads(void) { return SYMFORM_THREADS; }

/* sync[0]: next block to claim, sync[1]: blocks whose rows are ready, sync[2]: abort. */
CASADI_SYMBOL_EXPORT void NAME_strided_publish(int64_t* sync, int64_t ready) {
  SYMFORM_STORE(&sync[1], ready);
}

CASADI_SYMBOL_EXPORT void NAME_strided_abort(int64_t* sync) { SYMFORM_STORE(&sync[2], 1); }

/* Claims blocks of `block` points until none is left, waiting for each to be ready;
   returns the first point (of the blocks it did) with a non-finite output, n if none,
   -1 on error, -2 if aborted. Point i reads x + i sx, u + i su, writes out[k] + i len[k]. */
CASADI_SYMBOL_EXPORT int64_t NAME_strided(int64_t n, const casadi_real* x, int64_t sx,
    const casadi_real* u, int64_t su, casadi_real* const* out, const int64_t* out_len,
    int64_t n_out, int64_t block, int64_t* sync) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w, k, j;
  const casadi_real** arg;
  casadi_real** res;
  casadi_int* iw;
  casadi_real* w;
  int64_t b, i, lo, hi, spins, first = n;
  uint64_t acc, bits;
  if (block < 1 || NAME_work(&sz_arg, &sz_res, &sz_iw, &sz_w)) return -1;
  if (sz_arg < 2 || sz_res < n_out) return -1;
  arg = (const casadi_real**)malloc(sizeof(*arg) * sz_arg);
  res = (casadi_real**)malloc(sizeof(*res) * sz_res);
  iw = (casadi_int*)malloc(sizeof(*iw) * (sz_iw > 0 ? sz_iw : 1));
  w = (casadi_real*)malloc(sizeof(*w) * (sz_w > 0 ? sz_w : 1));
  if (!arg || !res || !iw || !w) { first = -1; goto done; }
  for (k = 0; k < sz_res; ++k) res[k] = 0;
  while ((b = SYMFORM_CLAIM(&sync[0])) * block < n) {
    for (spins = 0; SYMFORM_LOAD(&sync[1]) <= b; ++spins) {
      if (SYMFORM_LOAD(&sync[2])) { first = -2; goto done; }
      if (spins > 64) SYMFORM_YIELD();
    }
    lo = b * block;
    hi = lo + block < n ? lo + block : n;
    for (i = lo; i < hi; ++i) {
      arg[0] = x + i * sx;
      arg[1] = u + i * su;
      for (k = 0; k < n_out; ++k) res[k] = out[k] + i * out_len[k];
      if (NAME(arg, res, iw, w, 0)) { first = -1; goto done; }
      if (i < first) {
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
        name = reference.name()
        p, i = ctypes.c_void_p, ctypes.c_int64
        fun = getattr(library, f"{name}_strided")
        fun.restype, fun.argtypes = i, [i, p, i, p, i, p, p, i, i, p]
        publish = getattr(library, f"{name}_strided_publish")
        publish.restype, publish.argtypes = None, [p, i]
        abort = getattr(library, f"{name}_strided_abort")
        abort.restype, abort.argtypes = None, [p]
        threads = getattr(library, f"{name}_strided_threads")
        threads.restype, threads.argtypes = i, []
        self._fun, self._publish, self._abort = fun, publish, abort
        self.threaded = bool(threads())  # False: the compiler had no atomics
        self._library = library  # keeps the library loaded while the driver lives
        self.name = name
        self.n_in = (reference.nnz_in(0), reference.nnz_in(1))
        self.out_len = [reference.nnz_out(k) for k in range(reference.n_out())]
        if any(reference.sparsity_out(k).nnz() != reference.sparsity_out(k).numel()
               for k in range(reference.n_out())):
            raise ValueError(f"{name}: the strided loop needs dense outputs")

    def start(self, X: np.ndarray, U: np.ndarray, results: Sequence[np.ndarray],
              threads: int = 1, ready: int | None = None) -> Job:
        """Start evaluating at the rows of ``X``, ``U`` into ``results`` (see :class:`Job`).

        Parameters
        ----------
        X, U : numpy.ndarray
            (N, nx) and (N, nu) float64 arrays whose rows are contiguous (any row stride).
        results : sequence of numpy.ndarray
            One C-contiguous float64 array per output, N times the output's size.
        threads : int
            Threads at most: ``threads - 1`` pool threads start now, the caller's joins
            in :meth:`Job.finish`; each takes the next block of :data:`BLOCK` points.
        ready : int, optional
            Blocks whose rows are already filled in (default: all); the pool threads
            wait for the others, released by :meth:`Job.publish`.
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
        blocks = -(-n // BLOCK)
        threads = max(1, min(int(threads), blocks)) if self.threaded else 1
        return Job(self, n, (X, U, list(results)), blocks, threads,
                   blocks if ready is None else ready)

    def __call__(self, X: np.ndarray, U: np.ndarray, results: Sequence[np.ndarray],
                 threads: int = 1) -> int:
        """Evaluate at the rows of ``X``, ``U`` into ``results``; first non-finite row.

        Same arguments as :meth:`start`; returns the index of the first row with a
        non-finite output, N if there is none.
        """
        return self.start(X, U, results, threads).finish()


class Job:
    """One batch on the strided loop: pool threads running, the caller's thread to join.

    Blocks are claimed one at a time from a shared counter inside the C loop (no GIL
    involved), so a thread that gets no core leaves its blocks to the others: a busy
    machine costs at most one block of waiting, not half the batch. Every started job
    must end with :meth:`finish` or :meth:`abort` (a pool thread waits for its blocks
    to be ready until then).
    """

    def __init__(self, driver: StridedDriver, n: int, arrays: tuple, blocks: int,
                 threads: int, ready: int) -> None:
        X, U, results = arrays
        self._driver, self.n, self.blocks = driver, n, blocks
        self._arrays = arrays  # the memory the C loop reads and writes stays alive
        self._sync = (ctypes.c_int64 * 3)(0, ready, 0)
        self._lens = (ctypes.c_int64 * len(results))(*driver.out_len)
        self._outs = (ctypes.c_void_p * len(results))(*[r.ctypes.data for r in results])
        self._args = (n, X.ctypes.data, X.strides[0] // 8, U.ctypes.data, U.strides[0] // 8,
                      self._outs, self._lens, len(results), BLOCK, self._sync)
        self._started = threading.Semaphore(0)
        self._futures = [_pool(threads - 1).submit(self._pool_run)
                         for _ in range(threads - 1)]
        self._done = False

    def let_in(self, timeout: float = 0.002) -> None:
        """Release the GIL until the pool threads have entered the C loop (or
        ``timeout`` s, a thread that gets no core is not waited for): they need it for
        a moment, and a caller about to fill in rows would hold it all along."""
        for _ in self._futures:
            if not self._started.acquire(timeout=timeout):
                break

    def _pool_run(self) -> int:
        self._started.release()
        return self._run()

    def _run(self) -> int:
        return self._driver._fun(*self._args)

    def publish(self, ready: int) -> None:
        """The rows of the first ``ready`` blocks are filled in: threads may take them."""
        self._driver._publish(self._sync, ready)

    def abort(self) -> None:
        """Stop: no further block is started; returns when no thread writes any more."""
        if not self._done:
            self._done = True
            self._driver._abort(self._sync)
            wait(self._futures)

    def finish(self) -> int:
        """Every block is ready: help until all are done; the first non-finite row."""
        if self._done:
            raise RuntimeError("this batch has already finished")
        self._done = True
        try:
            self.publish(self.blocks)
            got = [self._run()]
        finally:
            wait(self._futures)  # never return (or raise) while a block still writes
        got += [f.result() for f in self._futures]
        if any(g < 0 for g in got):
            raise RuntimeError(f"{self._driver.name}_strided failed")
        return min(got) if got else self.n
