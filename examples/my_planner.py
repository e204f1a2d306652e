"""A minimal planner adapter: copy this file, rename the class and id, fill in `solve`.

Register it in your package's pyproject.toml::

    [project.entry-points."cmpbench.planners"]
    my-planner = "my_package.my_planner:MyPlanner"

and check it before benchmarking: ``python -c "from cmpbench.testing import check_planner;
check_planner(MyPlanner(), 'sphere-v1')"``.
"""
import numpy as np

from cmpbench import Budget, Planner, PlanResult, Query


class MyPlanner(Planner):
    """Interpolate start → goal and project every point onto the manifold (never checks obstacles)."""

    id = "my-planner"
    capabilities = frozenset({"implicit_constraint"})   # what the scenario must offer

    def __init__(self, n_waypoints: int = 100):
        self.n_waypoints = n_waypoints                   # store parameters only, unchanged

    def setup(self, scenario, *, seed, device="cpu"):
        super().setup(scenario, seed=seed, device=device)  # load models / build solvers here

    def solve(self, query: Query, budget: Budget) -> PlanResult:
        rng = np.random.default_rng(query.seed)          # seed all randomness from the query
        t = np.linspace(0.0, 1.0, self.n_waypoints)[:, None]
        path = []
        for q in query.start + t * (query.goal - query.start):
            q, ok = self.scenario.project(q + 1e-9 * rng.normal(size=q.shape))
            if not ok:
                return PlanResult.failure("projection failed")
            path.append(q)
        path[0], path[-1] = query.start, query.goal
        return PlanResult(np.array(path), claimed_solved=True)   # the validator judges it
