"""OMPL's RRT-Connect on query ``ompl-0`` (or ``--query``) of ``chain-l5-w2-e1-v1``, run two ways
over the same seeds: directly on the formulation of OMPL's ``ConstrainedPlanningImplicitChain`` demo (its
constraint and validity checker ported row by row in ``tests/test_implicit_chain.py``, the
checker compiled with numba as the scenario's own one-state test is, its
projected space and settings: delta 0.05, lambda 2, tolerance 1e-4, the demo's bounds), and
through cmpbench (``ompl-rrtconnect[space=projected]``, every path judged by the validator).
The two success rates should agree within sampling noise (the issue's goal: 10 points over 20
seeds); the direct runs' paths are also judged by cmpbench's validator, which shows whether
the demo's own success would pass the benchmark::

    nice .venv/bin/python benchmarks/chain_ompl_crosscheck.py --seeds 20 --budget 30
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numba
import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou
from tqdm import tqdm

from cmpbench.registry import make_planner, make_scenario
from cmpbench.types import Budget
from cmpbench.validator import validate

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from test_implicit_chain import DemoChain, demo_chain_valid  # noqa: E402  (the demo's port lives with its test)

SCENARIO = "chain-l5-w2-e1-v1"
#: The demo's validity test compiled as it is (its C++ runs compiled; the scenario's one-state
#: test is compiled too), so that both sides spend about the same time per state.
demo_valid = numba.njit(demo_chain_valid)


def direct(sc, query, seed: int, budget_s: float) -> tuple[bool, np.ndarray | None, float]:
    """The demo's problem built with OMPL's bindings alone: ``(OMPL solved, path, seconds)``."""
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(seed + 1)
    ou.setLogLevel(ou.LOG_WARN)
    links, walls = sc.links, sc.n_walls
    constraint = DemoChain(links, 1)
    constraint.setTolerance(1e-4)          # the demo's defaults (om::CONSTRAINT_PROJECTION_TOLERANCE, ...)
    constraint.setMaxIterations(50)
    space = ob.RealVectorStateSpace(3 * links)
    bounds = ob.RealVectorBounds(3 * links)
    for i in range(links):
        for k in range(3):
            bounds.setLow(3 * i + k, -i - 1.0)
            bounds.setHigh(3 * i + k, i + 1.0)
    space.setBounds(bounds)
    css = ob.ProjectedStateSpace(space, constraint)
    csi = ob.ConstrainedSpaceInformation(css)
    css.setDelta(0.05)
    css.setLambda(2.0)
    ss = og.SimpleSetup(csi)
    buf = np.empty(3 * links)

    def valid(state) -> bool:
        for i in range(3 * links):
            buf[i] = state[i]
        return demo_valid(buf, links, walls)

    ss.setStateValidityChecker(valid)
    start, goal = css.allocState(), css.allocState()
    start.copy(query.start.tolist())
    goal.copy(query.goal.tolist())
    ss.setStartAndGoalStates(start, goal)
    ss.setPlanner(og.RRTConnect(csi))
    ss.setup()
    ou.setLogLevel(level)
    t0 = time.perf_counter()
    ss.solve(budget_s)
    seconds = time.perf_counter() - t0
    if not ss.haveExactSolutionPath():
        return False, None, seconds
    path = ss.getSolutionPath()
    path.interpolate()
    return True, np.array([[s[i] for i in range(3 * links)] for s in path.getStates()]), seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--budget", type=float, default=30.0, help="seconds per run")
    parser.add_argument("--query", default="ompl-0", help="test query id (ompl-0 is the demo's own)")
    args = parser.parse_args()
    sc = make_scenario(SCENARIO)
    query = next(q for q in sc.queries("test") if q.id == args.query)
    planner = make_planner("ompl-rrtconnect", space="projected")
    planner.setup(sc, seed=0)
    rows = []
    for seed in tqdm(range(args.seeds), desc="seeds"):
        solved, path, t_direct = direct(sc, query, seed, args.budget)
        judged = solved and validate(sc, query, path, True).status == "success"
        t0 = time.perf_counter()
        result = planner.solve(query.with_seed(seed), Budget(args.budget))
        t_ours = time.perf_counter() - t0
        ours = validate(sc, query, result.waypoints, result.claimed_solved).status == "success"
        rows.append((solved, judged, ours, t_direct, t_ours))
    rows = np.array(rows, dtype=float)
    n = len(rows)
    print(f"{SCENARIO} {query.id}, RRT-Connect on the projected space, {n} seeds, {args.budget:g} s each")
    print(f"  direct (the demo's formulation, OMPL's own success): {100 * rows[:, 0].mean():.0f} %  "
          f"median {np.median(rows[:, 3]):.1f} s")
    print(f"  direct, paths judged by cmpbench's validator:        {100 * rows[:, 1].mean():.0f} %")
    print(f"  through cmpbench (ompl-rrtconnect, validator):       {100 * rows[:, 2].mean():.0f} %  "
          f"median {np.median(rows[:, 4]):.1f} s")
    print(f"  difference (direct − cmpbench): {100 * (rows[:, 0].mean() - rows[:, 2].mean()):+.0f} points")


if __name__ == "__main__":
    main()
