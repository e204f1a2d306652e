"""``euclid-tangent``: the null baseline — the C-NTFields planning loop with no
learned field, ``T = ‖q0 − qT‖`` and ``S ≡ 1``.

Both ends step along the tangential component of the straight line to each other. It costs
nothing to train, so beside a learned planner it shows how much of that planner's success the
field itself earns (on a convex manifold such as the sphere, nearly all of it is this loop's).
Step size, r_g and the iteration cap are those of the ``cntfields`` configuration for the
scenario, so both planners take the same steps.
"""
from __future__ import annotations

import time
from typing import ClassVar

import numpy as np

from cmpbench.planner import Planner
from cmpbench.scenario import Scenario
from cmpbench.types import Budget, PlanResult, Query
from cmpbench.planners.cntfields.config import config_for
from cmpbench.planners.cntfields.loop import bidirectional_descent, euclidean_field


class EuclidTangentPlanner(Planner):
    id: ClassVar[str] = "euclid-tangent"

    def __init__(self, alpha: float | None = None, goal_radius: float | None = None,
                 max_iterations: int | None = None) -> None:
        self.alpha, self.goal_radius, self.max_iterations = alpha, goal_radius, max_iterations

    def setup(self, scenario: Scenario, *, seed: int, device: str = "cpu") -> None:
        super().setup(scenario, seed=seed, device=device)
        cfg = config_for(scenario.id, "cntfields")
        self._alpha = self.alpha or cfg.alpha
        self._goal_radius = self.goal_radius or cfg.goal_radius
        self._max_iterations = self.max_iterations or cfg.max_iterations

    def solve_batch(self, queries: list[Query], budget: Budget) -> list[PlanResult]:
        """All ``queries`` in one batched loop; ``budget.time_s`` bounds the whole call."""
        if not queries:
            return []
        max_it = self._max_iterations if budget.max_iterations is None else min(self._max_iterations, budget.max_iterations)
        return bidirectional_descent(self.scenario, np.stack([q.start for q in queries]), np.stack([q.goal for q in queries]),
                                     euclidean_field, alpha=self._alpha, goal_radius=self._goal_radius,
                                     max_iterations=max_it, deadline=time.perf_counter() + 0.95 * budget.time_s)

    def solve(self, query: Query, budget: Budget) -> PlanResult:
        return self.solve_batch([query], budget)[0]
