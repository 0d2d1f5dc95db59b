"""Benchmark: the structured (chunked, Dask) simulation of large planar and 6DOF fleets.

Run: ``python benchmarks/bench_sim_structured.py [--sizes 1000 10000 100000] [--workers 2 1]
[--duration 600] [--path-spacing 5] [--topology star|chain] [--model remus100]``

For each fleet size (star or chain, ``--model`` (default paper-remus-3dof; ``remus100`` is the
6DOF REMUS 100 on the 3D guidance), seed 0, 600 s, RK45 at rtol 1e-6) and each
worker count it runs ``simulate_spec_structured(..., workers=k)`` on a fresh LocalCluster
(wall time includes the cluster start-up, the design and the leader's run, as a user of
``symform simulate --workers k`` sees it) and prints the wall time, the cost per follower
(and its ratio to the smallest fleet's), the peak resident memory of the driver and of the
workers, and the ratio of the largest fleet's 1-worker to 2-worker wall time. The load
average is printed too: other processes sharing the two cores make every ratio worse.
"""

from __future__ import annotations

import argparse
import os
import resource
import time

from symform.fleet.spec import FleetSpec
from symform.sim.structured import simulate_spec_structured


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000])
    ap.add_argument("--workers", type=int, nargs="+", default=[2])
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--topology", choices=["star", "chain"], default="star")
    ap.add_argument("--model", default="paper-remus-3dof",
                    help="vehicle model (remus100: 6DOF, 3D guidance)")
    ap.add_argument("--path-spacing", type=float, default=5.0,
                    help="m between the followers' paths (the paper's 40 m puts follower "
                         "100,000 4,000 km aside, beyond MAX_INITIAL_STATE = 1e6 m)")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; "
          f"{args.duration:g} s simulated, {args.topology}, {args.model}, paths "
          f"{args.path_spacing:g} m apart")
    walls: dict[tuple[int, int], float] = {}
    base = None
    for n in args.sizes:
        for k in args.workers:
            t = time.perf_counter()
            spec = FleetSpec(followers=n, path_spacing=args.path_spacing,
                             topology=args.topology, model=args.model)
            r = simulate_spec_structured(spec, seed=0, duration=args.duration, workers=k)
            wall = time.perf_counter() - t
            walls[n, k] = wall
            per = wall / n * 1e3
            if base is None:
                base = per
            driver = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
            s = r.summary()["final_formation_error"]
            print(f"{n:>7} followers, {k} worker(s): {wall:7.1f} s wall, {per:6.3f} ms/follower "
                  f"({per / base:4.2f}x the first), {r.chunks} chunks of <= {r.chunk_size}, "
                  f"peak memory driver {driver:6.0f} MiB, worker {r.peak_memory / 2**20:6.0f} "
                  f"MiB; {r.status}, max final formation error {s['max']:.2e} m"
                  + ("" if r.final_depth_error is None else
                     f", depth {r.summary()['final_depth_error']['max']:.2e} m") + "; "
                  f"load {os.getloadavg()[0]:.2f}")
    if len(args.workers) > 1:
        n = args.sizes[-1]
        ks = sorted(args.workers)
        print(f"{n} followers: {ks[0]} worker(s) / {ks[-1]} workers wall = "
              f"{walls[n, ks[0]] / walls[n, ks[-1]]:.2f}x")


if __name__ == "__main__":
    main()
