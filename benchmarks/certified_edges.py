"""Re-run the published rows that lost a path to an unproven edge, with certified edges.

OMPL's discrete motion validator checks states ``delta`` apart (and not the state a motion ends
in), and ``compnetx``'s sampled chord check checks states ``resolution`` apart; the judge
certifies every straight segment of a path, so some of their published paths were
``invalid_path``: a segment cuts an obstacle's corner between two checked states. This script
takes those rows from a results directory's ``runs.csv`` (``status == invalid_path``, the
chosen planners, scenarios and splits), plans each exact (query, seed) again with the same
budget and the planner's certified edge check (OMPL ``motion_validator=certified``,
``compnetx`` ``edge_check=certified``), judges the path with the validator and prints how each
ended (on the runner's waypoint grid, :mod:`cmpbench.grid`). With ``--both`` it first re-runs the published configuration too (which should
reproduce ``invalid_path``), to show the change comes from the edge check.

    python benchmarks/certified_edges.py results/paper --scenarios geometric-obstacles-v1 cup-v1 \\
        --splits test --out build/certified_edges.csv
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import time
from collections import Counter
from pathlib import Path

import torch
from tqdm import tqdm

from cmpbench import Budget, make_planner, make_scenario
from cmpbench.validator import judge_on_grid

#: The parameter that switches each planner to certified edges, and its published value.
CERTIFIED = {"ompl-rrtconnect": {"motion_validator": "certified"}, "compnetx": {"edge_check": "certified"}}
PUBLISHED = {"ompl-rrtconnect": {"motion_validator": "discrete"}, "compnetx": {"edge_check": "sampled"}}


def lost_rows(results: Path, planners: list[str], scenarios: list[str], splits: list[str]) -> list[dict]:
    with open(results / "runs.csv", newline="") as f:
        return [r for r in csv.DictReader(f) if r["status"] == "invalid_path" and r["planner"] in planners
                and r["scenario"] in scenarios and r["split"] in splits]


def rerun(rows: list[dict], *, both: bool) -> list[dict]:
    out, planners, scenarios = [], {}, {}
    for row in tqdm(rows, desc="rows", unit="row"):
        sid, pid = row["scenario"], row["planner"]
        if sid not in scenarios:
            scenarios[sid] = (make_scenario(sid), make_scenario(sid))   # the planner's and the judge's
        planner_sc, judge = scenarios[sid]
        query = next(q for q in judge.queries(row["split"]) if q.id == row["query_id"]).with_seed(int(row["seed"]))
        params = json.loads(row["params"] or "{}")
        variants = ([("published", {**params, **PUBLISHED[pid]})] if both else []) + \
            [("certified", {**params, **CERTIFIED[pid]})]
        for name, p in variants:
            key = (pid, json.dumps(p, sort_keys=True), sid)
            if key not in planners:
                planners[key] = make_planner(pid, **p)
                planners[key].setup(planner_sc, seed=0)
            t0 = time.perf_counter()
            result = planners[key].solve(query, Budget(time_s=float(row["budget_s"])))
            time_s = time.perf_counter() - t0
            _, verdict = judge_on_grid(judge, query, result.waypoints, result.claimed_solved)   # as the runner judges
            status = verdict.status if time_s <= float(row["budget_s"]) else "timeout"
            out.append({"config": row["config"], "scenario": sid, "split": row["split"], "query_id": row["query_id"],
                        "seed": row["seed"], "published_reason": row["reason"], "variant": name, "status": status,
                        "reason": result.extras.get("reason", "") if verdict.status == "no_solution" else verdict.reason,
                        "time_s": round(time_s, 3),
                        "length": verdict.length})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", type=Path)
    ap.add_argument("--planners", nargs="+", default=list(CERTIFIED))
    ap.add_argument("--scenarios", nargs="+", default=["geometric-obstacles-v1", "cup-v1"])
    ap.add_argument("--splits", nargs="+", default=["test"])
    ap.add_argument("--both", action="store_true", help="also re-run the published configuration")
    ap.add_argument("--out", type=Path, help="write the rows as CSV")
    args = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    torch.set_num_threads(1)
    rows = rerun(lost_rows(args.results, args.planners, args.scenarios, args.splits), both=args.both)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        with open(args.out, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    counts = Counter((r["config"], r["scenario"], r["split"], r["variant"], r["status"]) for r in rows)
    for (config, sid, split, variant, status), n in sorted(counts.items()):
        print(f"{config:40s} {sid:24s} {split:5s} {variant:10s} {status:14s} {n}")
    edges = [r for r in rows if r["variant"] == "certified" and r["status"] == "invalid_path"]
    print(f"certified rows still invalid_path: {len(edges)}")
    for r in edges:
        print(f"  {r['config']} {r['scenario']} {r['query_id']} seed {r['seed']}: {r['reason']}")


if __name__ == "__main__":
    main()
