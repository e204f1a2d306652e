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

    def __init__(self, step: float = 0.02, n_via: int = 4000, chunk: int = 256) -> None:
        self.step = step
        self.n_via = n_via
        self.chunk = chunk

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
        order = np.argsort(total, kind="stable")
        fine = self.scenario.resolution / 4
        for lo in range(0, len(order), self.chunk):
            # Check a chunk of candidate via points in one batched validity call, each arc sampled
            # 4x finer than the validator densifies; the first (shortest) free one wins, the same
            # answer as checking them one by one.
            via = self._via[order[lo:lo + self.chunk]]
            coarse = _arcs_free(self.scenario, a, via, 8 * fine) & _arcs_free(self.scenario, b, via, 8 * fine)
            free = np.zeros(len(via), dtype=bool)
            if coarse.any():  # only candidates that pass a cheap coarse check get the fine one
                cand = via[coarse]
                free[coarse] = _arcs_free(self.scenario, a, cand, fine) & _arcs_free(self.scenario, b, cand, fine)
            if free.any():
                j = int(np.argmax(free))
                first, second = slerp(a, via[j], self.step), slerp(via[j], b, self.step)
                return PlanResult(np.concatenate([first, second[1:]]), True, {"via": "lattice", "via_tried": lo + j + 1})
        return PlanResult.failure("no free one- or two-arc path", via_tried=len(self._via))


def _arcs_free(scenario, a: np.ndarray, via: np.ndarray, step: float) -> np.ndarray:
    """Whether each great-circle arc ``a → via[i]`` is collision-free, sampled at ``step``."""
    angle = np.arccos(np.clip(via @ a, -1.0, 1.0))                      # [C]
    k = int(np.ceil(angle.max() / step)) + 2
    t = np.linspace(0.0, 1.0, k)[None, :, None]                          # [1, K, 1]
    sin = np.maximum(np.sin(angle), 1e-12)[:, None, None]
    pts = (np.sin((1 - t) * angle[:, None, None]) * a + np.sin(t * angle[:, None, None]) * via[:, None, :]) / sin
    return scenario.is_valid(pts.reshape(-1, 3)).reshape(len(via), k).all(axis=1)
