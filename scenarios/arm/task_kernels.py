"""The compiled drivers of every arm task constraint — ``F`` and ``∂F/∂q`` one state or a batch at
a time, the Newton projection (in place or to a copy) and the certified ``d_M`` — written once,
behind one switch on the constraint's *kind* (:data:`cmpbench.scenarios.arm.task.KINDS`), and
``d_M`` itself.

numba caches a function, not a function passed as a value: a driver that took a constraint's
residual as an argument would be compiled again in every process (tens of seconds), so the
drivers call each constraint module's kernels (``_rows``, ``_distance``) by name, here. A new
constraint adds its kind and a branch to :func:`rows` and :func:`distance`. numba's cache does not
notice edits to a kernel of another module: after changing a constraint's ``_rows`` or
``_distance``, or :func:`cmpbench.scenarios.arm.kinematics.frames`, remove the ``__pycache__``
folders.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from cmpbench.scenarios.arm import arc, relative_pose, upright
from cmpbench.scenarios.arm.task import POSE_ON_ARC, UPRIGHT_AXIS


@numba.njit(cache=True)
def rows(kind, params, chain, q, f, jac, with_jacobian):
    """``F`` into ``f`` and, if ``with_jacobian``, ``∂F/∂q`` into ``jac``; whether a root here is a
    true one."""
    if kind == UPRIGHT_AXIS:
        return upright._rows(params, chain, q, f, jac, with_jacobian)
    if kind == POSE_ON_ARC:
        return arc._rows(params, chain, q, f, jac, with_jacobian)
    return relative_pose._rows(params, chain, q, f, jac, with_jacobian)


@numba.njit(cache=True)
def distance(kind, params, chain, q, tips, tol):
    """The certified ``d_M`` at ``q`` (tip frames ``tips [T, 4, 4]``): ``d_M``, or an upper bound of
    it where that proves ``tol`` (the door's closed form, :func:`cmpbench.scenarios.arm.arc._distance`)."""
    if kind == UPRIGHT_AXIS:
        return upright._distance(params, tips)
    if kind == POSE_ON_ARC:
        f, jac = np.empty(5), np.empty((5, q.shape[0]))
        arc._rows(params, chain, q, f, jac, False)
        return arc._distance(params, tips, f, tol)
    return relative_pose._distance(params, tips)


@numba.njit(cache=True)
def exact_distance(kind, params, tips):
    """``d_M`` from one state's tip frames ``[T, 4, 4]``."""
    if kind == UPRIGHT_AXIS:
        return upright._distance(params, tips)
    if kind == POSE_ON_ARC:
        return arc._exact_distance(params, tips)
    return relative_pose._distance(params, tips)


@numba.njit(cache=True)
def distances(kind, params, tips):
    """``d_M [N]`` from tip frames ``[N, T, 4, 4]``."""
    out = np.empty(tips.shape[0])
    for i in range(tips.shape[0]):
        out[i] = exact_distance(kind, params, tips[i])
    return out


@numba.njit(cache=True)
def one(kind, params, chain, q, k, with_jacobian):
    f, jac = np.empty(k), np.zeros((k, q.shape[0]))
    rows(kind, params, chain, q, f, jac, with_jacobian)
    return f, jac


@numba.njit(cache=True)
def batch(kind, params, chain, qs, k, with_jacobian):
    n = qs.shape[0]
    f, jac = np.empty((n, k)), np.zeros((n, k, qs.shape[1]))
    for i in range(n):
        rows(kind, params, chain, qs[i], f[i], jac[i], with_jacobian)
    return f, jac


@numba.njit(cache=True)
def newton_step(q, f, jac, lo, hi):
    """One Gauss-Newton step ``q ← clamp(q − Jᵀ (J Jᵀ + 1e-12 I)⁻¹ F)`` in place (Cholesky: the
    system is symmetric positive definite; no allocation beyond the tiny ``k × k`` one)."""
    k, n = jac.shape
    a, y = np.empty((k, k)), np.empty(k)
    for r in range(k):
        for c in range(r + 1):
            a[r, c] = jac[r] @ jac[c] + (1e-12 if r == c else 0.0)
    for j in range(k):
        d = a[j, j]
        for m in range(j):
            d -= a[j, m] * a[j, m]
        a[j, j] = math.sqrt(d)
        for r in range(j + 1, k):
            v = a[r, j]
            for m in range(j):
                v -= a[r, m] * a[j, m]
            a[r, j] = v / a[j, j]
    for r in range(k):           # L z = F
        v = f[r]
        for m in range(r):
            v -= a[r, m] * y[m]
        y[r] = v / a[r, r]
    for r in range(k - 1, -1, -1):   # Lᵀ y = z
        v = y[r]
        for m in range(r + 1, k):
            v -= a[m, r] * y[m]
        y[r] = v / a[r, r]
    for i in range(n):
        step = 0.0
        for r in range(k):
            step += jac[r, i] * y[r]
        q[i] = min(max(q[i] - step, lo[i]), hi[i])


@numba.njit(cache=True)
def project_into(kind, params, chain, q, lo, hi, k, tol, max_iter, f, jac):
    """Gauss-Newton on ``F`` from ``q``, clamped to ``[lo, hi]``, in place (``f [k]``, ``jac [k,
    J]``: scratch); whether it ended at a true root with ``‖F‖ < tol``."""
    q[:] = np.minimum(np.maximum(q, lo), hi)
    for _ in range(max_iter):
        true_root = rows(kind, params, chain, q, f, jac, True)
        if f @ f < tol * tol:
            return true_root
        newton_step(q, f, jac, lo, hi)
    true_root = rows(kind, params, chain, q, f, jac, False)
    return (f @ f < tol * tol) and true_root


@numba.njit(cache=True)
def project(kind, params, chain, q0, lo, hi, k, tol, max_iter):
    """:func:`project_into` on a copy of ``q0``: ``(q, converged)``."""
    q = q0.copy()
    ok = project_into(kind, params, chain, q, lo, hi, k, tol, max_iter, np.empty(k), np.empty((k, q.shape[0])))
    return q, ok
