"""The one validator: the only code that decides success and computes metrics.

A returned path is ``success`` only if its values are finite, its endpoints lie within
``goal_radius`` of the query, and every straight segment between consecutive waypoints is
*certified* by the scenario (``Scenario.certify_segments``): proven in bounds, collision-free
and within ``tolerance`` of the manifold along its whole length, not merely at samples. A
segment the scenario cannot certify within its subdivision cap is ``invalid_path`` with that
reason. Length is measured on the waypoints as returned (the paper's definition); margin on the
path densified at the scenario's resolution, because a coarse path could otherwise hide how far
its segments leave the manifold.

The former judge, which checked only the densified samples, stays as a diagnostic
(:func:`sampled_verdict`, recorded as ``sampled_status``) so that reports can count the paths it
accepted and the certified check rejects: a straight segment can cut a box corner between two
samples.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from cmpbench.grid import COARSE_BITS, snap
from cmpbench.scenario import Scenario
from cmpbench.types import Query


#: Segments certified in the first call, then 4x more per call: a rejected path stops at its first
#: failing chunk, a valid one costs a few calls.
SEGMENT_CHUNK = 32


@dataclasses.dataclass(frozen=True)
class Validation:
    status: str               # "success", "invalid_path" or "no_solution"
    reason: str
    length: float = float("nan")
    margin: float = float("nan")        # mean d_M over the densified path
    max_margin: float = float("nan")
    n_waypoints: int = 0
    n_checked: int = 0                  # densified states checked
    sampled_status: str = ""            # the former sampled check's verdict (diagnostic, not the judge)

    def as_row(self) -> dict:
        return {"status": self.status, "reason": self.reason, "length": self.length, "margin": self.margin,
                "max_margin": self.max_margin, "n_waypoints": self.n_waypoints, "n_checked": self.n_checked,
                "sampled_status": self.sampled_status}


def densify(waypoints: np.ndarray, resolution: float) -> np.ndarray:
    """Insert linearly interpolated states so no two successive states are more than
    ``resolution`` apart (Euclidean, C-space)."""
    seg = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    steps = np.maximum(1, np.ceil(seg / resolution).astype(int))
    which = np.repeat(np.arange(len(steps)), steps)                 # the segment of each inserted state
    i = np.arange(len(which)) - np.repeat(np.cumsum(steps) - steps, steps) + 1
    t = (i.astype(np.float64) / steps[which])[:, None]
    a, b = waypoints[:-1][which], waypoints[1:][which]
    return np.concatenate([waypoints[:1], a + t * (b - a)])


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
        return Validation("no_solution", "planner reported no solution", sampled_status="no_solution")
    wp = np.asarray(waypoints, dtype=np.float64)
    if wp.ndim != 2 or wp.shape[1] != scenario.dim or len(wp) < 2:
        return Validation("invalid_path", f"waypoints have shape {list(wp.shape)}; expected [T>=2, {scenario.dim}]",
                          sampled_status="invalid_path")
    if not np.all(np.isfinite(wp)):
        return Validation("invalid_path", "waypoints contain NaN or inf", n_waypoints=len(wp),
                          sampled_status="invalid_path")
    dense = densify(wp, scenario.resolution)
    d_m = scenario.manifold_distance(dense)
    sampled = sampled_verdict(scenario, query, wp, dense, d_m)
    common = dict(length=path_length(wp), margin=float(d_m.mean()), max_margin=float(d_m.max()),
                  n_waypoints=len(wp), n_checked=len(dense), sampled_status="success" if not sampled else "invalid_path")
    endpoints = _endpoint_gap(scenario, query, wp)
    if endpoints:
        return Validation("invalid_path", endpoints, **common)
    start, chunk = 0, SEGMENT_CHUNK
    while start < len(wp) - 1:                  # in path order, growing chunks: stop at the first failure
        stop = min(start + chunk, len(wp) - 1)
        for i, reason in enumerate(scenario.certify_segments(wp[start:stop], wp[start + 1:stop + 1]), start):
            if reason:
                return Validation("invalid_path", f"segment {i} of {len(wp) - 1} {reason}", **common)
        start, chunk = stop, 4 * chunk
    return Validation("success", "", **common)


def judge_on_grid(scenario: Scenario, query: Query, waypoints, claimed_solved: bool = True
                  ) -> tuple[np.ndarray | None, Validation]:
    """The runner's judgement of a returned path, and the path to store (the judged array, bit
    for bit): the path moved to the coarse waypoint grid if the judge accepts it there, else the
    path moved to the fine grid and its verdict (:mod:`cmpbench.grid`, "Two grids"). The second
    judgement is made only for a path refused on the coarse grid, so a valid path costs one."""
    coarse = snap(waypoints, scenario, COARSE_BITS)
    verdict = validate(scenario, query, coarse, claimed_solved)
    if verdict.status != "invalid_path" or coarse is waypoints:      # success, no path, or not snappable
        return coarse, verdict
    fine = snap(waypoints, scenario)
    return fine, validate(scenario, query, fine, claimed_solved)


def _endpoint_gap(scenario: Scenario, query: Query, wp: np.ndarray) -> str:
    for name, end, target in (("start", wp[0], query.start), ("goal", wp[-1], query.goal)):
        gap = float(np.linalg.norm(end - target))
        if gap > scenario.goal_radius:
            return f"path {name} is {gap:.3g} from the query's {name} (> goal_radius {scenario.goal_radius:.3g})"
    return ""


def sampled_verdict(scenario: Scenario, query: Query, wp: np.ndarray, dense: np.ndarray | None = None,
                    d_m: np.ndarray | None = None) -> str:
    """The former, sampled judge — a diagnostic, not the verdict: why the path densified at
    ``resolution`` fails (endpoints, bounds, collisions, ``max d_M``), or ``''`` if every sample
    passes. It misses whatever happens between samples."""
    dense = densify(wp, scenario.resolution) if dense is None else dense
    d_m = scenario.manifold_distance(dense) if d_m is None else d_m
    endpoints = _endpoint_gap(scenario, query, wp)
    if endpoints:
        return endpoints
    in_bounds = scenario.in_bounds(dense)
    if not in_bounds.all():
        return f"state {int(np.argmin(in_bounds))} of {len(dense)} is out of bounds"
    valid = scenario.is_valid(dense)
    if not valid.all():
        return f"state {int(np.argmin(valid))} of {len(dense)} is in collision"
    if d_m.max() > scenario.tolerance:
        return (f"path leaves the manifold: max d_M {d_m.max():.3g} > tolerance {scenario.tolerance:.3g} "
                f"at state {int(np.argmax(d_m))} of {len(dense)}")
    return ""
