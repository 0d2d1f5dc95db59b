"""10,000 linearizations of remus100 on a speed x turn-rate grid.

Goals: >= 1000x faster than a loop of the baseline (python-control
``control.linearize`` of a lambdified RHS) and under 0.5 s absolute (issue 4); the
README's form, a *list of Trim objects*, within 2x of the same batch given as stacked
``(X, U)`` arrays, and itself >= 1000x the baseline loop (issue 11). The third documented
input form, the ``TrimBatch`` that ``trim_batch`` returns, is timed too (no goal). The baseline
loop is measured on a subset of the points and extrapolated linearly (said in the
output), or on all 10,000 with ``--subset 10000``. ``Function.map`` serial and
thread modes are compared, on both the CasADi virtual machine and the C-compiled
function.

    python benchmarks/bench_numeric_batch.py [--subset 200]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_numeric_baseline import baseline_linearize, baseline_system, best_time  # noqa: E402

#: Calls per symform timing, best taken (timeit's convention): a batch takes a few ms, and
#: on a shared machine a neighbour's burst spoils a few of them (the baseline loop takes
#: seconds per pass and averages such bursts out).
REPEAT = 25


def main(argv=None) -> int:
    import symform

    ap = argparse.ArgumentParser()
    ap.add_argument("--subset", type=int, default=200, help="baseline points measured")
    args = ap.parse_args(argv)

    model = symform.vehicle("remus100")
    speeds = np.linspace(1.2, 2.3, 100)
    rates = np.linspace(-0.15, 0.15, 100)
    t0 = time.perf_counter()
    trims = model.trim_batch({"speed": speeds, "yaw_rate": rates}, on_error="record")
    t_trim = time.perf_counter() - t0
    X, U = trims.X, trims.U
    n = len(X)
    print(f"grid: {len(speeds)} speeds 1.2-2.3 m/s x {len(rates)} turn rates +-0.15 rad/s "
          f"= {n} trims ({trims.fraction_converged:.1%} converged, {t_trim:.2f} s, "
          f"{t_trim / n * 1e3:.3f} ms per trim, warm-started)")
    if not trims.converged.all():
        print("  FAIL: not every grid trim converged")
        return 1

    t0 = time.perf_counter()
    native = model.native("jacobian")
    print(f"native compile (or cache load) of the Jacobian: {time.perf_counter() - t0:.2f} s"
          + ("" if native is not None else " - no C compiler, virtual machine only"))

    timings = {}
    for backend in ("vm", "native"):
        if backend == "native" and native is None:
            continue
        for mode in ("serial", "thread"):
            model.linearize_batch((X, U), mode=mode, backend=backend)  # build the map once
            timings[(backend, mode)] = best_time(
                lambda b=backend, m=mode: model.linearize_batch((X, U), mode=m, backend=b),
                repeat=REPEAT,
            )
            print(f"  symform linearize_batch backend={backend:6s} mode={mode:6s}: "
                  f"{timings[(backend, mode)] * 1e3:8.2f} ms")
    best_key = min(timings, key=timings.get)
    t_sym = timings[best_key]
    default = model.linearize_batch((X, U))
    trim_list = list(trims.trims)
    from_list = model.linearize_batch(trim_list)
    same = bool(np.array_equal(from_list.A, default.A) and np.array_equal(from_list.B, default.B))
    # the two forms alternate, call by call, so that a burst of load on the shared machine
    # hits both alike (their ratio is the goal)
    from_batch = model.linearize_batch(trims)
    same = same and bool(np.array_equal(from_batch.A, default.A)
                         and np.array_equal(from_batch.B, default.B))
    t_default = t_list = t_batch = float("inf")
    for _ in range(REPEAT):
        t_default = min(t_default, best_time(lambda: model.linearize_batch((X, U)), repeat=1))
        t_list = min(t_list, best_time(lambda: model.linearize_batch(trim_list), repeat=1))
        t_batch = min(t_batch, best_time(lambda: model.linearize_batch(trims), repeat=1))
    print(f"  symform default (auto backend, DEFAULT_MAP_MODE): {t_default * 1e3:.2f} ms")
    print(f"  symform TrimBatch (the trim_batch result itself): {t_batch * 1e3:.2f} ms = "
          f"{t_batch / t_default:.2f}x the (X, U) arrays")
    list_ratio = t_list / t_default
    t_ravel = best_time(lambda: (np.asarray([np.ravel(t.x) for t in trim_list]),
                                 np.asarray([np.ravel(t.u) for t in trim_list])), repeat=REPEAT)
    print(f"  symform list of {n} Trim objects (README form): {t_list * 1e3:.2f} ms = "
          f"{list_ratio:.2f}x the (X, U) arrays (goal <= 2x); A, B identical: {same}")
    print(f"  (per-item np.ravel stacking, the previous list path, alone: {t_ravel * 1e3:.2f} ms)")

    rng = np.random.default_rng(0)
    idx = np.sort(rng.choice(n, size=min(args.subset, n), replace=False))
    sys_, _ = baseline_system(model)
    t_sub = float("inf")
    for _ in range(3):  # best of three passes (symform: best of REPEAT calls)
        t0 = time.perf_counter()
        results = [baseline_linearize(sys_, X[i], U[i]) for i in idx]
        t_sub = min(t_sub, time.perf_counter() - t0)
    worst = 0.0
    for i, (A_b, B_b) in zip(idx, results):
        scale = max(np.abs(A_b).max(), np.abs(B_b).max())
        worst = max(worst, np.abs(default.A[i] - A_b).max() / scale,
                    np.abs(default.B[i] - B_b).max() / scale)
    t_base = t_sub / len(idx) * n
    how = "all points" if len(idx) == n else f"extrapolated to {n}: {t_base:.1f} s"
    print(f"  baseline loop: measured {len(idx)} points in {t_sub:.2f} s (best of 3), {how}")
    print(f"  max relative difference to the baseline on the subset: {worst:.2e}")

    ratio = t_base / t_default
    print(f"ratio (default symform vs baseline loop): {ratio:.0f}x (goal >= 1000x); "
          f"absolute {t_default:.4f} s (goal < 0.5 s)")
    print(f"serial vs thread: fastest is backend={best_key[0]} mode={best_key[1]} "
          f"({t_sym * 1e3:.2f} ms)")
    ratio_list = t_base / t_list
    print(f"ratio (list of Trims vs baseline loop): {ratio_list:.0f}x (goal >= 1000x); "
          f"list vs arrays {list_ratio:.2f}x (goal <= 2x)")
    ok = (ratio >= 1000 and t_default < 0.5 and worst <= 1e-4 and ratio_list >= 1000
          and list_ratio <= 2 and same)
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
