"""``great-circle``: the exact reference planner for sphere scenarios.

On a sphere every geodesic is a great-circle arc. If the arc from start to goal is free it is
the optimal path; otherwise (or for antipodal endpoints, where the arc is not unique) the
planner returns the shortest free two-arc path ``start → v → goal`` over a dense, fixed set of
via points ``v`` (a Fibonacci lattice). With one gap in an equatorial band that is the optimal
path through the gap up to the lattice spacing, so on ``sphere-v1`` it is the yardstick that
other planners' lengths are compared with.
"""
from __future__ import annotations

import numpy as np

from cmpbench.planner import Planner
from cmpbench.types import Budget, PlanResult, Query
from cmpbench.validator import densify


def slerp(a: np.ndarray, b: np.ndarray, step: float) -> np.ndarray:
    """Points on the great-circle arc from ``a`` to ``b`` (unit vectors), at most ``step`` apart."""
    angle = float(np.arccos(np.clip(a @ b, -1.0, 1.0)))
    k = max(2, int(np.ceil(angle / step)) + 1)
    if angle < 1e-12:
        return np.stack([a, b])
    t = np.linspace(0.0, 1.0, k)[:, None]
    return (np.sin((1 - t) * angle) * a + np.sin(t * angle) * b) / np.sin(angle)


def fibonacci_sphere(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = np.pi * (1 + 5 ** 0.5) * i
    r = np.sqrt(1 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


class GreatCirclePlanner(Planner):
    id = "great-circle"
    capabilities = frozenset({"sphere"})

    def __init__(self, step: float = 0.02, n_via: int = 4000) -> None:
        self.step = step
        self.n_via = n_via

    def setup(self, scenario, *, seed, device="cpu"):
        super().setup(scenario, seed=seed, device=device)
        via = fibonacci_sphere(self.n_via)
        self._via = via[scenario.is_valid(via)]

    def _free(self, arc: np.ndarray) -> bool:
        # Check the chords between arc points as finely as any validator would, not just the points.
        return bool(self.scenario.is_valid(densify(arc, self.scenario.resolution / 2)).all())

    def solve(self, query: Query, budget: Budget) -> PlanResult:
        a = query.start / np.linalg.norm(query.start)
        b = query.goal / np.linalg.norm(query.goal)
        if a @ b > -1 + 1e-9:
            direct = slerp(a, b, self.step)
            if self._free(direct):
                return PlanResult(direct, True, {"via": "none"})
        total = np.arccos(np.clip(self._via @ a, -1, 1)) + np.arccos(np.clip(self._via @ b, -1, 1))
        for tried, idx in enumerate(np.argsort(total, kind="stable")):
            v = self._via[idx]
            first, second = slerp(a, v, self.step), slerp(v, b, self.step)
            if self._free(first) and self._free(second):
                return PlanResult(np.concatenate([first, second[1:]]), True, {"via": "lattice", "via_tried": tried + 1})
        return PlanResult.failure("no free one- or two-arc path", via_tried=len(self._via))
