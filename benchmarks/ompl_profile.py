"""Where OMPL's time goes: Python callbacks (constraint, Jacobian, projection, validity) against
OMPL's native code, for projected RRT-Connect on one scenario's test queries.

Runs the queries under cProfile, attributes the cumulative time of each callback, and repeats
the run with OMPL's native Newton projection instead of the scenario's own ``project``
(where the scenario has one), so the two can be compared in one run::

    .venv/bin/python benchmarks/ompl_profile.py geometric-v1 --space projected
"""
from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import numpy as np
import torch

import cmpbench.planners.ompl_constrained as oc
from cmpbench.registry import make_planner, make_scenario
from cmpbench.types import Budget
from cmpbench.validator import validate

CALLBACKS = {"function": "F(q) (constraint rows)", "jacobian": "∂F/∂q", "project": "scenario's project",
             "check": "validity (is_valid)"}


def run(scenario, space: str, n: int, budget_s: float, closed_form: bool):
    planner = make_planner("ompl-rrtconnect", space=space, projection="scenario" if closed_form else "ompl")
    planner.setup(scenario, seed=0)
    queries = [q.with_seed(i) for i, q in enumerate(scenario.queries("test")[:n])]
    profile = cProfile.Profile()
    ok, t_solve = 0, 0.0
    for q in queries:
        t0 = time.perf_counter()
        profile.enable()
        result = planner.solve(q, Budget(budget_s))
        profile.disable()
        t_solve += time.perf_counter() - t0
        ok += validate(scenario, q, result.waypoints, result.claimed_solved).status == "success"
    stats = pstats.Stats(profile)
    per_callback = {name: 0.0 for name in CALLBACKS}
    calls = {name: 0 for name in CALLBACKS}
    for (file, _, func), (_, ncalls, _, cumtime, _) in stats.stats.items():
        if file.endswith("ompl_constrained.py") and func in CALLBACKS:
            per_callback[func] += cumtime
            calls[func] += ncalls
    return ok, len(queries), t_solve, per_callback, calls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenario", nargs="?", default="geometric-v1")
    parser.add_argument("--space", default="projected", choices=oc.SPACES)
    parser.add_argument("--n", type=int, default=10, help="test queries to run")
    parser.add_argument("--budget", type=float, default=10.0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    scenario = make_scenario(args.scenario)
    variants = [True, False] if oc._has_own_project(scenario) or hasattr(scenario, "stages") else [False]
    for closed_form in variants:
        ok, n, total, per_cb, calls = run(scenario, args.space, args.n, args.budget, closed_form)
        label = "scenario's own project" if closed_form else "OMPL's native Newton projection"
        print(f"\n{args.scenario}, {args.space} RRT-Connect, {label}: {ok}/{n} solved, "
              f"solve time {total:.3f} s (profiled; cProfile adds overhead to Python calls)")
        py = sum(per_cb.values())
        for name, desc in CALLBACKS.items():
            if calls[name]:
                print(f"  {desc:28s} {calls[name]:8d} calls  {per_cb[name]:7.3f} s  "
                      f"{1e6 * per_cb[name] / calls[name]:7.1f} µs/call  {100 * per_cb[name] / total:5.1f} %")
        print(f"  {'Python callbacks, total':28s} {'':8s}        {py:7.3f} s  {'':14s}  {100 * py / total:5.1f} %")
        print(f"  {'OMPL native + adapter':28s} {'':8s}        {total - py:7.3f} s  {'':14s}  "
              f"{100 * (total - py) / total:5.1f} %")


if __name__ == "__main__":
    main()
