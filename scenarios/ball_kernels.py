"""Numeric kernels of the ball mechanisms (:mod:`cmpbench.scenarios.ball_mechanism`): the
one-state constraint, Jacobian, projection and validity test compiled with numba (OMPL calls
them once per state, where numpy's per-call overhead would be most of the cost), and the exact
per-segment interval arithmetic of the certified segment check.

Along a straight segment ``u + t w`` (``t ∈ [0, 1]``) every ball and every difference of balls
moves linearly in ``t``, so the tests here are slab tests (Kay & Kajiya), interval
intersections, a convex norm's range and a cubic's extremes — exact, not sampled.
"""
from __future__ import annotations

import numba
import numpy as np

LINK = 1.0
JOINT_RADIUS = 0.2
WALL_WIDTH = 0.5              # the wall's gap reaches z = WALL_WIDTH + JOINT_RADIUS


def cube_hit(u: np.ndarray, w: np.ndarray, h: float) -> np.ndarray:
    """Whether ``u + t w`` (``[..., 3]``) meets the closed cube ``‖·‖_∞ ≤ h`` for some ``t ∈ [0, 1]``
    (closed, so a segment that only touches the demos' open cube is refused: conservative)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (-h - u) / w, (h - u) / w
    still = w == 0
    inside = np.abs(u) <= h
    lo = np.where(still, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
    hi = np.where(still, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
    return np.maximum(lo.max(-1), 0.0) <= np.minimum(hi.min(-1), 1.0)


def interval(u: np.ndarray, w: np.ndarray, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    """The ``t ∈ [0, 1]`` with ``lo ≤ u + t w ≤ hi`` as ``(t0, t1)`` (empty where ``t0 > t1``)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        a, b = (lo - u) / w, (hi - u) / w
    still = w == 0
    inside = (u >= lo) & (u <= hi)
    t0 = np.where(still, np.where(inside, 0.0, 2.0), np.maximum(np.minimum(a, b), 0.0))
    t1 = np.where(still, np.where(inside, 1.0, -1.0), np.minimum(np.maximum(a, b), 1.0))
    return t0, t1


def meets(*intervals) -> np.ndarray:
    lo = np.maximum.reduce([i[0] for i in intervals])
    hi = np.minimum.reduce([i[1] for i in intervals])
    return lo <= hi


def norm_range(u: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least and largest ``‖u + t w‖`` over ``t ∈ [0, 1]`` (``[..., 3]`` → ``[...]``), exactly:
    the norm is convex in ``t``."""
    ww = (w * w).sum(-1)
    t = np.clip(np.divide(-(u * w).sum(-1), ww, out=np.zeros_like(ww), where=ww > 0), 0.0, 1.0)
    low = np.linalg.norm(u + t[..., None] * w, axis=-1)
    high = np.maximum(np.linalg.norm(u, axis=-1), np.linalg.norm(u + w, axis=-1))
    return low, high


def cubic_max_abs(values: np.ndarray) -> np.ndarray:
    """Largest ``|p(t)|`` over ``[0, 1]`` of the cubics through ``values [..., 4]`` at ``t = 0, ⅓,
    ⅔, 1`` (their coefficients by the inverse Vandermonde; extremes at the ends or where
    ``p′ = 0``)."""
    nodes = np.array([0.0, 1 / 3, 2 / 3, 1.0])
    coef = values @ np.linalg.inv(np.vander(nodes, 4, increasing=True)).T        # c0 + c1 t + c2 t² + c3 t³
    c1, c2, c3 = coef[..., 1], coef[..., 2], coef[..., 3]
    best = np.maximum(np.abs(values[..., 0]), np.abs(values[..., 3]))
    disc = 4 * c2**2 - 12 * c3 * c1
    sq = np.sqrt(np.maximum(disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        roots = [np.where(np.abs(c3) > 1e-300, (-2 * c2 + s * sq) / (6 * c3),
                          np.where(np.abs(c2) > 1e-300, -c1 / (2 * c2), 0.0)) for s in (-1.0, 1.0)]
    for t in roots:
        t = np.where((disc >= 0) & np.isfinite(t), np.clip(t, 0.0, 1.0), 0.0)
        best = np.maximum(best, np.abs(coef[..., 0] + t * (c1 + t * (c2 + t * c3))))
    return best * (1 + 1e-9) + 1e-15


# ------------------------------------------------------------ one state (OMPL's callbacks)
@numba.njit(cache=True)
def rows_one(q, nz_row, nz_ball, nz_coef, offset, norm_c, linear, coplanar, out):
    """``F`` of one state into ``out``: the batched rows' arithmetic without numpy's per-call
    overhead (OMPL calls the constraint once per state)."""
    v = offset.copy()
    for k in range(len(nz_row)):
        for a in range(3):
            v[nz_row[k], a] += nz_coef[k] * q[3 * nz_ball[k] + a]
    n_norm = len(norm_c)
    for r in range(n_norm):
        out[r] = np.sqrt(v[r, 0] ** 2 + v[r, 1] ** 2 + v[r, 2] ** 2) - norm_c[r]
    for r in range(linear.shape[0]):
        out[n_norm + r] = linear[r] @ q
    base = n_norm + linear.shape[0]
    for r in range(coplanar.shape[0]):
        i0, i1, i2, i3 = coplanar[r, 0], coplanar[r, 1], coplanar[r, 2], coplanar[r, 3]
        ab = q[3 * i1:3 * i1 + 3] - q[3 * i0:3 * i0 + 3]
        ac = q[3 * i2:3 * i2 + 3] - q[3 * i0:3 * i0 + 3]
        ad = q[3 * i3:3 * i3 + 3] - q[3 * i0:3 * i0 + 3]
        out[base + r] = ((ab[1] * ac[2] - ab[2] * ac[1]) * ad[0] + (ab[2] * ac[0] - ab[0] * ac[2]) * ad[1]
                         + (ab[0] * ac[1] - ab[1] * ac[0]) * ad[2])


@numba.njit(cache=True)
def jacobian_one(q, nz_row, nz_ball, nz_coef, offset, norm_c, linear, coplanar, out):
    """``∂F/∂q`` of one state into ``out`` (zeroed here)."""
    out[:] = 0.0
    v = offset.copy()
    for k in range(len(nz_row)):
        for a in range(3):
            v[nz_row[k], a] += nz_coef[k] * q[3 * nz_ball[k] + a]
    n_norm = len(norm_c)
    for k in range(len(nz_row)):
        r = nz_row[k]
        length = np.sqrt(v[r, 0] ** 2 + v[r, 1] ** 2 + v[r, 2] ** 2)
        if length > 0:
            for a in range(3):
                out[r, 3 * nz_ball[k] + a] = nz_coef[k] * v[r, a] / length
    for r in range(linear.shape[0]):
        out[n_norm + r] = linear[r]
    base = n_norm + linear.shape[0]
    for r in range(coplanar.shape[0]):
        i0, i1, i2, i3 = coplanar[r, 0], coplanar[r, 1], coplanar[r, 2], coplanar[r, 3]
        ab = q[3 * i1:3 * i1 + 3] - q[3 * i0:3 * i0 + 3]
        ac = q[3 * i2:3 * i2 + 3] - q[3 * i0:3 * i0 + 3]
        ad = q[3 * i3:3 * i3 + 3] - q[3 * i0:3 * i0 + 3]
        gb, gc, gd = np.cross(ac, ad), np.cross(ad, ab), np.cross(ab, ac)
        for a in range(3):
            out[base + r, 3 * i1 + a] += gb[a]
            out[base + r, 3 * i2 + a] += gc[a]
            out[base + r, 3 * i3 + a] += gd[a]
            out[base + r, 3 * i0 + a] -= gb[a] + gc[a] + gd[a]


@numba.njit(cache=True)
def project_one(q, nz_row, nz_ball, nz_coef, offset, norm_c, linear, coplanar, tol, max_iter):
    """OMPL's ``Constraint::project`` on one state, in place: Newton with minimum-norm steps
    ``J⁺F = Jᵀ(JJᵀ)⁻¹F`` (its ``jacobiSvd().solve``; ``JJᵀ`` gets ``10⁻¹²·I`` against a
    rank-deficient ``J``, as :meth:`BallMechanism._newton`) while ``‖F‖ ≥ tol``, at most
    ``max_iter`` steps; whether ``‖F‖ < tol`` at the end (False once a step leaves the reals).
    Loops, not LAPACK: at these sizes its call overhead is most of the cost."""
    k, m = len(norm_c) + linear.shape[0] + coplanar.shape[0], len(q)
    f, jac, gram, low, y = np.empty(k), np.empty((k, m)), np.empty((k, k)), np.zeros((k, k)), np.empty(k)
    rows_one(q, nz_row, nz_ball, nz_coef, offset, norm_c, linear, coplanar, f)
    done = 0
    while f @ f >= tol * tol and done < max_iter:
        done += 1
        jacobian_one(q, nz_row, nz_ball, nz_coef, offset, norm_c, linear, coplanar, jac)
        for i in range(k):                      # JJᵀ + 1e-12 I, then its Cholesky factor
            for j in range(i + 1):
                s = 1e-12 if i == j else 0.0
                for c in range(m):
                    s += jac[i, c] * jac[j, c]
                gram[i, j] = s
        for i in range(k):
            for j in range(i + 1):
                s = gram[i, j]
                for c in range(j):
                    s -= low[i, c] * low[j, c]
                if i == j:
                    low[i, i] = np.sqrt(s) if s > 0 else np.nan
                else:
                    low[i, j] = s / low[j, j]
        for i in range(k):                      # y = (LLᵀ)⁻¹ f
            s = f[i]
            for c in range(i):
                s -= low[i, c] * y[c]
            y[i] = s / low[i, i]
        for i in range(k - 1, -1, -1):
            s = y[i]
            for c in range(i + 1, k):
                s -= low[c, i] * y[c]
            y[i] = s / low[i, i]
        for i in range(k):                      # q -= Jᵀ y
            for c in range(m):
                q[c] -= y[i] * jac[i, c]
        rows_one(q, nz_row, nz_ball, nz_coef, offset, norm_c, linear, coplanar, f)
    return f @ f < tol * tol


@numba.njit(cache=True)
def free_one(q, n_balls, walls, wall_shell):
    """:meth:`BallMechanism.collision_free` of one state (the same tests, in loops)."""
    for i in range(n_balls):
        if q[3 * i + 2] < 0:
            return False
    for i in range(n_balls - 1):
        if abs(q[3 * i]) < JOINT_RADIUS and abs(q[3 * i + 1]) < JOINT_RADIUS and abs(q[3 * i + 2]) < JOINT_RADIUS:
            return False
        for j in range(i + 1, n_balls):
            if (abs(q[3 * i] - q[3 * j]) < JOINT_RADIUS and abs(q[3 * i + 1] - q[3 * j + 1]) < JOINT_RADIUS
                    and abs(q[3 * i + 2] - q[3 * j + 2]) < JOINT_RADIUS):
                return False
    for i in range(n_balls):
        x, y, z = q[3 * i], q[3 * i + 1], q[3 * i + 2]
        if np.sqrt(x * x + y * y + z * z) >= wall_shell:
            for w in range(walls.shape[0]):
                if abs(x - walls[w, 0]) <= walls[w, 1] and not (z <= WALL_WIDTH + JOINT_RADIUS and walls[w, 2] * y < 0):
                    return False
    return True
