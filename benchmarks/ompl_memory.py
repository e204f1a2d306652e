"""Does a long benchmark loop leak? Process memory (psutil RSS) of one planner over many queries.

Cycles through a scenario's test queries (a new seed each time), prints RSS every 20 queries,
and the growth from query 20 to the last (the acceptance bound: within 10 %)::

    .venv/bin/python benchmarks/ompl_memory.py --scenario sphere-v1 --space atlas --queries 200
"""
from __future__ import annotations

import argparse
import gc

import psutil
import torch

from cmpbench.registry import make_planner, make_scenario
from cmpbench.types import Budget


def rss_trace(scenario_id: str, planner_id: str, params: dict, n_queries: int, budget_s: float,
              every: int = 20) -> list[tuple[int, float]]:
    """[(queries done, RSS in MiB)] every ``every`` queries."""
    scenario = make_scenario(scenario_id)
    planner = make_planner(planner_id, **params)
    planner.setup(scenario, seed=0)
    queries = scenario.queries("test")
    proc = psutil.Process()
    trace = []
    for i in range(n_queries):
        planner.solve(queries[i % len(queries)].with_seed(i), Budget(budget_s))
        if (i + 1) % every == 0:
            gc.collect()
            trace.append((i + 1, proc.memory_info().rss / 2**20))
    return trace


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="sphere-v1")
    parser.add_argument("--planner", default="ompl-rrtconnect")
    parser.add_argument("--space", default="projected")
    parser.add_argument("--queries", type=int, default=200)
    parser.add_argument("--budget", type=float, default=10.0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    params = {"space": args.space} if args.planner.startswith("ompl") else {}
    trace = rss_trace(args.scenario, args.planner, params, args.queries, args.budget)
    print(f"{args.planner} {params} on {args.scenario}: RSS (MiB) after n queries")
    for n, rss in trace:
        print(f"  {n:5d}  {rss:8.1f}")
    base, last = trace[0][1], trace[-1][1]
    print(f"growth from query {trace[0][0]} to {trace[-1][0]}: {last - base:+.1f} MiB "
          f"({100 * (last - base) / base:+.1f} %; bound ±10 %)")


if __name__ == "__main__":
    main()
