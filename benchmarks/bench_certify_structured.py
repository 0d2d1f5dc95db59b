"""Benchmark: structured (composite) vs monolithic certificate.

Issue 6, Performance:
* n = 16 followers: composite vs monolithic time (ratio >= 100x) and the same verdict. The
  monolithic time is one LMI solve at alpha = 0 (its verdict) - a lower bound of its full
  bisection, so the printed ratio understates the real speed-up;
* n = 100,000 followers: the composite certificate from the ClosedLoopFleet (adapter,
  Lyapunov solves, verification) under 2 s.

Run: ``python benchmarks/bench_certify_structured.py``
"""

from __future__ import annotations

import time

from _timing import best_of

from symform.certify import certify_composite, certify_monolithic
from symform.fleet.spec import FleetSpec

#: the verdict level of one LMI solve (alpha <= 0 is refused: it proves nothing)
VERDICT_ALPHA = 1e-6


def closed_loop(n: int, topology: str = "star"):
    return FleetSpec.from_cli(spec_path=None, followers=n, measure_distance=None,
                              topology=topology).design().closed_loop


def main() -> None:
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
    for topology in ("star", "chain"):
        cl = closed_loop(100_000, topology)
        t, cert = best_of(lambda cl=cl: certify_composite(cl))
        print(f"n = 100,000 followers ({cert.extras['n_states']} states), {topology}: "
              f"{t:.3f} s (target < 2 s) certified={cert.certified} "
              f"decay={cert.decay_rate:.6f}")
        print(f"  ratio 2 s target / measured = {2.0 / t:.1f}x")


if __name__ == "__main__":
    main()
