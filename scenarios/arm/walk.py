"""ConstrainedExtend (Berenson et al., ICRA 2009) compiled for an arm: the walk of
:meth:`cmpbench.planners._shortcut.ConstrainedExtender.extend` — steps towards a target, each
projected onto the manifold (the task's Newton projection), checked for progress and jumps and,
optionally, for validity (bounds and the sphere model, pybullet for the band) — one compiled call
for many steps instead of a Python loop of three calls per step. The rules are the extender's,
step for step, so a seeded planner takes the same walks either way.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from cmpbench.scenarios.arm import collision, task_kernels
from cmpbench.scenarios.arm.motion_kernel import band_free

#: walk() stopped: blocked (or the target reached), or after ``max_steps`` steps (call again).
DONE, MORE = 0, 1
#: steps() stopped: at the target, blocked, or after all its steps.
REACHED, BLOCKED, STEPPED = 0, 1, 2


@numba.njit(cache=True)
def walk(q0, target, step, min_progress, max_length, walked, check_states, out, kind, params, chain, lo, hi, k,
         tol, max_iter, fb, ib, sf, si):
    """Up to ``len(out)`` kept steps from ``q0`` towards ``target`` into ``out``; returns
    ``(n kept, reached, projections, DONE or MORE, walked)`` — ``walked``: the length walked so
    far, in and out, for a walk continued over several calls."""
    m = collision.unpack(fb, ib)
    w = collision.scratch(sf, si, m[9])
    n_j = q0.shape[0]
    f, jac = np.empty(k), np.empty((k, n_j))
    q, cand, diff = q0.copy(), np.empty(n_j), target - q0
    reach = 1e-9 * max(1.0, step)
    dist = math.sqrt(diff @ diff)
    n, projections = 0, 0
    while dist > reach:
        if n == out.shape[0]:
            return n, False, projections, MORE, walked
        projections += 1
        if dist <= step:
            cand[:] = target
        else:
            cand[:] = q + (step / dist) * diff
        if not task_kernels.project_into(kind, params, chain, cand, lo, hi, k, tol, max_iter, f, jac):
            break
        diff = target - cand
        new_dist = math.sqrt(diff @ diff)
        if new_dist <= reach:             # an on-manifold target is kept exactly, so that trees and paths join there
            cand[:] = target
            new_dist = 0.0
        moved = cand - q
        moved_sq = moved @ moved
        if moved_sq > 4 * step * step or dist - new_dist < min_progress * min(step, dist):
            break                         # a jump to another sheet, farther from the target, or stalled
        walked += math.sqrt(moved_sq)
        if walked + new_dist >= max_length:
            break
        if check_states:
            inside = True
            for j in range(n_j):
                if not (lo[j] <= cand[j] <= hi[j]):
                    inside = False
            if not inside:
                break
            code = collision._classify(cand, m, w)
            if code == collision.COLLIDING or (code == collision.BAND and not band_free(cand)):
                break
        out[n] = cand
        n += 1
        q[:] = cand
        dist = new_dist
    return n, dist <= reach, projections, DONE, walked


@numba.njit(cache=True)
def steps(q0, target, eps, out, kind, params, chain, lo, hi, k, tol, max_iter):
    """CoMPNetX's projected steps (:meth:`cmpbench.planners.compnetx.planner.CoMPNetXPlanner._steps`):
    up to ``len(out)`` steps of ``eps`` from ``q0`` towards ``target`` into ``out``, each projected,
    until the target is within a step (then it is the last state) or a step fails to project, to
    get closer or jumps beyond ``2 eps``; returns ``(n, REACHED, BLOCKED or STEPPED)``."""
    n_j = q0.shape[0]
    f, jac = np.empty(k), np.empty((k, n_j))
    q, cand = q0.copy(), np.empty(n_j)
    for n in range(out.shape[0]):
        gap = target - q
        dist = math.sqrt(gap @ gap)
        if dist < 1e-12:
            return n, REACHED
        if dist <= eps:
            out[n] = target
            return n + 1, REACHED
        cand[:] = q + gap * (eps / dist)
        ok = task_kernels.project_into(kind, params, chain, cand, lo, hi, k, tol, max_iter, f, jac)
        d = target - cand
        moved = cand - q
        if not ok or math.sqrt(d @ d) >= dist or math.sqrt(moved @ moved) > 2 * eps:
            return n, BLOCKED
        out[n] = cand
        q[:] = cand
    return out.shape[0], STEPPED
