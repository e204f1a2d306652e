"""The one validator (SPEC §3.3): the only code that decides success and computes metrics.

Every planner's waypoints are densified linearly in C-space at the scenario's resolution and
checked the same way: finite values, endpoints within ``goal_radius`` of the query, bounds,
collisions (``scenario.is_valid``) and ``max d_M ≤ scenario.tolerance``. Length is measured on
the waypoints as returned (the paper's definition); margin on the densified path, because a
coarse path could otherwise hide how far its segments leave the manifold.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from cmpbench.scenario import Scenario
from cmpbench.types import Query


@dataclasses.dataclass(frozen=True)
class Validation:
    status: str               # "success", "invalid_path" or "no_solution"
    reason: str
    length: float = float("nan")
    margin: float = float("nan")        # mean d_M over the densified path
    max_margin: float = float("nan")
    n_waypoints: int = 0
    n_checked: int = 0                  # densified states checked

    def as_row(self) -> dict:
        return {"status": self.status, "reason": self.reason, "length": self.length, "margin": self.margin,
                "max_margin": self.max_margin, "n_waypoints": self.n_waypoints, "n_checked": self.n_checked}


def densify(waypoints: np.ndarray, resolution: float) -> np.ndarray:
    """Insert linearly interpolated states so no two successive states are more than
    ``resolution`` apart (Euclidean, C-space)."""
    seg = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    steps = np.maximum(1, np.ceil(seg / resolution).astype(int))
    parts = [waypoints[:1]]
    for a, b, k in zip(waypoints[:-1], waypoints[1:], steps):
        t = np.arange(1, k + 1, dtype=np.float64)[:, None] / k
        parts.append(a + t * (b - a))
    return np.concatenate(parts)


def path_length(waypoints: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(waypoints, axis=0), axis=1).sum())


def check_query(scenario: Scenario, query: Query) -> str | None:
    """Why a query is unusable (endpoint off the manifold, in collision, wrong shape), or None."""
    for name, q in (("start", query.start), ("goal", query.goal)):
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (scenario.dim,) or not np.all(np.isfinite(q)):
            return f"{name} has shape {list(q.shape)} or non-finite values; expected {scenario.dim} finite numbers"
        d = float(scenario.manifold_distance(q[None])[0])
        if d > scenario.tolerance:
            return f"{name} is off the manifold: d_M = {d:.3g} > tolerance {scenario.tolerance:.3g}"
        if not scenario.is_valid(q[None])[0]:
            return f"{name} is out of bounds or in collision"
    return None


def validate(scenario: Scenario, query: Query, waypoints: np.ndarray | None, claimed_solved: bool = True) -> Validation:
    """Judge a returned path. ``claimed_solved=False`` or no waypoints means ``no_solution``;
    a claimed path that fails any check is ``invalid_path`` with the first failing check."""
    if waypoints is None or not claimed_solved:
        return Validation("no_solution", "planner reported no solution")
    wp = np.asarray(waypoints, dtype=np.float64)
    if wp.ndim != 2 or wp.shape[1] != scenario.dim or len(wp) < 2:
        return Validation("invalid_path", f"waypoints have shape {list(wp.shape)}; expected [T>=2, {scenario.dim}]")
    if not np.all(np.isfinite(wp)):
        return Validation("invalid_path", "waypoints contain NaN or inf", n_waypoints=len(wp))
    length = path_length(wp)
    dense = densify(wp, scenario.resolution)
    d_m = scenario.manifold_distance(dense)
    common = dict(length=length, margin=float(d_m.mean()), max_margin=float(d_m.max()),
                  n_waypoints=len(wp), n_checked=len(dense))
    for name, end, target in (("start", wp[0], query.start), ("goal", wp[-1], query.goal)):
        gap = float(np.linalg.norm(end - target))
        if gap > scenario.goal_radius:
            return Validation("invalid_path", f"path {name} is {gap:.3g} from the query's {name} "
                              f"(> goal_radius {scenario.goal_radius:.3g})", **common)
    in_bounds = scenario.in_bounds(dense)
    if not in_bounds.all():
        return Validation("invalid_path", f"state {int(np.argmin(in_bounds))} of {len(dense)} is out of bounds", **common)
    valid = scenario.is_valid(dense)
    if not valid.all():
        return Validation("invalid_path", f"state {int(np.argmin(valid))} of {len(dense)} is in collision", **common)
    if common["max_margin"] > scenario.tolerance:
        worst = int(np.argmax(d_m))
        return Validation("invalid_path", f"path leaves the manifold: max d_M {common['max_margin']:.3g} "
                          f"> tolerance {scenario.tolerance:.3g} at state {worst} of {len(dense)}", **common)
    return Validation("success", "", **common)
