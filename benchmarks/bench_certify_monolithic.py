"""Benchmark: monolithic Lyapunov LMI (cvxpy + clarabel) time vs fleet size.

Issue 6, Performance: time of the monolithic certificate for n = 1, 2, 4, 8, 16 followers of
the paper's design, with the growth exponent of the time in the number of states (log-log
fit). Two numbers per n: one LMI solve at alpha = 0 (the stability verdict) and, up to
``--full-max`` followers, the full decay-rate bisection. The baseline of the ratio column is
the n = 1 time measured in the same run.

Run: ``python benchmarks/bench_certify_monolithic.py [--full-max 8]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from symform.certify import certify_monolithic
from symform.fleet.spec import FleetSpec

#: the verdict level of one LMI solve (alpha <= 0 is refused: it proves nothing)
VERDICT_ALPHA = 1e-6


def closed_loop(n: int):
    return FleetSpec.from_cli(spec_path=None, followers=n, measure_distance=None,
                              topology=None).design().closed_loop


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 2, 4, 8, 16])
    ap.add_argument("--full-max", type=int, default=8,
                    help="run the full bisection up to this many followers")
    args = ap.parse_args()
    rows = []
    print(f"{'n':>4} {'states':>6} {'one solve s':>12} {'ratio':>8} {'verdict':>9} "
          f"{'full s':>8} {'solves':>6} {'decay':>10} {'bound':>10}")
    base = None
    for n in args.sizes:
        cl = closed_loop(n)
        t0 = time.perf_counter()
        one = certify_monolithic(cl, alpha=VERDICT_ALPHA)
        t_one = time.perf_counter() - t0
        base = base or t_one
        full_t, solves, decay = float("nan"), 0, None
        if n <= args.full_max:
            t0 = time.perf_counter()
            full = certify_monolithic(cl)
            full_t = time.perf_counter() - t0
            solves, decay = full.extras["lmi_solves"], full.decay_rate
        bound = -cl.max_real_eigenvalue()
        nstates = one.extras["n_states"]
        rows.append((nstates, t_one, full_t))
        print(f"{n:>4} {nstates:>6} {t_one:>12.3f} {t_one / base:>8.1f} "
              f"{'certified' if one.certified else 'NOT':>9} {full_t:>8.2f} {solves:>6} "
              f"{'-' if decay is None else f'{decay:.6f}':>10} {bound:>10.6f}", flush=True)
    x = np.log([r[0] for r in rows])
    y = np.log([r[1] for r in rows])
    slope = np.polyfit(x[1:], y[1:], 1)[0] if len(rows) > 2 else float("nan")
    print(f"growth exponent of one solve in the number of states (n >= 2 fit): {slope:.2f}")
    full = [(r[0], r[2]) for r in rows if np.isfinite(r[2])]
    if len(full) > 2:
        s2 = np.polyfit(np.log([f[0] for f in full[1:]]), np.log([f[1] for f in full[1:]]),
                        1)[0]
        print(f"growth exponent of the full bisection (n >= 2 fit): {s2:.2f}")
    under = [r[0] for r in rows if np.isfinite(r[2]) and r[2] < 60]
    if under:
        print(f"full certificate under a minute up to {max(under)} states")


if __name__ == "__main__":
    main()
