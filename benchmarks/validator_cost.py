"""What the certified validator costs per path, on realistic paths, beside the former sampled check.

Plans a few train queries per scenario with the planners that apply there (train queries: this
measures the judge, it tunes nothing), then times ``validate`` (the certified judge, which also
computes the sampled diagnostic) and ``sampled_verdict`` alone (the former judge) on every path
the planners returned, three times each (the minimum is kept). Prints per scenario the number of
paths, the median and 95th percentile of both, and how many paths the two verdicts disagree on.

    .venv/bin/python benchmarks/validator_cost.py [--queries 5] [--budget 10] [--scenario cup-v1 ...]
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from tqdm import tqdm

from cmpbench.registry import make_planner, make_scenario
from cmpbench.types import Budget
from cmpbench.validator import sampled_verdict, validate

PLANNERS = {
    "sphere-v1": [("great-circle", {}), ("euclid-tangent", {})],
    "bunny-v1": [("heat-method", {}), ("euclid-tangent", {})],
    "geometric-v1": [("ompl-rrtconnect", {"space": "projected"}), ("euclid-tangent", {}), ("compnetx", {})],
    "geometric-obstacles-v1": [("ompl-rrtconnect", {"space": "projected"}), ("euclid-tangent", {}), ("compnetx", {})],
    "cup-v1": [("ompl-rrtconnect", {"space": "atlas"}), ("compnetx", {})],
    "door-v1": [("ompl-rrtconnect", {"space": "projected"}), ("compnetx", {})],
}


def plan_paths(sid: str, n_queries: int, budget: float):
    scenario = make_scenario(sid)
    queries = scenario.queries("train")[:n_queries]
    out = []
    for pid, params in PLANNERS[sid]:
        planner = make_planner(pid, **params)
        try:
            planner.setup(scenario, seed=0)
        except Exception as err:            # e.g. no checkpoint for this scenario
            print(f"  {pid} skipped on {sid}: {err}")
            continue
        for q in queries:
            res = planner.solve(q.with_seed(0), Budget(budget))
            if res.waypoints is not None:
                out.append((pid, q, np.asarray(res.waypoints, dtype=np.float64)))
    return scenario, out


def best_of(scenario, fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        if getattr(scenario, "_motion", None) is not None:
            scenario._motion.forget()       # no distances cached from the previous repetition
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--queries", type=int, default=5)
    ap.add_argument("--budget", type=float, default=10.0)
    ap.add_argument("--scenario", nargs="*", default=list(PLANNERS))
    args = ap.parse_args()
    torch.set_num_threads(1)
    print("| scenario | paths | waypoints (median) | certified ms median | p95 | sampled ms median | p95 | ratio (median) | verdicts differ |")
    print("|---|---|---|---|---|---|---|---|---|")
    for sid in args.scenario:
        scenario, paths = plan_paths(sid, args.queries, args.budget)
        if not paths:
            print(f"| {sid} | 0 | | | | | | | |")
            continue
        cert, samp, differ = [], [], 0
        for pid, q, wp in tqdm(paths, desc=sid, leave=False):
            cert.append(best_of(scenario, lambda: validate(scenario, q, wp)))
            samp.append(best_of(scenario, lambda: sampled_verdict(scenario, q, wp)))
            v = validate(scenario, q, wp)
            differ += v.status != v.sampled_status
        cert, samp = np.array(cert) * 1e3, np.array(samp) * 1e3
        n_wp = int(np.median([len(wp) for _, _, wp in paths]))
        print(f"| {sid} | {len(paths)} | {n_wp} | {np.median(cert):.2f} | {np.percentile(cert, 95):.2f} | "
              f"{np.median(samp):.2f} | {np.percentile(samp, 95):.2f} | {np.median(cert / samp):.1f}× | {differ} |",
              flush=True)


if __name__ == "__main__":
    main()
