"""Success rate and time of OMPL's constrained spaces (and the heat method) per scenario.

Loops over scenarios × {projected, atlas, tangent-bundle} RRT-Connect (plus ``heat-method``
where the scenario is a mesh), solves each test query under the budget, judges every path with
:func:`cmpbench.validator.validate`, and prints one row per cell: success rate, median and
IQR of solve time over all queries (failures count with the time they used), median time of
successes, mean length of successes, setup time. Scenarios that are not available (not
registered or without a query file) are listed and skipped::

    .venv/bin/python benchmarks/ompl_spaces.py --budget 10 --limit cup-v1=10 door-v1=10
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from cmpbench.registry import make_planner, make_scenario
from cmpbench.types import Budget, CmpbenchError
from cmpbench.validator import validate

SCENARIOS = ("bunny-v1", "geometric-v1", "geometric-obstacles-v1", "cup-v1", "door-v1")
CONFIGS = (("ompl-rrtconnect", {"space": "projected"}), ("ompl-rrtconnect", {"space": "atlas"}),
           ("ompl-rrtconnect", {"space": "tangent-bundle"}), ("heat-method", {}))


def run_cell(scenario, planner_id: str, params: dict, queries, budget_s: float) -> dict | None:
    planner = make_planner(planner_id, **params)
    ok, _ = planner.supports(scenario)
    if not ok:
        return None
    t0 = time.perf_counter()
    planner.setup(scenario, seed=0)
    setup_s = time.perf_counter() - t0
    times, success, lengths, statuses = [], [], [], {}
    for i, query in enumerate(queries):
        query = query.with_seed(i)
        t0 = time.perf_counter()
        result = planner.solve(query, Budget(budget_s))
        times.append(time.perf_counter() - t0)
        v = validate(scenario, query, result.waypoints, result.claimed_solved)
        success.append(v.status == "success")
        statuses[v.status] = statuses.get(v.status, 0) + 1
        if success[-1]:
            lengths.append(v.length)
    times, success = np.array(times), np.array(success)
    q1, med, q3 = np.percentile(times, [25, 50, 75])
    return {"n": len(queries), "sr": 100 * success.mean(), "median": med, "iqr": (q1, q3),
            "median_ok": float(np.median(times[success])) if success.any() else float("nan"),
            "length": float(np.mean(lengths)) if lengths else float("nan"), "setup": setup_s, "statuses": statuses}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    parser.add_argument("--budget", type=float, default=10.0, help="seconds per query")
    parser.add_argument("--n", type=int, default=None, help="first n test queries per scenario (default: all)")
    parser.add_argument("--limit", nargs="*", default=[], metavar="SCENARIO=N",
                        help="first N test queries of SCENARIO (overrides --n), e.g. cup-v1=10")
    args = parser.parse_args()
    torch.set_num_threads(1)
    limits = {k: int(v) for k, v in (item.split("=") for item in args.limit)}
    print(f"budget {args.budget} s per query; times in s; 1 torch thread")
    print(f"{'scenario':24s} {'planner':30s} {'n':>4s} {'sr %':>6s} {'median':>8s} {'IQR':>17s} "
          f"{'med ok':>8s} {'length':>7s} {'setup':>7s}  statuses")
    for sid in args.scenarios:
        try:
            scenario = make_scenario(sid)
            queries = scenario.queries("test")[: limits.get(sid, args.n)]
        except (ImportError, CmpbenchError) as err:
            print(f"{sid:24s} not available: {err}")
            continue
        for planner_id, params in CONFIGS:
            cell = run_cell(scenario, planner_id, params, queries, args.budget)
            if cell is None:
                continue
            name = planner_id + (f" {params['space']}" if params else "")
            print(f"{sid:24s} {name:30s} {cell['n']:4d} {cell['sr']:6.1f} {cell['median']:8.3f} "
                  f"[{cell['iqr'][0]:7.3f}, {cell['iqr'][1]:7.3f}] {cell['median_ok']:8.3f} {cell['length']:7.2f} "
                  f"{cell['setup']:7.3f}  {cell['statuses']}", flush=True)


if __name__ == "__main__":
    main()
