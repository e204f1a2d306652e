"""The bidirectional gradient-step planning loop (paper eq. 14), shared by C-NTFields,
P-NTFields and the ``euclid-tangent`` null baseline.

Both ends move toward each other, ``q ← q − α S(q)² ∇⊥T``, until ``‖q0 − qT‖ < r_g``; the path
is the start trail followed by the reversed goal trail, so it begins and ends exactly at the
query's start and goal. ``∇⊥`` removes the components along the constraint normals,
``(I − J⁺J)∇T`` (``Scenario.tangent_projection``). Many queries run as one batch: a finished
query stops moving while the others continue. The loop never judges success; a query is
*claimed* solved when the two ends met.

An unfinished query says why, from its own trajectory, in the extra ``failure_kind`` (see
:func:`failure_kind`): ``collision``, ``off_manifold``, ``stall``, ``iteration_cap``, or the
rarer ``time_budget`` and ``non_finite``. The validator still judges every claimed path.

The predicted speed is clamped to ``S ≤ 1`` in the step: the speed labels never exceed 1, but
the network's ``S = 1 / (‖∇T‖ + ηΔτ)`` (denominator clamped at 1e-2) reaches 18–100 where
``∇T`` nearly vanishes, e.g. at a wall's exit, and one such step would jump ``S²`` ≈ 10³–10⁴
times the step length.
"""
from __future__ import annotations

import time
from typing import Callable

import numpy as np

from cmpbench.scenario import Scenario
from cmpbench.types import PlanResult

#: Upper bound on the speed used in a step (the speed labels lie in (0, 1]).
MAX_SPEED = 1.0

#: Failure kinds, in the order they are tested (the validator's order: collision before manifold).
FAILURE_KINDS = ("non_finite", "collision", "off_manifold", "stall", "iteration_cap", "time_budget")
#: An end has *stopped* when it moved on average less than this share of α per step over the
#: last ``STALL_WINDOW`` steps: α S² ‖∇⊥T‖ < 0.1 α, i.e. S below about 0.3 for a unit gradient.
STALL_STEP_SHARE = 0.1
STALL_WINDOW = 20

#: ``field(q0, qT) -> (S(q0), S(qT), ∇_{q0}T, ∇_{qT}T)`` for batches ``[N, m]`` (numpy).
Field = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]


def euclidean_field(q0: np.ndarray, qT: np.ndarray):
    """``T = ‖q0 − qT‖`` and ``S ≡ 1``: the field of the null baseline."""
    diff = q0 - qT
    unit = diff / np.maximum(np.linalg.norm(diff, axis=1, keepdims=True), 1e-12)
    ones = np.ones(len(q0))
    return ones, ones, unit, -unit


def bidirectional_descent(scenario: Scenario, starts: np.ndarray, goals: np.ndarray, field: Field, *,
                          alpha: float, goal_radius: float, max_iterations: int, tangential: bool = True,
                          project: bool = False, deadline: float | None = None) -> list[PlanResult]:
    """Plan ``len(starts)`` queries at once. ``deadline`` is a ``time.perf_counter()`` value after
    which the loop stops and reports the unfinished queries as unsolved."""
    a, b = np.array(starts, dtype=np.float64), np.array(goals, dtype=np.float64)
    n = len(a)
    trail_a, trail_b = [a.copy()], [b.copy()]
    steps = np.zeros(n, dtype=int)
    active = np.linalg.norm(a - b, axis=1) >= goal_radius
    broken = np.zeros(n, dtype=bool)
    last_speed = np.ones(n)
    timed_out = False
    for _ in range(max_iterations):
        if not active.any():
            break
        if deadline is not None and time.perf_counter() > deadline:
            timed_out = True
            break
        idx = np.flatnonzero(active)
        s0, s_t, g0, g_t = field(a[idx], b[idx])
        s0, s_t = np.minimum(s0, MAX_SPEED), np.minimum(s_t, MAX_SPEED)
        last_speed[idx] = np.minimum(s0, s_t)
        if tangential:   # both ends in one call: the per-call overhead dominates at these sizes
            g = scenario.tangent_projection(np.concatenate([a[idx], b[idx]]), np.concatenate([g0, g_t]))
            g0, g_t = g[:len(idx)], g[len(idx):]
        a[idx] -= alpha * (s0 ** 2)[:, None] * g0
        b[idx] -= alpha * (s_t ** 2)[:, None] * g_t
        if project:
            for i in idx:
                a[i] = scenario.project(a[i])[0]
                b[i] = scenario.project(b[i])[0]
        steps[idx] += 1
        trail_a.append(a.copy())
        trail_b.append(b.copy())
        finite = np.isfinite(a[idx]).all(1) & np.isfinite(b[idx]).all(1)
        broken[idx[~finite]] = True
        active[idx] = finite & (np.linalg.norm(a[idx] - b[idx], axis=1) >= goal_radius)
    hist_a, hist_b = np.stack(trail_a), np.stack(trail_b)
    results = []
    for i in range(n):
        k = steps[i]
        gap = float(np.linalg.norm(hist_a[k, i] - hist_b[k, i]))
        extras = {"iterations": int(k), "final_gap": gap}
        if broken[i] or gap >= goal_radius:
            capped = "time_budget" if timed_out and active[i] else "iteration_cap"
            kind = "non_finite" if broken[i] else failure_kind(scenario, hist_a[:k + 1, i], hist_b[:k + 1, i],
                                                                 alpha=alpha, capped_by=capped)
            extras.update(failure_kind=kind, final_speed=float(last_speed[i]))
            if broken[i]:
                why = "the field produced a non-finite step"
            else:
                cap = "time budget" if capped == "time_budget" else f"iteration cap {max_iterations}"
                cause = "" if kind == capped else f" ({kind.replace('_', ' ')})"
                why = f"{cap} reached{cause}; the ends are {gap:.3g} apart (r_g {goal_radius:.3g})"
            results.append(PlanResult.failure(why, **extras))
        else:
            path = np.concatenate([hist_a[:k + 1, i], hist_b[k::-1, i]])
            results.append(PlanResult(path, True, extras))
    return results


def failure_kind(scenario: Scenario, trail_start: np.ndarray, trail_goal: np.ndarray, *, alpha: float,
                 capped_by: str = "iteration_cap") -> str:
    """Why the two trails ``[k+1, m]`` of an unfinished query did not meet, from the trails alone.

    ``collision``: a state of either trail is in collision or out of bounds; else
    ``off_manifold``: one is farther than the scenario's tolerance from the manifold; else
    ``stall``: both ends have stopped (moved on average < 0.1 α per step over the last 20 steps;
    a slow region, or a point where ∇⊥T vanishes or flips, as at a wall); else the loop simply ran
    out of steps (``capped_by``: ``iteration_cap`` or ``time_budget``). States are the trails'
    own, not densified: the validator judges paths; this only names the failure."""
    states = np.concatenate([trail_start, trail_goal])
    if not scenario.is_valid(states).all():
        return "collision"
    if float(np.max(scenario.manifold_distance(states))) > scenario.tolerance:
        return "off_manifold"
    w = min(STALL_WINDOW, len(trail_start) - 1)
    if w > 0:
        moved = max(np.linalg.norm(trail_start[-1] - trail_start[-1 - w]), np.linalg.norm(trail_goal[-1] - trail_goal[-1 - w]))
        if moved < STALL_STEP_SHARE * alpha * w:
            return "stall"
    return capped_by
