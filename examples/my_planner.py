"""A minimal planner adapter: copy this file into your package, rename the class and id, replace `solve`.

Register it in your package's pyproject.toml, install the package into cmpbench's environment
(``.venv/bin/pip install -e .``) and check it before benchmarking::

    [project.entry-points."cmpbench.planners"]
    my-planner = "my_package.my_planner:MyPlanner"

    .venv/bin/cmpbench check planner my-planner --scenario sphere-v1
"""
import time

import numpy as np

from cmpbench import Budget, Planner, PlanResult, Query


class MyPlanner(Planner):
    """Straight lines through random via points, projected onto the manifold; the first path whose
    every segment the scenario certifies is the answer."""

    id = "my-planner"
    capabilities = frozenset({"implicit_constraint"})    # what a scenario must offer (see `cmpbench list`)

    def __init__(self, n_waypoints: int = 50, max_vias: int = 200):
        self.n_waypoints = n_waypoints                    # store parameters only, unchanged: the
        self.max_vias = max_vias                          # suite's params map onto these names

    def setup(self, scenario, *, seed, device="cpu"):
        super().setup(scenario, seed=seed, device=device)  # keeps self.scenario; load models here (timed apart)

    def solve(self, query: Query, budget: Budget) -> PlanResult:
        rng = np.random.default_rng(query.seed)           # all randomness from the query's seed: reproducible
        deadline = time.perf_counter() + budget.time_s    # stop by yourself; the runner kills overruns
        vias = self.scenario.sample_on_manifold(self.max_vias, rng)
        for tried, via in enumerate([None, *vias]):       # first the direct line, then one via point
            if time.perf_counter() > deadline:
                return PlanResult.failure("budget exhausted", vias_tried=tried)
            corners = [query.start, query.goal] if via is None else [query.start, via, query.goal]
            path = self._projected(corners)
            if path is not None and not any(self.scenario.certify_segments(path[:-1], path[1:])):
                return PlanResult(path, True, {"vias_tried": tried})   # the validator still judges it
        return PlanResult.failure("no via point gave a valid path", vias_tried=len(vias) + 1)

    def _projected(self, corners):
        """The polyline through ``corners``, each point projected onto the manifold (None if one fails)."""
        t = np.linspace(0.0, 1.0, self.n_waypoints)[:-1, None]          # each piece without its end
        points = [a + t * (b - a) for a, b in zip(corners[:-1], corners[1:])] + [corners[-1][None]]
        path = []
        for q in np.concatenate(points):
            q, ok = self.scenario.project(q)
            if not ok:
                return None
            path.append(q)
        path[0], path[-1] = corners[0], corners[-1]       # the query's own ends (projection moves them by ~1e-12)
        return np.array(path)
