"""Harness overhead per query: runner + validator, measured with a planner that returns at once.

Runs `straight-projection` (sub-millisecond solves) over sphere-v1's test queries for several
repetitions in one shard each, and splits the wall time into planning (Σ time_s), validation
(Σ validate_s), worker start-up and the rest (IPC, row writing with fsync, bookkeeping).

    python benchmarks/harness_overhead.py [--repetitions 10] [--threads 1]
"""
from __future__ import annotations

import argparse
import tempfile
import time

import pandas as pd

from cmpbench.execution import run_suite
from cmpbench.suite import parse_suite


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repetitions", type=int, default=10)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    suite = parse_suite({"name": "overhead", "threads": args.threads, "budget_s": 5, "scenarios": ["sphere-v1"],
                         "planners": [{"id": "straight-projection", "repetitions": args.repetitions}]})
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        run_suite(suite, out, progress=False)
        wall = time.perf_counter() - t0
        runs = pd.read_csv(f"{out}/runs.csv")
    n, shards = len(runs), args.repetitions
    plan, check = runs["time_s"].sum(), runs["validate_s"].sum()
    starts = runs.groupby("repetition")["worker_start_s"].first().sum()
    rest = wall - plan - check - starts
    print(f"{n} queries in {shards} shards (one worker process each), wall {wall:.2f} s")
    print(f"  planning (sum time_s)            {plan:7.3f} s  {1e3 * plan / n:7.2f} ms/query")
    print(f"  validation (sum validate_s)      {check:7.3f} s  {1e3 * check / n:7.2f} ms/query")
    print(f"  worker start-up ({shards} starts)       {starts:7.3f} s  {1e3 * starts / shards:7.1f} ms/start")
    print(f"  runner rest (IPC, flushed rows)  {rest:7.3f} s  {1e3 * rest / n:7.2f} ms/query")
    print(f"harness overhead per query (runner + validator, start-up amortised): {1e3 * (wall - plan) / n:.2f} ms")


if __name__ == "__main__":
    main()
