"""``straight-projection``: the naive baseline — a straight line, each point projected.

It interpolates start → goal in C-space and projects every point onto the manifold with the
scenario's own ``project``. It never looks at obstacles, so it fails (``invalid_path``) where
something is in the way and (``no_solution``) where projection breaks down: a planner that
can fail, so that tables show failures as well as successes.
"""
from __future__ import annotations

import numpy as np

from cmpbench.planner import Planner
from cmpbench.types import Budget, PlanResult, Query


class StraightProjectionPlanner(Planner):
    id = "straight-projection"
    capabilities = frozenset({"implicit_constraint"})

    def __init__(self, step: float | None = None) -> None:
        self.step = step  # C-space spacing before projection; None = 2 × the scenario's resolution

    def solve(self, query: Query, budget: Budget) -> PlanResult:
        step = self.step or 2 * self.scenario.resolution
        k = max(2, int(np.ceil(np.linalg.norm(query.goal - query.start) / step)) + 1)
        line = query.start + np.linspace(0.0, 1.0, k)[:, None] * (query.goal - query.start)
        path = np.empty_like(line)
        for i, q in enumerate(line):
            path[i], ok = self.scenario.project(q)
            if not ok:
                return PlanResult.failure(f"projection failed at waypoint {i} of {k}")
        path[0], path[-1] = query.start, query.goal
        return PlanResult(path, True, {"n_projected": k})
