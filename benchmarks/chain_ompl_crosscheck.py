"""OMPL's RRT-Connect on query ``ompl-0`` (or ``--query``) of ``chain-l5-w2-e1-v1``, run directly
on the formulation of OMPL's ``ConstrainedPlanningImplicitChain`` demo and through cmpbench, over
the same seeds and the same *number of RRT-Connect iterations*::

    nice .venv/bin/python benchmarks/chain_ompl_crosscheck.py --seeds 20 --iterations 400

Three runs per seed, each ended by the iteration cap (and a time limit far above what the cap
takes), so that none is judged by how fast its callbacks are — a time budget compares callback
speed, not problems, and the demo's C++ calls compiled code where these bindings call Python:

* **direct**: OMPL's bindings alone on the demo's problem — its ``ChainConstraint`` rows,
  Jacobian and ``isValid`` (with its ``Wall`` class) ported and compiled with numba (as its C++
  is compiled), OMPL's own Newton projection, its bounds, start and goal, its settings (delta
  0.05, lambda 2, tolerance 1e-4, 50 projection steps, RRT-Connect's default range) and its goal
  state (held as ``GoalStates``, as the adapter holds it; the demo's ``GoalState`` is the same
  goal with another sampling stream). Success is OMPL's exact solution; the path is also judged
  by cmpbench's validator.
* **cmpbench, OMPL's Newton**: ``ompl-rrtconnect[space=projected, projection=ompl]`` — the
  scenario's rows and validity test behind the adapter, the same projection loop. OMPL seeds
  its generators alike on both sides (``RNG.setSeed(seed + 1)``), so where the two formulations
  compute the same numbers the two runs are the same run: agreement per seed is the check.
* **cmpbench, its default**: ``ompl-rrtconnect[space=projected]``, the scenario's compiled
  projection (the same iteration, other rounding, so the same statistics, not the same runs).

cmpbench's successes are the validator's (``validate``), never the planner's claim.
"""
from __future__ import annotations

import argparse
import math
import time

import numba
import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou
from tqdm import tqdm

from cmpbench.registry import make_planner, make_scenario
from cmpbench.types import Budget
from cmpbench.validator import validate

SCENARIO = "chain-l5-w2-e1-v1"
JOINT_RADIUS, WALL_WIDTH = 0.2, 0.5


@numba.njit(cache=True)
def demo_function(x, links, out):
    """``ChainConstraint::function`` with one extra equation (the sphere of radius links − 2)."""
    prev = np.zeros(3)
    for i in range(links):
        d = prev - x[3 * i:3 * i + 3]
        out[i] = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) - 1.0
        prev = x[3 * i:3 * i + 3]
    e = x[3 * links - 3:]
    out[links] = np.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]) - (links - 2)


@numba.njit(cache=True)
def demo_jacobian(x, links, out):
    """``ChainConstraint::jacobian`` (one extra equation): row ``i`` is the unit link vector at
    ball ``i`` and its negative at ball ``i − 1``; the sphere row is the end ball's unit vector."""
    out[:] = 0.0
    prev = np.zeros(3)
    for i in range(links):
        d = x[3 * i:3 * i + 3] - prev
        n = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        n = n if n > 0 else 1.0                  # Eigen's normalized() leaves a zero vector as it is
        for a in range(3):
            out[i, 3 * i + a] = d[a] / n
            if i > 0:
                out[i, 3 * i - 3 + a] = -(d[a] / n)
        prev = x[3 * i:3 * i + 3]
    e = x[3 * links - 3:]
    n = np.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    n = n if n > 0 else 1.0
    for a in range(3):
        out[links, 3 * links - 3 + a] = e[a] / n


@numba.njit(cache=True)
def demo_valid(x, links, walls):
    """``ChainConstraint::isValid`` with its ``Wall`` class: the ground, the walls for balls at
    ``‖p‖ ≥ r − 0.2`` (wall ``w`` at ``−r + (w + 1)·2r/(walls + 1)``, half thickness ``r/8 + 0.2``,
    open where ``z ≤ 0.7`` on the side ``y < 0`` for even ``w``, ``y > 0`` for odd), the origin cube
    and the ball–ball cubes (Chebyshev distance < 0.2)."""
    radius = links - 2.0
    step = 2 * radius / (walls + 1)
    for i in range(links):
        px, py, pz = x[3 * i], x[3 * i + 1], x[3 * i + 2]
        if pz < 0:
            return False
        if np.sqrt(px * px + py * py + pz * pz) >= radius - JOINT_RADIUS:
            for w in range(walls):
                offset, thick = -radius + step * (w + 1), radius / 8 + JOINT_RADIUS
                if offset - thick <= px <= offset + thick:
                    gap = pz <= WALL_WIDTH + JOINT_RADIUS and ((w % 2 == 0 and py < 0) or (w % 2 == 1 and py > 0))
                    if not gap:
                        return False
    for i in range(links - 1):
        if max(abs(x[3 * i]), abs(x[3 * i + 1]), abs(x[3 * i + 2])) < JOINT_RADIUS:
            return False
        for j in range(i + 1, links):
            if max(abs(x[3 * i] - x[3 * j]), abs(x[3 * i + 1] - x[3 * j + 1]),
                   abs(x[3 * i + 2] - x[3 * j + 2])) < JOINT_RADIUS:
                return False
    return True


class DemoChain(ob.Constraint):
    """The demo's constraint, its rows and Jacobian compiled; OMPL projects with its Newton loop."""

    def __init__(self, links: int) -> None:
        super().__init__(3 * links, links + 1)
        self.links = links
        self.calls = {"function": 0, "jacobian": 0}

    def function(self, x, out):
        self.calls["function"] += 1
        demo_function(x, self.links, out)

    def jacobian(self, x, out):
        self.calls["jacobian"] += 1
        demo_jacobian(x, self.links, out)


def iteration_cap(n: int, seconds: float):
    """A termination condition that ends the search after ``n`` evaluations (RRT-Connect makes
    one per iteration), or after ``seconds`` — the adapter's ``max_iterations``, the same way."""
    count = [0]

    def capped() -> bool:
        count[0] += 1
        return count[0] > n
    return ob.plannerOrTerminationCondition(ob.timedPlannerTerminationCondition(seconds),
                                            ob.PlannerTerminationCondition(capped))


def direct(sc, query, seed: int, iterations: int, seconds: float) -> tuple[bool, np.ndarray | None, float, tuple]:
    """The demo's problem built with OMPL's bindings alone: ``(OMPL solved, path, seconds,
    (calls of F, calls of ∂F/∂q))``."""
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(seed + 1)
    ou.setLogLevel(ou.LOG_WARN)
    links, walls = sc.links, sc.n_walls
    constraint = DemoChain(links)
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
    # The demo's goal is this one state; it sets it as a GoalState, the adapter as GoalStates
    # (it may have several), whose sampling draws differently: the same goal, another stream.
    goal_region = ob.GoalStates(csi)
    goal_region.addState(goal)
    ss.setStartState(start)
    ss.setGoal(goal_region)
    ss.setPlanner(og.RRTConnect(csi))
    ss.setup()
    ou.setLogLevel(level)
    t0 = time.perf_counter()
    ss.solve(iteration_cap(iterations, seconds))
    elapsed = time.perf_counter() - t0
    calls = (constraint.calls["function"], constraint.calls["jacobian"])
    if not ss.haveExactSolutionPath():
        return False, None, elapsed, calls
    path = ss.getSolutionPath()
    path.interpolate()
    return True, np.array([[s[i] for i in range(3 * links)] for s in path.getStates()]), elapsed, calls


def _warm_up(links: int) -> None:
    """Compile the demo's kernels for both kinds of array OMPL passes (writable, read-only)."""
    x, frozen = np.ones(3 * links), np.ones(3 * links)
    frozen.setflags(write=False)
    for arg in (x, frozen):
        demo_function(arg, links, np.empty(links + 1))
        demo_jacobian(arg, links, np.empty((links + 1, 3 * links)))
        demo_valid(arg, links, 2)


def _rate(column: np.ndarray) -> str:
    p, n = column.mean(), len(column)
    return f"{int(column.sum())} / {n} ({100 * p:.0f} %, s.e. {100 * math.sqrt(p * (1 - p) / n):.0f})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--iterations", type=int, default=400, help="RRT-Connect iterations per run")
    parser.add_argument("--seconds", type=float, default=300.0, help="time limit per run (not meant to bind)")
    parser.add_argument("--query", default="ompl-0", help="test query id (ompl-0 is the demo's own)")
    args = parser.parse_args()
    sc = make_scenario(SCENARIO)
    _warm_up(sc.links)
    query = next(q for q in sc.queries("test") if q.id == args.query)
    sides = {"ompl": make_planner("ompl-rrtconnect", space="projected", projection="ompl"),
             "own": make_planner("ompl-rrtconnect", space="projected")}
    for planner in sides.values():
        planner.setup(sc, seed=0)
    budget = Budget(args.seconds, max_iterations=args.iterations)
    rows = []
    for seed in tqdm(range(args.seeds), desc="seeds"):
        solved, path, t_direct, calls = direct(sc, query, seed, args.iterations, args.seconds)
        row = [solved, solved and validate(sc, query, path, True).status == "success", t_direct]
        for name, planner in sides.items():
            t0 = time.perf_counter()
            result = planner.solve(query.with_seed(seed), budget)
            row += [validate(sc, query, result.waypoints, result.claimed_solved).status == "success",
                    time.perf_counter() - t0]
            if name == "ompl":        # the same run: the same outcome after the same F and J calls
                piece = result.extras["segments"][0]
                row.append(solved == bool(result.claimed_solved) and calls == (piece["function"], piece["jacobian"]))
        rows.append(row)
    r = np.array(rows, dtype=float)
    print(f"{SCENARIO} {query.id}: RRT-Connect on the projected space, {len(r)} seeds, "
          f"{args.iterations} iterations each")
    print(f"  direct (the demo's formulation), OMPL's success:  {_rate(r[:, 0])}  median {np.median(r[:, 2]):.1f} s")
    print(f"  direct, paths judged by cmpbench's validator:     {_rate(r[:, 1])}")
    print(f"  cmpbench, OMPL's Newton (validator):              {_rate(r[:, 3])}  median {np.median(r[:, 4]):.1f} s")
    print(f"  cmpbench, compiled projection (validator):        {_rate(r[:, 6])}  median {np.median(r[:, 7]):.1f} s")
    print(f"  the same run, direct vs cmpbench with OMPL's Newton (same outcome, same numbers of "
          f"F and ∂F/∂q calls): {int(r[:, 5].sum())} / {len(r)} seeds")
    for name, col in (("OMPL's Newton", 3), ("compiled projection", 6)):
        print(f"  difference direct − cmpbench ({name}): {100 * (r[:, 0].mean() - r[:, col].mean()):+.0f} points")


if __name__ == "__main__":
    main()
