"""CoMPNetX against projected RRT-Connect on the same test queries, in the same run.

For each scenario: load the committed compnetx checkpoint, plan the first ``--queries`` test
queries with both planners (query ``i`` seeded ``i``, the same budget), judge every path with
``cmpbench.validator.validate`` and print success rate, planning time and path length; then the
checkpoint's data-generation and training times, beside the paper's (``--paper-costs``: the
CSV of the paper's reported costs, columns planner, scenario_group, data_generation_s,
training_s). Failures count in the success rate; time and length are over successful runs.

    python benchmarks/compnetx_eval.py --scenarios geometric-v1 cup-v1 --queries 30 --budget 10
"""
from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

import numpy as np
import torch

from cmpbench import Budget, make_planner, make_scenario, validate
from cmpbench.planners.compnetx.training import default_checkpoint_path

GROUPS = {"geometric-v1": "geometric", "geometric-obstacles-v1": "geometric", "cup-v1": "manipulator",
          "door-v1": "manipulator", "bunny-v1": "bunny"}


def evaluate(planner_id: str, params: dict, scenario, queries, budget_s: float) -> list[dict]:
    planner = make_planner(planner_id, **params)
    t0 = time.perf_counter()
    planner.setup(scenario, seed=0, device="cpu")
    setup_s = time.perf_counter() - t0
    leaked = planner.training_query_ids() & {q.id for q in queries}
    if leaked:
        raise SystemExit(f"{planner_id} was trained on test queries {sorted(leaked)}")
    rows = []
    for i, query in enumerate(queries):
        t0 = time.perf_counter()
        result = planner.solve(query.with_seed(i), Budget(time_s=budget_s))
        elapsed = time.perf_counter() - t0
        check = validate(scenario, query, result.waypoints, result.claimed_solved)
        rows.append({"planner": planner_id, "uniform_probability": params.get("uniform_probability", ""), "scenario": scenario.id, "query": query.id,
                     "status": check.status, "reason": check.reason, "time_s": elapsed, "setup_s": setup_s,
                     "length": check.length, "margin": check.margin})
    return rows


def summary(rows: list[dict]) -> str:
    ok = [r for r in rows if r["status"] == "success"]
    line = f"success {len(ok)}/{len(rows)} ({100 * len(ok) / len(rows):.0f} %)"
    if ok:
        t = np.array([r["time_s"] for r in ok])
        length = np.array([r["length"] for r in ok])
        margin = np.array([r["margin"] for r in ok])
        line += (f" | time_s {t.mean():.3f} ± {t.std():.3f} (median {np.median(t):.3f}) | "
                 f"length {length.mean():.3f} ± {length.std():.3f} | margin {margin.mean():.2e}")
    failed = [r["time_s"] for r in rows if r["status"] != "success"]
    if failed:
        line += f" | failed runs: mean time_s {np.mean(failed):.2f}"
    return line


def paper_costs(path: str | None) -> dict[str, dict]:
    if not path:
        return {}
    with open(path, newline="") as fh:
        return {r["scenario_group"]: r for r in csv.DictReader(fh) if r["planner"] == "CoMPNetX"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenarios", nargs="+", default=["geometric-v1", "geometric-obstacles-v1", "cup-v1", "door-v1"])
    parser.add_argument("--queries", type=int, default=30, help="first N test queries of each scenario")
    parser.add_argument("--budget", type=float, default=10.0, help="time budget per query (s)")
    parser.add_argument("--paper-costs", help="CSV of the paper's data-generation and training times")
    parser.add_argument("--checkpoint-dir", help="read <scenario>.pt from here instead of the committed checkpoints")
    parser.add_argument("--ablate-network", action="store_true",
                        help="also run compnetx with uniform samples only (uniform_probability=1): what the network adds")
    parser.add_argument("--csv", help="write one row per (planner, query) here")
    args = parser.parse_args()
    torch.set_num_threads(1)
    costs = paper_costs(args.paper_costs)
    all_rows = []
    for sid in args.scenarios:
        scenario = make_scenario(sid)
        queries = scenario.queries("test")[:args.queries]
        print(f"== {sid}: {len(queries)} test queries, budget {args.budget} s, 1 thread", flush=True)
        checkpoint = Path(args.checkpoint_dir) / f"{sid}.pt" if args.checkpoint_dir else default_checkpoint_path(sid)
        configs = [("compnetx", {"checkpoint": str(checkpoint)})]
        if args.ablate_network:
            configs.append(("compnetx", {"checkpoint": str(checkpoint), "uniform_probability": 1.0}))
        configs.append(("ompl-rrtconnect", {"space": "projected"}))
        for planner_id, params in configs:
            rows = evaluate(planner_id, params, scenario, queries, args.budget)
            all_rows += rows
            label = planner_id + (" (uniform only)" if params.get("uniform_probability") == 1.0 else "")
            print(f"  {label:26s} {summary(rows)}", flush=True)
        meta = json.loads(checkpoint.with_suffix(".json").read_text())
        paper = costs.get(GROUPS.get(sid, ""), {})
        print(f"  compnetx costs: data generation {meta['expert']['generation_s']:.0f} s "
              f"({meta['expert']['n_paths']} paths of {meta['expert']['n_queries']} queries), "
              f"training {meta['training']['training_s']:.0f} s ({meta['training']['epochs_run']} epochs)"
              + (f" | paper: {paper['data_generation_s']} s, {paper['training_s']} s" if paper else ""), flush=True)
    if args.csv:
        with open(args.csv, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(all_rows[0]))
            writer.writeheader()
            writer.writerows(all_rows)


if __name__ == "__main__":
    main()
