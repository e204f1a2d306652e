"""The bidirectional gradient-step planning loop (paper eq. 14), shared by C-NTFields,
P-NTFields and the ``euclid-tangent`` null baseline.

Both ends move toward each other, ``q ← q − α S(q)² ∇⊥T``, until ``‖q0 − qT‖ < r_g``; the path
is the start trail followed by the reversed goal trail, so it begins and ends exactly at the
query's start and goal. ``∇⊥`` removes the components along the constraint normals,
``(I − J⁺J)∇T`` (``Scenario.tangent_projection``). Many queries run as one batch: a finished
query stops moving while the others continue. The loop never judges success; a query is
*claimed* solved when the two ends met.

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
        if tangential:
            g0, g_t = scenario.tangent_projection(a[idx], g0), scenario.tangent_projection(b[idx], g_t)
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
        if broken[i]:
            results.append(PlanResult.failure("the field produced a non-finite step", **extras))
        elif gap >= goal_radius:
            why = "time budget reached" if timed_out and active[i] else f"iteration cap {max_iterations} reached"
            results.append(PlanResult.failure(f"{why}; the ends are {gap:.3g} apart (r_g {goal_radius:.3g})", **extras))
        else:
            path = np.concatenate([hist_a[:k + 1, i], hist_b[k::-1, i]])
            results.append(PlanResult(path, True, extras))
    return results
