"""Evaluate C-NTFields-family planners on a scenario's test queries, next to the paper.

For each planner and scenario: ``setup`` (loads the committed checkpoint), every test query
solved one at a time (timed) and all of them in one ``solve_batch`` call (per-query time =
batch time / n), every path judged by :func:`cmpbench.validator.validate`. Prints success
rate, planning time (median / mean), length and margin (successful paths), the checkpoint's
data-generation and training times, and the paper's reported values.

    .venv/bin/python benchmarks/cntfields_eval.py --scenario bunny-v1 --planner cntfields pntfields euclid-tangent
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from cmpbench import Budget, make_planner, make_scenario, validate

#: The paper's Tables (C-NTFields / P-NTFields rows): time s, length, margin, success %,
#: data generation s, training s (RTX 3090 GPU).
PAPER = {
    ("cntfields", "bunny-v1"): (0.06, 3.68, 0.06, 90, 3, 9000),
    ("pntfields", "bunny-v1"): (0.05, 3.79, 0.10, 79, 3, 28800),
    ("cntfields", "geometric-v1"): (0.09, 14.32, 0.02, 100, 3, 9000),
    ("cntfields", "geometric-obstacles-v1"): (0.12, 17.32, 0.11, 100, 3, 9000),
    ("cntfields", "cup-v1"): (0.14, 2.32, 0.04, 92, 600, 16200),
    ("cntfields", "door-v1"): (0.05, 1.32, 0.05, 100, 600, 16200),
}


def evaluate(planner_id: str, scenario_id: str, budget_s: float, limit: int | None = None, split: str = "test",
             checkpoint: str | None = None) -> dict:
    sc = make_scenario(scenario_id)
    planner = make_planner(planner_id, **({"checkpoint": checkpoint} if checkpoint and planner_id != "euclid-tangent" else {}))
    planner.setup(sc, seed=0)
    queries = sc.queries(split)[:limit]
    budget = Budget(time_s=budget_s)
    planner.solve(queries[0], budget)   # warm-up (allocations), not counted
    times, vals = [], []
    for q in queries:
        t0 = time.perf_counter()
        res = planner.solve(q, budget)
        times.append(time.perf_counter() - t0)
        vals.append(validate(sc, q, res.waypoints, res.claimed_solved))
    t0 = time.perf_counter()
    batch = planner.solve_batch(queries, Budget(time_s=budget_s * len(queries)))
    batch_s = time.perf_counter() - t0
    batch_ok = [validate(sc, q, r.waypoints, r.claimed_solved).status == "success" for q, r in zip(queries, batch)]
    ok = [v for v in vals if v.status == "success"]
    info = getattr(planner, "checkpoint_info", {})
    return {"planner": planner_id, "scenario": scenario_id, "n": len(queries),
            "success": len(ok) / len(queries), "batch_success": float(np.mean(batch_ok)),
            "time_median": statistics.median(times), "time_mean": statistics.fmean(times),
            "time_ok_mean": statistics.fmean(t for t, v in zip(times, vals) if v.status == "success") if ok else float("nan"),
            "batch_per_query": batch_s / len(queries),
            "length": (np.mean([v.length for v in ok]), np.std([v.length for v in ok])) if ok else (np.nan, np.nan),
            "margin": (np.mean([v.margin for v in ok]), np.std([v.margin for v in ok])) if ok else (np.nan, np.nan),
            "failures": _count(v.reason.split(":")[0][:40] for v in vals if v.status != "success"),
            "data_s": info.get("data_generation_s", 0.0), "train_s": info.get("training_s", 0.0),
            "paper_queries": {q.id: (v.status, v.length, t) for q, v, t in zip(queries, vals, times) if q.id.startswith("paper")}}


def _count(items) -> dict:
    out: dict = {}
    for item in items:
        key = "in collision" if "collision" in item else item
        out[key] = out.get(key, 0) + 1
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", nargs="+", required=True)
    ap.add_argument("--planner", nargs="+", default=["cntfields", "euclid-tangent"])
    ap.add_argument("--budget", type=float, default=10.0, help="seconds per query")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--limit", type=int, help="only the first LIMIT queries (printed n says how many ran)")
    ap.add_argument("--split", default="test", help="query split (train: what a recipe is chosen on)")
    ap.add_argument("--checkpoint", help="evaluate this checkpoint file instead of the committed one")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print(f"split {args.split}; threads {args.threads}; times in s; length/margin over successful paths (mean ± std)")
    for sid in args.scenario:
        for pid in args.planner:
            r = evaluate(pid, sid, args.budget, args.limit, args.split, args.checkpoint)
            print(f"{pid:15s} {sid:23s} n={r['n']:3d} sr {100 * r['success']:5.1f}% (batch {100 * r['batch_success']:5.1f}%)  "
                  f"time median {r['time_median']:.4f} mean {r['time_mean']:.4f} (successes {r['time_ok_mean']:.4f}) "
                  f"batch/query {r['batch_per_query']:.4f}  length {r['length'][0]:.3f}±{r['length'][1]:.3f}  "
                  f"margin {r['margin'][0]:.4f}±{r['margin'][1]:.4f}  data {r['data_s']:.1f} s train {r['train_s']:.0f} s  "
                  f"failures {r['failures']}")
            for qid, (status, length, t) in r["paper_queries"].items():
                print(f"{'':15s} query {qid} (the paper's): {status}, length {length:.2f}, time {t:.4f} s")
            paper = PAPER.get((pid, sid))
            if paper:
                print(f"{'  paper':15s} {sid:23s} sr {paper[3]:5.1f}%  time mean {paper[0]:.2f} (GPU)  length {paper[1]:.2f}  "
                      f"margin {paper[2]:.2f}  data {paper[4]} s train {paper[5]} s")


if __name__ == "__main__":
    main()
