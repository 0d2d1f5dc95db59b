"""Benchmark: cost of exact verification and of the proven speed envelope (issue 13).

* monolithic certificate, n = 1, 2, 4 followers of the paper's design: the total time and
  the exact rational proof's share (``extras["exact_seconds"]``), as the ratio
  ``total / (total - exact)`` (target <= 2x);
* composite certificate of 100,000 identical followers (star and chain): the exact proof's
  time (target <= 1 s: per distinct block, so independent of n);
* the proven envelope of the paper's spec over 1.0-2.0 m/s (``certify_spec_robust``,
  no search): total time and the convex-hull proof's time (target < 30 s);
* the same envelope by interval arithmetic (``envelope_proof="interval"``, the fallback for
  models not polynomial in the speed) and of ``remus100-3dof``: time and the ratio to the
  hull proof of the same run (no target: reported).

All numbers come from the same run. Run: ``python benchmarks/bench_certify_exact.py``
"""

from __future__ import annotations

import time

from symform.certify import certify_composite, certify_monolithic
from symform.certify.envelope import prove_speed_envelope
from symform.certify.robust import EnvelopeBuilder, certify_spec_robust
from symform.fleet.spec import FleetSpec


def spec(n: int, topology: str | None = None) -> FleetSpec:
    return FleetSpec.from_cli(spec_path=None, followers=n, measure_distance=None,
                              topology=topology)


def main() -> None:
    print("monolithic: total s, exact s, ratio total/(total - exact)")
    for n in (1, 2, 4):
        cl = spec(n).design().closed_loop
        t0 = time.perf_counter()
        cert = certify_monolithic(cl)
        total = time.perf_counter() - t0
        ex = cert.extras["exact_seconds"]
        print(f"  n = {n}: {total:.3f} s, exact {ex:.3f} s, ratio {total / (total - ex):.3f}, "
              f"verification {cert.extras['verification']}")
    print("composite, 100,000 identical followers: total s, exact s")
    for topo in ("star", "chain"):
        cl = spec(100_000, topo).design().closed_loop
        t0 = time.perf_counter()
        cert = certify_composite(cl)
        total = time.perf_counter() - t0
        print(f"  {topo}: {total:.3f} s, exact {cert.extras['exact_seconds']:.4f} s, "
              f"verification {cert.extras['verification']}")
    t0 = time.perf_counter()
    cert = certify_spec_robust(spec(2), search=False)
    total = time.perf_counter() - t0
    builder = EnvelopeBuilder(spec(2))
    t1 = time.perf_counter()
    proved, _ = prove_speed_envelope(builder, 1.0, 2.0, [0.0])
    hull = time.perf_counter() - t1
    print(f"proven envelope 1.0-2.0 m/s: certify_spec_robust {total:.2f} s "
          f"(status {cert.envelope.status}, decay {cert.decay_rate:.4f} 1/s); hull proof alone "
          f"{hull:.2f} s (incl. SymPy degree check and model build)")
    assert proved is not None
    for name, sp_ in (("paper-remus-3dof", spec(2)),
                      ("remus100-3dof", spec(2).with_overrides(model="remus100-3dof"))):
        times = {}
        for how in ("hull", "interval"):
            t0 = time.perf_counter()
            c = certify_spec_robust(sp_, search=False, envelope_proof=how)
            times[how] = time.perf_counter() - t0
            assert c.envelope.status == "proven", (name, how, c.reason)
            pieces = c.extras.get("envelope_pieces")
            print(f"  {name} {how}: {times[how]:.2f} s, decay {c.decay_rate:.4f} 1/s, "
                  f"pieces {pieces}")
        print(f"  {name}: interval / hull = {times['interval'] / times['hull']:.2f}x")


if __name__ == "__main__":
    main()
