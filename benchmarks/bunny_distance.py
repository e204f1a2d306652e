"""Throughput of bunny-v1's d_M (numpy path, and torch forward+backward) on one CPU core.

The process pins itself to a single core (``sched_setaffinity``) so that Open3D's and numpy's
thread pools cannot use more, and sets torch to one thread. Two point sets of 100k: uniform in
the C-space box (far points make the BVH search longer) and near the surface (σ = 0.01, where
planners and training data live). Goal (issue): ≥ 100k points/s on one core.

Both wall-clock and CPU-time throughput are printed: on a shared machine other processes take
turns on the pinned core, and CPU time (of this single-threaded, pinned process) is then the
better estimate of what one free core delivers.

Usage: ``python benchmarks/bunny_distance.py [--n 100000] [--repeats 3]``
"""
from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
import torch


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    core = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {core})
    torch.set_num_threads(1)
    from cmpbench.scenarios.bunny import BunnyScenario

    t0 = time.perf_counter()
    sc = BunnyScenario()
    print(f"bunny-v1: {len(sc.faces)} faces, loaded in {time.perf_counter() - t0:.3f} s; "
          f"pinned to core {core}, torch threads {torch.get_num_threads()}; {platform.processor() or platform.machine()}")
    rng = np.random.default_rng(0)
    sets = {"uniform in Q": rng.uniform(-0.6, 0.6, (args.n, 3)),
            "near surface": sc.sample_on_manifold(args.n, rng) + 0.01 * rng.normal(size=(args.n, 3))}
    qt = {}
    for name, q in sets.items():
        qt[name] = torch.tensor(q, requires_grad=True)
        for label, fn in (("numpy d_M", lambda: sc.manifold_distance(q)),
                          ("torch d_M fwd+bwd", lambda: sc.manifold_distance(qt[name]).sum().backward())):
            wall, cpu = min(_timed(fn) for _ in range(args.repeats))
            print(f"{name:>13} | {label:<17} | wall {args.n / wall:9,.0f} points/s | "
                  f"cpu {args.n / cpu:9,.0f} points/s | best of {args.repeats} x {args.n}")


def _timed(fn) -> tuple[float, float]:
    t0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t0, time.process_time() - c0


if __name__ == "__main__":
    main()
