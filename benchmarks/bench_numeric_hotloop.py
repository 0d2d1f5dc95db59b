"""A hot loop of single ``linearize`` calls on a cold cache never waits for the compiler.

Goal (issue 11): the first 1,000 single linearizations of ``remus100`` with a *cold*
cache (fresh ``SYMFORM_CACHE_DIR``, no compiled library yet) take at most 3x as long as
the first 1,000 with a *warm* cache (the library compiled by the cold run). Each run is
a fresh subprocess; building the model (a cache miss in the cold run) and the trim are
not timed, only the 1,000 calls (the first included: in the warm run it loads
and verifies the cached library). The cold loop reaches ``NATIVE_HOT_CALLS`` and compiles
in a background thread while it keeps running on CasADi's virtual machine; the longest
single call shows whether any call stalled (its ratio to the median call is printed).

    python benchmarks/bench_numeric_hotloop.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile

CHILD = r"""
import json, os, time
import numpy as np
import symform
model = symform.vehicle("remus100")
trim = model.trim(speed=1.5)
times = np.empty(1000)
first = None
t_all = time.perf_counter()
sync = os.environ.get("SYMFORM_BENCH_SYNC") == "1"
for i in range(1000):
    t0 = time.perf_counter()
    if sync and i == 199:  # the previous behaviour: compile in the loop, at the hot call
        model.native("jacobian")
    lin = model.linearize(trim)
    times[i] = time.perf_counter() - t0
    if first is None:
        first = lin.A.copy()
t_all = time.perf_counter() - t_all
model._native.wait()  # the background compile finishes (and is cached) before exit
steady = []
for _ in range(5):
    t0 = time.perf_counter()
    for _ in range(1000):
        model.linearize(trim)
    steady.append(time.perf_counter() - t0)
print(json.dumps({
    "total": t_all, "median": float(np.median(times)), "max": float(times.max()),
    "argmax": int(times.argmax()), "steady": min(steady),
    "native_at_end": model._buffer is not None and bool(model._buffer[0]),
    "identical": bool(np.array_equal(lin.A, first)),
}))
"""


def run(cache: str, sync: bool = False) -> dict:
    env = dict(os.environ, SYMFORM_CACHE_DIR=cache, SYMFORM_BENCH_SYNC="1" if sync else "0")
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3, help="cold/warm pairs (median is kept)")
    args = ap.parse_args(argv)
    ratios = []
    for k in range(args.repeats):
        cache = tempfile.mkdtemp(prefix="symform-bench-hot-")
        try:
            cold = run(cache)
            warm = run(cache)
        finally:
            shutil.rmtree(cache, ignore_errors=True)
        ratio = cold["total"] / warm["total"]
        ratios.append(ratio)
        for label, r in (("cold", cold), ("warm", warm)):
            print(f"pair {k + 1} {label}: first 1000 calls {r['total'] * 1e3:7.2f} ms, median "
                  f"call {r['median'] * 1e6:5.2f} us, longest call {r['max'] * 1e6:8.1f} us "
                  f"(call {r['argmax']}, {r['max'] / r['median']:.0f}x the median); steady "
                  f"state {r['steady'] * 1e3:.2f} ms per 1000; compiled at the end: "
                  f"{r['native_at_end']}; results unchanged: {r['identical']}")
        print(f"pair {k + 1}: cold / warm first 1000 calls = {ratio:.2f}x (goal <= 3x)")
        if not (cold["identical"] and warm["identical"]):
            print("FAIL: results changed when switching to the compiled code")
            return 1
    cache = tempfile.mkdtemp(prefix="symform-bench-hot-")
    try:
        sync = run(cache, sync=True)
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    print(f"for comparison, a cold loop that compiles synchronously at the hot call (the "
          f"previous behaviour): first 1000 calls {sync['total'] * 1e3:.1f} ms, longest call "
          f"{sync['max'] * 1e3:.1f} ms (call {sync['argmax']})")
    median = float(sorted(ratios)[len(ratios) // 2])
    print(f"ratio (median of {len(ratios)} pairs): {median:.2f}x (goal <= 3x); "
          f"all pairs: {', '.join(f'{r:.2f}x' for r in ratios)}")
    ok = median <= 3
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
