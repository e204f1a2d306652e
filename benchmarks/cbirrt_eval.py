"""CBiRRT on a scenario's queries: success, time to the first solution and after shortcutting,
path length before and after, every path judged by ``cmpbench.validator.validate``.

Each query runs ``--seeds`` times (query ``i``, repetition ``r`` seeded ``1000 r + i``) under the
same budget; failures count in the success rate, times and lengths are over successful runs.
Parameters are chosen on ``--split train``; ``--split test`` (or ``--query paper-0``) reports.

    python benchmarks/cbirrt_eval.py cup-v1 --split train --limit 20
    python benchmarks/cbirrt_eval.py geometric-v1 --query paper-0 --seeds 10 --param shortcut_iterations=100
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
from tqdm import tqdm

from cmpbench import Budget, make_planner, make_scenario, validate


def run(scenario_id: str, split: str, query_id: str | None, limit: int | None, seeds: int, budget_s: float,
        params: dict) -> list[dict]:
    sc = make_scenario(scenario_id)
    queries = sc.queries(split)
    if query_id is not None:
        queries = [q for q in queries if q.id == query_id]
        if not queries:
            raise SystemExit(f"{scenario_id} has no {split} query {query_id!r}")
    queries = queries[:limit]
    planner = make_planner("cbirrt", **params)
    planner.setup(sc, seed=0)
    rows = []
    runs = [(r, i, q) for r in range(seeds) for i, q in enumerate(queries)]
    for r, i, q in tqdm(runs, desc=f"cbirrt on {scenario_id}", leave=False):
        query = q.with_seed(1000 * r + i)
        t0 = time.perf_counter()
        try:   # as the runner does: an exception is a crash of this run, not of the benchmark
            res = planner.solve(query, Budget(time_s=budget_s))
        except Exception as err:  # noqa: BLE001
            reason = f"{type(err).__name__}: {err}"[:160]
            rows.append({"query": q.id, "seed": query.seed, "status": "crash", "reason": reason})
            continue
        elapsed = time.perf_counter() - t0
        check = validate(sc, query, res.waypoints, res.claimed_solved)
        rows.append({"query": q.id, "seed": query.seed, "status": check.status, "reason": check.reason,
                     "time_s": elapsed, "length": check.length,
                     "first_solution_s": res.extras.get("first_solution_s", np.nan),
                     "first_solution_length": res.extras.get("first_solution_length", np.nan),
                     "shortcuts": res.extras.get("shortcuts", 0), "segment_s": res.extras.get("segment_s", np.nan)})
    return rows


def summary(rows: list[dict]) -> dict:
    ok = [r for r in rows if r["status"] == "success"]

    def stat(key):
        v = np.array([r[key] for r in ok], dtype=float)
        return (float(v.mean()), float(v.std())) if len(v) else (np.nan, np.nan)
    return {"runs": len(rows), "success": len(ok), "success_rate": len(ok) / max(1, len(rows)),
            "time_s": stat("time_s"), "first_solution_s": stat("first_solution_s"), "length": stat("length"),
            "first_solution_length": stat("first_solution_length"), "segment_s": stat("segment_s"),
            "failures": sorted({f"{r['query']}: {r['status']} {r['reason']}"
                                for r in rows if r["status"] != "success"})}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--split", default="train", choices=("train", "test", "warmup"))
    ap.add_argument("--query", help="only this query id (e.g. paper-0)")
    ap.add_argument("--limit", type=int, help="first N queries")
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--budget", type=float, default=20.0)
    ap.add_argument("--param", action="append", default=[], help="planner parameter name=value (repeatable)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    split = "test" if args.query and args.split == "train" else args.split
    params = {k: json.loads(v) for k, v in (p.split("=", 1) for p in args.param)}
    out = summary(run(args.scenario, split, args.query, args.limit, args.seeds, args.budget, params))
    (t, ts), (ft, fts) = out["time_s"], out["first_solution_s"]
    (ln, lns), (fl, fls) = out["length"], out["first_solution_length"]
    print(f"cbirrt {params} on {args.scenario} {split}{' ' + args.query if args.query else ''}: "
          f"{out['success']}/{out['runs']} ({100 * out['success_rate']:.0f} %), "
          f"time {t:.3f} ± {ts:.3f} s (first solution {ft:.3f} ± {fts:.3f} s; "
          f"segment checks {out['segment_s'][0]:.3f} s), "
          f"length {ln:.2f} ± {lns:.2f} (first solution {fl:.2f} ± {fls:.2f})")
    for line in out["failures"]:
        print("  failed:", line)


if __name__ == "__main__":
    main()
