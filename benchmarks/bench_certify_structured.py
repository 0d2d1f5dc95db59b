"""Benchmark: structured (composite) vs monolithic certificate.

Issue 6, Performance:
* n = 16 followers: composite vs monolithic time (ratio >= 100x) and the same verdict. The
  monolithic time is one LMI solve at alpha = 0 (its verdict) - a lower bound of its full
  bisection, so the printed ratio understates the real speed-up;
* n = 100,000 followers: the composite certificate from the ClosedLoopFleet (adapter,
  Lyapunov solves, verification) under 2 s.

Run: ``python benchmarks/bench_certify_structured.py [--large-only]``
"""

from __future__ import annotations

import argparse
import time

from _timing import best_of

from symform.certify import certify_composite, certify_monolithic
from symform.fleet.spec import FleetSpec

#: the verdict level of one LMI solve (alpha <= 0 is refused: it proves nothing)
VERDICT_ALPHA = 1e-6


def closed_loop(n: int, topology: str = "star"):
    return FleetSpec.from_cli(spec_path=None, followers=n, measure_distance=None,
                              topology=topology).design().closed_loop


def fresh_certificate_time(design, repeats: int = 3):
    """Best time of ``certify_composite`` on a *fresh* closed loop each time (the closed loop
    caches its follower groups, so re-certifying one object would time a cache hit)."""
    best, cert = float("inf"), None
    for _ in range(repeats):
        design.__dict__.pop("closed_loop", None)
        cl = design.closed_loop
        t0 = time.perf_counter()
        cert = certify_composite(cl)
        best = min(best, time.perf_counter() - t0)
    return best, cert


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--large-only", action="store_true",
                    help="only the 100,000-follower certificates (skip the n = 16 LMI)")
    args = ap.parse_args()
    if not args.large_only:
        small()
    for topology in ("star", "chain"):
        d = FleetSpec.from_cli(spec_path=None, followers=100_000, measure_distance=None,
                               topology=topology).design()
        t, cert = fresh_certificate_time(d)
        print(f"n = 100,000 followers ({cert.extras['n_states']} states), {topology}: "
              f"{t:.3f} s (target < 2 s) certified={cert.certified} "
              f"decay={cert.decay_rate:.6f}")
        print(f"  ratio 2 s target / measured = {2.0 / t:.1f}x")


def small() -> None:
    cl16 = closed_loop(16)
    t_comp, comp = best_of(lambda: certify_composite(cl16))
    t0 = time.perf_counter()
    mono = certify_monolithic(cl16, alpha=VERDICT_ALPHA)
    t_mono = time.perf_counter() - t0
    print("n = 16 followers (101 states), star")
    print(f"  composite  : {t_comp:.4f} s  certified={comp.certified} "
          f"decay={comp.decay_rate:.6f}")
    print(f"  monolithic : {t_mono:.2f} s  (one clarabel solve at alpha = 1e-6) "
          f"certified={mono.certified}")
    print(f"  ratio monolithic / composite = {t_mono / t_comp:.0f}x "
          f"(target >= 100x); same verdict: {comp.certified == mono.certified}")


if __name__ == "__main__":
    main()
