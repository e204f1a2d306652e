"""Compiled (numba) against numpy constraint code on the UR5e scenarios, in one run.

1. Per-state cost of ``F``, ``F`` + Jacobian and ``project`` (from uniform random joint
   configurations, as a sampler's states) for ``cup-v1`` and ``door-v1``: the compiled methods
   against the numpy reference (``constraint_numpy``, ``constraint_jacobian_numpy``,
   ``project_numpy``), best of ``--repeat`` passes over the same states.
2. OMPL's projected and atlas RRT-Connect on ``--queries`` train queries of each scenario, once
   with the compiled methods and once with the numpy ones routed in their place (same seeds,
   same budget): success, mean solve time and constraint callbacks per second of solving.

    python benchmarks/ur5e_constraint_speed.py --states 300 --queries 5 --budget 10
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from tqdm import tqdm

from cmpbench import Budget, make_planner, make_scenario, validate


def per_call_us(fn, states, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for q in states:
            fn(q)
        best = min(best, time.perf_counter() - t0)
    return 1e6 * best / len(states)


def use_numpy(sc) -> None:
    """Route the scenario's constraint methods to the numpy reference (instance attributes
    shadow the class's compiled methods, so the OMPL adapter picks them up)."""
    sc.constraint, sc.constraint_jacobian = sc.constraint_numpy, sc.constraint_jacobian_numpy
    sc.project = sc.project_numpy


def kernel_speed(sid: str, n: int, repeat: int) -> None:
    sc = make_scenario(sid)
    states = np.random.default_rng(0).uniform(sc.bounds[:, 0], sc.bounds[:, 1], (n, sc.dim))
    rows = [("F", sc.constraint, sc.constraint_numpy),
            ("F + Jacobian", lambda q: (sc.constraint(q), sc.constraint_jacobian(q)),
             lambda q: (sc.constraint_numpy(q), sc.constraint_jacobian_numpy(q))),
            ("project", sc.project, sc.project_numpy)]
    for name, compiled, reference in rows:
        c, r = per_call_us(compiled, states, repeat), per_call_us(reference, states, repeat)
        print(f"  {sid:8s} {name:13s} numpy {r:8.1f} µs   compiled {c:6.1f} µs   {r / c:5.1f}× faster")


def ompl_speed(sid: str, space: str, n_queries: int, budget_s: float) -> None:
    out = {}
    for version in ("numpy", "compiled"):
        sc = make_scenario(sid)
        if version == "numpy":
            use_numpy(sc)
        planner = make_planner("ompl-rrtconnect", space=space)
        planner.setup(sc, seed=0)
        solved, times, calls, solve_s = 0, [], 0, 0.0
        for i, q in enumerate(tqdm(sc.queries("train")[:n_queries], desc=f"{sid} {space} {version}", leave=False)):
            t0 = time.perf_counter()
            res = planner.solve(q.with_seed(i), Budget(time_s=budget_s))
            elapsed = time.perf_counter() - t0
            ok = validate(sc, q, res.waypoints, res.claimed_solved).status == "success"
            solved += ok
            times += [elapsed] if ok else []
            for seg in res.extras.get("segments", []):
                calls += seg.get("function", 0) + seg.get("jacobian", 0) + seg.get("project", 0)
                solve_s += seg.get("solve_s", 0.0)
        out[version] = (solved, np.mean(times) if times else np.nan, calls / max(solve_s, 1e-9))
    (sn, tn, rn), (sc_, tc, rc) = out["numpy"], out["compiled"]
    print(f"  {sid:8s} {space:9s} numpy: {sn}/{n_queries} solved, {tn:6.2f} s mean, {rn:8.0f} callbacks/s   "
          f"compiled: {sc_}/{n_queries} solved, {tc:6.2f} s mean, {rc:8.0f} callbacks/s   "
          f"callback rate {rc / rn:4.1f}×, mean time {tn / tc:4.1f}×")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=300)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--queries", type=int, default=5)
    ap.add_argument("--budget", type=float, default=10.0)
    ap.add_argument("--skip-ompl", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(1)
    print(f"per-state cost over {args.states} uniform random configurations (best of {args.repeat}):")
    for sid in ("cup-v1", "door-v1"):
        kernel_speed(sid, args.states, args.repeat)
    if args.skip_ompl:
        return
    print(f"OMPL RRT-Connect on {args.queries} train queries, {args.budget:g} s budget, numpy vs compiled constraints:")
    for sid in ("cup-v1", "door-v1"):
        for space in ("projected", "atlas"):
            ompl_speed(sid, space, args.queries, args.budget)


if __name__ == "__main__":
    main()
