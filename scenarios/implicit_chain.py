"""``chain-l{L}-w{W}-e{E}-v1`` and ``parallel-l{N}-c{C}-v1``: the implicit kinematic chain and the
parallel mechanism of OMPL's constrained-planning demos (``ConstrainedPlanningImplicitChain``
and ``ConstrainedPlanningImplicitParallel``), the benchmark problems of Kingston, Moll &
Kavraki, "Exploring implicit spaces for constrained sampling-based planning" (IJRR 2019).
Page: ``scenarios/docs/chain.md``.

Both are *balls in R³ joined by unit links*, the configuration the stacked ball centres
(ambient dimension 3 × balls), every constraint an implicit equation on them:

* **chain**: ``L`` balls ``p_0 … p_{L−1}`` hang from the origin, ``‖p_i − p_{i−1}‖ = 1`` (``p_{−1}``
  = 0); extra equation 1 puts the end ball on the sphere ``‖p_{L−1}‖ = L − 2``; extras 2–4 tie
  the balls ``o = L − 5`` … ``o + 3``: ``z_o = z_{o+1}``, ``x_{o+1} = x_{o+2}``, ``z_{o+2} = z_{o+3}``.
  ``W`` walls stand on the sphere: wall ``i`` is the slab ``|x − c_i| ≤ r/8 + 0.2`` at
  ``c_i = −r + (i + 1) · 2r/(W + 1)`` (``r = L − 2``), closed above ``z > 0.7`` and, below, on the
  side ``y ≥ 0`` (even ``i``) or ``y ≤ 0`` (odd ``i``); it is tested, as in the demo, only for balls
  with ``‖p‖ ≥ r − 0.2``. The demo's start (the chain along +x, its last three balls bent round
  to the sphere) and goal (its mirror image along −x) are query ``ompl-0``.
* **parallel**: ``C`` chains of ``N`` balls (``N`` odd) hang from the unit points ``o_c`` of the
  xy-plane at angles ``2πc/C``; their tips ``t_c`` lie at distance 1 from their centroid and, for
  ``C ≥ 4``, every four consecutive tips are coplanar (``(t_{i+1} − t_i) × (t_{i+2} − t_i) ·
  (t_{i+3} − t_i) = 0``). The demo's start and goal are query ``ompl-0``.

Validity, as in the demos: every ball has ``z ≥ 0`` (the ground); no ball but the last lies
within the open cube ``‖p‖_∞ < 0.2`` round the origin; no two balls lie within ``‖p_i − p_j‖_∞
< 0.2`` of each other (the demos' ball–ball test is this Chebyshev cube, joint radius 0.2); the
bounds are the demos' boxes (chain: ball ``i`` in ``[−i − 1, i + 1]³``; parallel: ``[−i − 2,
i + 2]³``).

**Constraint and d_M.** The rows ``F`` are the demos' functions, in their order (links, then the
sphere, then the extras; chains, then the platform), each in length units; the Jacobian is
analytic (the platform's, which the demo leaves to OMPL's finite differences, included). No
closed-form distance to these manifolds exists, so ``d_M(q) = ‖F(q)‖₂``, the residual norm — what
OMPL's ``Constraint::distance`` measures — with tolerance ``δ = 0.01`` (a link 1 % too long or
short). OMPL's projected states satisfy ``‖F‖ ≤ 10⁻⁴``.

**Certified segments** (:meth:`BallMechanism.certify_segments`) are exact: along a segment every
ball, and every difference of balls, moves linearly in the segment parameter ``t``, so the
ground, the bounds (endpoints), the origin cube and the ball–ball cubes are slab tests (Kay &
Kajiya), each wall a union of interval intersections (its slab and sides are linear, the shell
``‖p‖ ≥ r − 0.2`` a quadratic in ``t``). Each norm row ``‖u + t w‖ − c`` is convex in ``t``: its
maximum is at an end, its minimum at ``t* = −u·w/‖w‖²``; the linear rows are extreme at the ends;
a coplanarity row is a cubic in ``t`` whose extremes are at the ends or at the roots of its
derivative. The per-row maxima bound ``‖F‖₂`` along the piece; a piece whose bound exceeds
``δ`` is bisected (:func:`cmpbench.certify.certify_by_bisection`).
"""
from __future__ import annotations

import numba
import numpy as np
import torch

from cmpbench.certify import certify_by_bisection
from cmpbench.queries import query_record, random_pairs
from cmpbench.scenario import Scenario, as_batch
from cmpbench.scenarios.hard_splits import hard_queries, sampled_path_valid
from cmpbench.types import CmpbenchError

LINK = 1.0
JOINT_RADIUS = 0.2
WALL_WIDTH = 0.5              # the wall's gap reaches z = WALL_WIDTH + JOINT_RADIUS
TOLERANCE = 0.01
RESOLUTION = 0.05
GOAL_RADIUS = 0.1
NEWTON_TOL = 1e-12
#: Bisections of a segment's residual bound before it is called uncertifiable.
MAX_DEPTH = 12


def _stack(rows: list, like) -> np.ndarray | torch.Tensor:
    return torch.stack(rows, dim=-1) if isinstance(like, torch.Tensor) else np.stack(rows, axis=-1)


def _norm(v):
    return (v * v).sum(-1) ** 0.5


def _triple(a, b, c):
    """``(a × b) · c`` over the last axis (numpy or torch)."""
    return ((a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]) * c[..., 0]
            + (a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]) * c[..., 1]
            + (a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]) * c[..., 2])


def _cross(a, b):
    return np.cross(a, b)


def _cube_hit(u: np.ndarray, w: np.ndarray, h: float) -> np.ndarray:
    """Whether ``u + t w`` (``[..., 3]``) meets the closed cube ``‖·‖_∞ ≤ h`` for some ``t ∈ [0, 1]``
    (closed, so a segment that only touches the demos' open cube is refused: conservative)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (-h - u) / w, (h - u) / w
    still = w == 0
    inside = np.abs(u) <= h
    lo = np.where(still, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
    hi = np.where(still, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
    return np.maximum(lo.max(-1), 0.0) <= np.minimum(hi.min(-1), 1.0)


def _interval(u: np.ndarray, w: np.ndarray, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    """The ``t ∈ [0, 1]`` with ``lo ≤ u + t w ≤ hi`` as ``(t0, t1)`` (empty where ``t0 > t1``)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        a, b = (lo - u) / w, (hi - u) / w
    still = w == 0
    inside = (u >= lo) & (u <= hi)
    t0 = np.where(still, np.where(inside, 0.0, 2.0), np.maximum(np.minimum(a, b), 0.0))
    t1 = np.where(still, np.where(inside, 1.0, -1.0), np.minimum(np.maximum(a, b), 1.0))
    return t0, t1


def _meets(*intervals) -> np.ndarray:
    lo = np.maximum.reduce([i[0] for i in intervals])
    hi = np.minimum.reduce([i[1] for i in intervals])
    return lo <= hi


def _norm_range(u: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least and largest ``‖u + t w‖`` over ``t ∈ [0, 1]`` (``[..., 3]`` → ``[...]``), exactly:
    the norm is convex in ``t``."""
    ww = (w * w).sum(-1)
    t = np.clip(np.divide(-(u * w).sum(-1), ww, out=np.zeros_like(ww), where=ww > 0), 0.0, 1.0)
    low = np.linalg.norm(u + t[..., None] * w, axis=-1)
    high = np.maximum(np.linalg.norm(u, axis=-1), np.linalg.norm(u + w, axis=-1))
    return low, high


def _cubic_max_abs(values: np.ndarray) -> np.ndarray:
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
def _rows_one(q, nz_row, nz_ball, nz_coef, offset, norm_c, linear, coplanar, out):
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
def _jacobian_one(q, nz_row, nz_ball, nz_coef, offset, norm_c, linear, coplanar, out):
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
def _project_one(q, nz_row, nz_ball, nz_coef, offset, norm_c, linear, coplanar, tol, max_iter):
    """OMPL's ``Constraint::project`` on one state, in place: Newton with minimum-norm steps
    ``J⁺F = Jᵀ(JJᵀ)⁻¹F`` (its ``jacobiSvd().solve``; ``JJᵀ`` gets ``10⁻¹²·I`` against a
    rank-deficient ``J``, as :meth:`BallMechanism._newton`) while ``‖F‖ ≥ tol``, at most
    ``max_iter`` steps; whether ``‖F‖ < tol`` at the end (False once a step leaves the reals).
    Loops, not LAPACK: at these sizes its call overhead is most of the cost."""
    k, m = len(norm_c) + linear.shape[0] + coplanar.shape[0], len(q)
    f, jac, gram, low, y = np.empty(k), np.empty((k, m)), np.empty((k, k)), np.zeros((k, k)), np.empty(k)
    _rows_one(q, nz_row, nz_ball, nz_coef, offset, norm_c, linear, coplanar, f)
    done = 0
    while f @ f >= tol * tol and done < max_iter:
        done += 1
        _jacobian_one(q, nz_row, nz_ball, nz_coef, offset, norm_c, linear, coplanar, jac)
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
        _rows_one(q, nz_row, nz_ball, nz_coef, offset, norm_c, linear, coplanar, f)
    return f @ f < tol * tol


@numba.njit(cache=True)
def _free_one(q, n_balls, walls, wall_shell):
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


class BallMechanism(Scenario):
    """Balls in R³ under implicit equations, as in OMPL's chain and parallel demos.

    A subclass sets, in ``__init__``, ``n_balls``; ``anchors [A, 3]`` (fixed points); the *norm
    rows* ``‖Σ_j M[r, j] P_j‖ − c_r`` over the balls and anchors ``P`` (``M [R, n_balls + A]``,
    ``c [R]``), the *linear rows* ``A_lin q`` (``[R₂, m]``), the *coplanarity rows* as ball
    quadruples ``[R₃, 4]``; ``bounds`` and ``walls`` (``[W, 3]``: centre ``x``, half thickness, side
    ``±1``) with ``wall_shell`` (the least ``‖p‖`` at which a ball meets them)."""

    capabilities = frozenset({"implicit_constraint", "obstacles", "own_projection"})
    hard_count = 10
    walk_drift = 0.0

    walls = np.zeros((0, 3))
    wall_shell = np.inf
    linear = np.zeros((0, 0))
    coplanar = np.zeros((0, 4), dtype=int)

    def _setup(self) -> None:
        self.dim = 3 * self.n_balls
        self.constraint_dim = len(self.norm_c) + len(self.linear) + len(self.coplanar)
        self.tolerance, self.resolution, self.goal_radius = TOLERANCE, RESOLUTION, GOAL_RADIUS
        self._mb = self.norm_m[:, :self.n_balls]
        self._offset = self.norm_m[:, self.n_balls:] @ self.anchors        # [R, 3]
        self._pairs = np.triu_indices(self.n_balls, 1)
        rows, balls = np.nonzero(self._mb)
        self._one = (rows.astype(np.int64), balls.astype(np.int64), self._mb[rows, balls].copy(),
                     np.ascontiguousarray(self._offset), np.asarray(self.norm_c, dtype=np.float64),
                     np.ascontiguousarray(self.linear.reshape(-1, self.dim), dtype=np.float64),
                     np.ascontiguousarray(self.coplanar, dtype=np.int64))
        # Compile (or load from numba's cache) the one-state kernels now, not inside a planner's budget.
        # OMPL hands its callbacks read-only views, a type of their own to numba: both kinds.
        frozen = np.ones(self.dim)
        frozen.setflags(write=False)
        for probe in (np.ones(self.dim), frozen):
            _rows_one(probe, *self._one, np.empty(self.constraint_dim))
            _jacobian_one(probe, *self._one, np.empty((self.constraint_dim, self.dim)))
            _free_one(probe, self.n_balls, self.walls, self.wall_shell)
        _project_one(np.ones(self.dim), *self._one, 1e-4, 1)

    # ------------------------------------------------------------------------ rows
    def _vectors(self, q):
        """The norm rows' vectors ``[N, R, 3]`` (linear in ``q``), numpy or torch."""
        balls = q.reshape(q.shape[0], self.n_balls, 3)
        if isinstance(q, torch.Tensor):
            mb, off = torch.as_tensor(self._mb, dtype=q.dtype), torch.as_tensor(self._offset, dtype=q.dtype)
            return mb @ balls + off
        return self._mb @ balls + self._offset

    def _coplanar_values(self, balls):
        a, b, c, d = (balls[:, self.coplanar[:, k]] for k in range(4))
        return _triple(b - a, c - a, d - a)                                  # (ab × ac) · ad

    def _rows(self, q):
        """``F [N, k]`` for ``q [N, m]`` (numpy or torch)."""
        parts = [_norm(self._vectors(q)) - (torch.as_tensor(self.norm_c, dtype=q.dtype)
                                             if isinstance(q, torch.Tensor) else self.norm_c)]
        if len(self.linear):
            parts.append(q @ (torch.as_tensor(self.linear.T, dtype=q.dtype) if isinstance(q, torch.Tensor)
                              else self.linear.T))
        if len(self.coplanar):
            parts.append(self._coplanar_values(q.reshape(q.shape[0], self.n_balls, 3)))
        return torch.cat(parts, dim=-1) if isinstance(q, torch.Tensor) else np.concatenate(parts, axis=-1)

    def constraint(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=np.float64)
        if q.ndim == 1:
            out = np.empty(self.constraint_dim)
            _rows_one(as_batch(q, self.dim)[0], *self._one, out)
            return out
        return self._rows(as_batch(q, self.dim))

    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=np.float64)
        if q.ndim == 1:
            out = np.empty((self.constraint_dim, self.dim))
            _jacobian_one(as_batch(q, self.dim)[0], *self._one, out)
            return out
        single = False
        q = as_batch(q, self.dim)
        n, nb = len(q), self.n_balls
        v = self._vectors(q)
        length = np.linalg.norm(v, axis=-1, keepdims=True)
        unit = np.divide(v, length, out=np.zeros_like(v), where=length > 0)
        rows, balls = np.nonzero(self._mb)
        norm_jac = np.zeros((n, len(self.norm_c), nb, 3))
        norm_jac[:, rows, balls] = self._mb[rows, balls][:, None] * unit[:, rows]
        jac = [norm_jac.reshape(n, len(self.norm_c), 3 * nb)]
        if len(self.linear):
            jac.append(np.broadcast_to(self.linear, (n, *self.linear.shape)))
        if len(self.coplanar):
            balls = q.reshape(n, nb, 3)
            a, b, c, d = (balls[:, self.coplanar[:, k]] for k in range(4))
            gb, gc, gd = _cross(c - a, d - a), _cross(d - a, b - a), _cross(b - a, c - a)
            rows = np.zeros((n, len(self.coplanar), nb, 3))
            for k, grad in ((1, gb), (2, gc), (3, gd), (0, -(gb + gc + gd))):
                np.add.at(rows, (slice(None), np.arange(len(self.coplanar)), self.coplanar[:, k]), grad)
            jac.append(rows.reshape(n, len(self.coplanar), 3 * nb))
        out = np.concatenate(jac, axis=1)
        return out[0] if single else out

    def project(self, q: np.ndarray, *, tol: float | None = None, max_iter: int = 50) -> tuple[np.ndarray, bool]:
        """The Gauss–Newton projection of :meth:`Scenario.project` (OMPL's), compiled: one call
        per projection instead of two per Newton step, which is what OMPL's projected space
        and ``cbirrt`` spend most of their time on."""
        q = np.array(q, dtype=np.float64).reshape(self.dim)
        ok = _project_one(q, *self._one, self.tolerance * 1e-3 if tol is None else tol, max_iter)
        return q, bool(ok)

    def manifold_distance_torch(self, q: torch.Tensor) -> torch.Tensor:
        """``‖F(q)‖₂``, the residual norm (no closed-form distance exists)."""
        return _norm(self._rows(q))

    def manifold_distance_numpy(self, q: np.ndarray) -> np.ndarray:
        return np.linalg.norm(self._rows(as_batch(q, self.dim)), axis=-1)

    # -------------------------------------------------------------------- validity
    def collision_free(self, q: np.ndarray) -> np.ndarray:
        """The demos' test: ground, the origin cube (every ball but the last), ball–ball cubes,
        and the walls for balls on or outside the shell."""
        q = as_batch(q, self.dim)
        if len(q) <= 4:                 # OMPL's one state per call: loops, not numpy's overhead
            return np.array([_free_one(x, self.n_balls, self.walls, self.wall_shell) for x in q], dtype=bool)
        out = np.empty(len(q), dtype=bool)
        for s in range(0, len(q), 4096):
            balls = q[s:s + 4096].reshape(-1, self.n_balls, 3)
            ok = (balls[:, :, 2] >= 0).all(1) & (np.abs(balls[:, :-1]).max(-1) >= JOINT_RADIUS).all(1)
            i, j = self._pairs
            state, pair = np.nonzero(np.abs(balls[:, i, 0] - balls[:, j, 0]) < JOINT_RADIUS)   # x first: few pass
            near = (np.abs(balls[state, i[pair], 1:] - balls[state, j[pair], 1:]) < JOINT_RADIUS).all(-1)
            ok[state[near]] = False
            if len(self.walls):
                shell = np.linalg.norm(balls, axis=-1) >= self.wall_shell                   # [N, n]
                x, y, z = balls[..., 0, None], balls[..., 1, None], balls[..., 2, None]
                slab = np.abs(x - self.walls[:, 0]) <= self.walls[:, 1]                     # [N, n, W]
                closed = (z > WALL_WIDTH + JOINT_RADIUS) | (self.walls[:, 2] * y >= 0)      # not the gap
                ok &= ~(shell[..., None] & slab & closed).any((1, 2))
            out[s:s + 4096] = ok
        return out

    def clearance(self, q: torch.Tensor) -> torch.Tensor:
        """A lower bound on the C-space distance to the colliding states (negative in them): the
        least of the demos' tests' margins, each scaled to be 1-Lipschitz in ``q`` — the ground
        ``z_i``, the origin cube ``‖p_i‖_∞ − 0.2``, the ball–ball cubes ``(‖p_i − p_j‖_∞ − 0.2) / √2``
        and, per ball and wall, the largest of the margins to its slab, to the shell and to its
        gap (a ball is clear of a wall when it is clear of any of the three)."""
        balls = q.reshape(q.shape[0], self.n_balls, 3)
        terms = [balls[..., 2].min(-1).values, (balls[:, :-1].abs().amax(-1) - JOINT_RADIUS).min(-1).values]
        i, j = np.triu_indices(self.n_balls, 1)
        if len(i):
            terms.append(((balls[:, i] - balls[:, j]).abs().amax(-1).min(-1).values - JOINT_RADIUS) / np.sqrt(2))
        if len(self.walls):
            walls = torch.as_tensor(self.walls, dtype=q.dtype, device=q.device)
            x, y, z = balls[..., 0, None], balls[..., 1, None], balls[..., 2, None]
            slab = (x - walls[:, 0]).abs() - walls[:, 1]
            shell = self.wall_shell - balls.norm(dim=-1)[..., None]
            gap = torch.minimum(WALL_WIDTH + JOINT_RADIUS - z, -walls[:, 2] * y)
            terms.append(torch.maximum(torch.maximum(slab, shell), gap).amin((1, 2)))
        return torch.stack(terms, dim=-1).min(-1).values

    def _segments_collide(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Exact per-segment collision test ``[S]`` (closed sets: touching counts as a hit)."""
        ua, w = a.reshape(len(a), self.n_balls, 3), (b - a).reshape(len(a), self.n_balls, 3)
        hit = ~(self.is_valid(a) & self.is_valid(b))            # bounds and ground are linear: ends suffice
        hit |= _cube_hit(ua[:, :-1], w[:, :-1], JOINT_RADIUS).any(1)
        i, j = np.triu_indices(self.n_balls, 1)
        hit |= _cube_hit(ua[:, i] - ua[:, j], w[:, i] - w[:, j], JOINT_RADIUS).any(1)
        for centre, half, side in self.walls:
            x = _interval(ua[..., 0], w[..., 0], centre - half, centre + half)
            high = _interval(ua[..., 2], w[..., 2], WALL_WIDTH + JOINT_RADIUS, np.inf)
            closed_side = (_interval(ua[..., 1], w[..., 1], 0.0, np.inf) if side > 0
                           else _interval(ua[..., 1], w[..., 1], -np.inf, 0.0))
            # the shell ‖u + t w‖ ≥ wall_shell is {f(t) = aa t² + bb t + cc ≥ 0} = [0, t1] ∪ [t2, 1]
            aa, bb = (w * w).sum(-1), 2 * (ua * w).sum(-1)
            cc = (ua * ua).sum(-1) - self.wall_shell**2
            disc = bb**2 - 4 * aa * cc
            sq = np.sqrt(np.maximum(disc, 0.0))
            moving = aa > 0
            safe = np.where(moving, 2 * aa, 1.0)
            t1, t2 = (-bb - sq) / safe, (-bb + sq) / safe
            whole = (~moving & (cc >= 0)) | (moving & (disc <= 0))
            none = ~moving & (cc < 0)
            pieces = [(np.zeros_like(t1), np.where(whole, 1.0, np.where(none, -1.0, np.minimum(t1, 1.0)))),
                      (np.where(whole | none, 2.0, np.maximum(t2, 0.0)), np.ones_like(t2))]
            for piece in pieces:
                hit |= (_meets(piece, x, high) | _meets(piece, x, closed_side)).any(1)
        return hit

    def _residual_bound(self, qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
        """An upper bound on ``‖F‖₂`` along each piece ``qa → qb`` (per-row exact maxima)."""
        va, vb = self._vectors(qa), self._vectors(qb)
        low, high = _norm_range(va, vb - va)
        rows = [np.maximum(high - self.norm_c, self.norm_c - low)]
        if len(self.linear):
            rows.append(np.maximum(np.abs(qa @ self.linear.T), np.abs(qb @ self.linear.T)))
        if len(self.coplanar):
            nodes = [qa + t * (qb - qa) for t in (0.0, 1 / 3, 2 / 3, 1.0)]
            vals = np.stack([self._coplanar_values(x.reshape(len(x), self.n_balls, 3)) for x in nodes], axis=-1)
            rows.append(_cubic_max_abs(vals))
        return np.linalg.norm(np.concatenate(rows, axis=1), axis=1) * (1 + 1e-12) + 1e-15

    def certify_segments(self, a: np.ndarray, b: np.ndarray) -> list[str]:
        """Exact collision tests on each whole segment; the residual bound by bisection (module doc)."""
        a, b = as_batch(a, self.dim), as_batch(b, self.dim)
        tol = self.tolerance
        hit = self._segments_collide(a, b)

        def evaluate(q):
            d = self.manifold_distance_numpy(q)
            return ["" if x <= tol else f"leaves the manifold: d_M {x:.3g} > tolerance {tol:.3g}" for x in d], d[:, None]

        verdict = certify_by_bisection(a, b, evaluate, lambda qa, qb, va, vb: self._residual_bound(qa, qb) <= tol,
                                       initial_step=np.inf, max_depth=MAX_DEPTH)
        return [("out of bounds or in collision along the segment" if h else v) for v, h in zip(verdict, hit)]

    # -------------------------------------------------------------------- sampling
    def _newton(self, q: np.ndarray, iterations: int = 50, tol: float = NEWTON_TOL) -> tuple[np.ndarray, np.ndarray]:
        """Batched Gauss–Newton (minimum-norm steps ``J⁺F``, as OMPL's projection and
        :meth:`Scenario.project`) ``[N, m]``; returns the states and where ``‖F‖ < tol``."""
        q = q.copy()
        for _ in range(iterations):
            f = self._rows(q)
            todo = np.linalg.norm(f, axis=1) >= tol
            if not todo.any():
                break
            jac = self.constraint_jacobian(q[todo])
            jjt = jac @ jac.transpose(0, 2, 1) + 1e-12 * np.eye(self.constraint_dim)
            q[todo] -= (jac.transpose(0, 2, 1) @ np.linalg.solve(jjt, f[todo][..., None]))[..., 0]
        ok = np.isfinite(q).all(1)
        ok[ok] = np.linalg.norm(self._rows(q[ok]), axis=1) < tol
        return q, ok

    def is_hard_query(self, start: np.ndarray, goal: np.ndarray) -> bool:
        """The default *projected chord fails* rule, with the chord's samples projected in one
        batch (the same Gauss–Newton iteration and acceptance as :meth:`Scenario.project`)."""
        k = max(2, int(np.ceil(np.linalg.norm(goal - start) / self.resolution)) + 1)
        line = start + np.linspace(0.0, 1.0, k)[:, None] * (goal - start)
        inner, ok = self._newton(line[1:-1], tol=self.tolerance * 1e-3)
        if not ok.all():
            return True
        return not sampled_path_valid(self, np.concatenate([start[None], inner, goal[None]]))

    def sample_on_manifold(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Random states projected onto the manifold by Newton (OMPL's projection), kept where
        valid. The random states are random walks of unit links from the anchors, stepping
        upwards where a step would go below the ground, with a drift ``walk_drift`` towards a
        random upward direction (from a walk without drift, Newton fails on 99 % of 20-link
        chains, which must reach out to the sphere of radius 18)."""
        out = np.empty((0, self.dim))
        for _ in range(200):
            if len(out) >= n:
                return out[:n]
            q, ok = self._newton(self._random_walks(max(16, 4 * n), rng))
            q = q[ok]
            out = np.concatenate([out, q[self.is_valid(q)]])
        raise CmpbenchError(f"{self.id}: could not draw {n} valid samples on the manifold")

    def _random_walks(self, n: int, rng: np.random.Generator) -> np.ndarray:
        balls = np.empty((n, self.n_balls, 3))
        for chain in self.chains:
            pos = np.broadcast_to(self.anchors[chain[0]], (n, 3)).copy()
            drift = rng.normal(size=(n, 3))
            drift[:, 2] = np.abs(drift[:, 2])
            drift *= self.walk_drift / np.linalg.norm(drift, axis=1, keepdims=True)
            for i in chain[1]:
                step = rng.normal(size=(n, 3)) + drift
                step /= np.linalg.norm(step, axis=1, keepdims=True)
                step[:, 2] = np.where(pos[:, 2] + step[:, 2] < 0, np.abs(step[:, 2]), step[:, 2])
                pos = pos + LINK * step
                balls[:, i] = pos
        return balls.reshape(n, self.dim)

    # --------------------------------------------------------------------- queries
    n_test, n_train, n_warmup = 20, 40, 5

    def generate_queries(self) -> dict:
        """The demo's start and goal (``ompl-0``), then random valid pairs for every split; the
        hard split keeps pairs whose projected chord fails (the default rule)."""
        rng = np.random.default_rng(self.query_seed)
        start, goal = self.demo_start_goal()
        test = [query_record("ompl-0", start, goal)] + random_pairs(self, rng, self.n_test - 1, "test")
        return {"scenario": self.id, "seed": self.query_seed,
                "generator": f"cmpbench.scenarios.implicit_chain:{type(self).__name__}.generate_queries",
                "splits": {"test": test, "train": random_pairs(self, rng, self.n_train, "train"),
                           "warmup": random_pairs(self, rng, self.n_warmup, "warmup"),
                           "hard": hard_queries(self, self.query_seed)}}

    def render(self, paths, file, *, title=None, labels=None) -> None:
        """The balls (ground, sphere and walls for the chain) at each path's start, end and a few
        states between, and each path's end-ball trace."""
        _render(self, paths, file, title, labels)


class ChainScenario(BallMechanism):
    """OMPL's implicit chain: ``links`` balls, ``walls`` walls on the sphere, ``extra`` extra
    equations (1–4; the sphere is extra 1)."""

    links: int
    n_walls: int
    extra: int
    walk_drift = 2.0

    def __init__(self) -> None:
        L, W, E = self.links, self.n_walls, self.extra
        if not (1 <= E <= 4 and 0 <= W <= 2 and L >= (5 if E >= 2 else 3)):
            raise CmpbenchError(f"chain dials L={L}, W={W}, E={E} are outside the demo's range "
                                "(extra 1-4, walls 0-2, links ≥ 5 with extra ≥ 2)")
        self.n_balls = L
        self.radius = float(L - 2)
        self.anchors = np.zeros((1, 3))
        m = np.zeros((L + 1, L + 1))
        for i in range(L):
            m[i, i] = 1.0
            m[i, i - 1 if i else L] -= 1.0        # p_{-1} is the anchor (origin), column L
        m[L, L - 1] = 1.0
        self.norm_m, self.norm_c = m, np.array([LINK] * L + [self.radius])
        o = L - 5
        lin = []
        for k, (ball, axis) in enumerate(((o, 2), (o + 1, 0), (o + 2, 2))[:E - 1]):
            row = np.zeros(3 * L)
            row[3 * ball + axis], row[3 * (ball + 1) + axis] = 1.0, -1.0
            lin.append(row)
        self.linear = np.array(lin).reshape(-1, 3 * L)
        step = 2 * self.radius / (W + 1)
        self.walls = np.array([[-self.radius + (i + 1) * step, self.radius / 8 + JOINT_RADIUS, 1.0 if i % 2 == 0 else -1.0]
                               for i in range(W)]).reshape(-1, 3)
        self.wall_shell = self.radius - JOINT_RADIUS
        self.chains = [(0, list(range(L)))]
        self.bounds = np.repeat(np.arange(1, L + 1, dtype=float), 3)[:, None] * np.array([-1.0, 1.0])
        self._setup()

    def demo_start_goal(self) -> tuple[np.ndarray, np.ndarray]:
        L = self.links
        start = np.zeros((L, 3))
        start[:L - 3, 0] = np.arange(1, L - 2)
        start[L - 3] = (L - 3, -1, 0)
        start[L - 2] = (L - 2, -1, 0)
        start[L - 1] = (L - 2, 0, 0)
        goal = start * np.array([-1.0, -1.0, 1.0])
        return start.ravel(), goal.ravel()

    @property
    def query_seed(self) -> int:
        return 20261217 + 1000 * self.links + 100 * self.n_walls + 10 * self.extra


class ParallelScenario(BallMechanism):
    """OMPL's parallel mechanism: ``chains`` chains of ``links`` balls sharing a platform."""

    links: int
    n_chains: int

    def __init__(self) -> None:
        N, C = self.links, self.n_chains
        if N % 2 == 0 or C < 3:
            raise CmpbenchError(f"parallel dials N={N}, C={C}: the demo needs an odd number of links and ≥ 3 chains")
        self.n_balls = N * C
        angles = 2 * np.pi * np.arange(C) / C
        self.offsets = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(C)])
        self.anchors = self.offsets
        nb = self.n_balls
        m = np.zeros((nb + C, nb + C))
        for c in range(C):
            for i in range(N):
                r, ball = c * N + i, c * N + i
                m[r, ball] = 1.0
                m[r, ball - 1 if i else nb + c] -= 1.0
        tips = [c * N + N - 1 for c in range(C)]
        for c in range(C):
            m[nb + c, tips] += 1.0 / C
            m[nb + c, tips[c]] -= 1.0
        self.norm_m, self.norm_c = m, np.ones(nb + C)
        self.coplanar = np.array([[tips[i], tips[i + 1], tips[i + 2], tips[i + 3]] for i in range(C - 3)],
                                 dtype=int).reshape(-1, 4)
        self.chains = [(c, list(range(c * N, (c + 1) * N))) for c in range(C)]
        per_ball = np.tile(np.arange(2, N + 2, dtype=float), C)
        self.bounds = np.repeat(per_ball, 3)[:, None] * np.array([-1.0, 1.0])
        self._setup()

    def demo_start_goal(self) -> tuple[np.ndarray, np.ndarray]:
        """The demo's ``getStart``/``getGoal`` (its goal for ``links = 7`` is a special shape;
        the sizes here use its general one)."""
        N = self.links
        angle = np.pi / 16
        start, goal = np.zeros((self.n_chains, N, 3)), np.zeros((self.n_chains, N, 3))
        up = np.array([0.0, 0.0, LINK])
        for c, o in enumerate(self.offsets):
            axis = np.array([-o[1], o[0], 0.0])                  # o turned by π/2 about z
            joint = o + _rotate(up, axis, angle)
            for i in range(N):
                start[c, i] = joint
                joint = joint + (up if i < N - 2 else _rotate(up, axis, -angle))
            joint = 2 * o
            for i in range(N // 2):
                goal[c, i] = joint
                joint = joint + o
            joint = joint + up - o
            for i in range(N // 2, N):
                goal[c, i] = joint
                joint = joint - o
        return start.ravel(), goal.ravel()

    @property
    def query_seed(self) -> int:
        return 20261218 + 100 * self.links + self.n_chains


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' rotation of ``v`` about the unit ``axis``."""
    return v * np.cos(angle) + np.cross(axis, v) * np.sin(angle) + axis * (axis @ v) * (1 - np.cos(angle))


# ------------------------------------------------------------------------------ the ids
class ChainL4(ChainScenario):
    """OMPL's implicit chain: 4 balls (ambient 12), 2 walls, 1 extra equation."""

    id, links, n_walls, extra = "chain-l4-w2-e1-v1", 4, 2, 1
    query_sha256 = "a4e46e38b16a502f3a7af8f0d8da5783c743db27e69af40221081c27e2f747f7"


class ChainL5(ChainScenario):
    """OMPL's implicit chain: 5 balls (ambient 15), 2 walls, 1 extra equation."""

    id, links, n_walls, extra = "chain-l5-w2-e1-v1", 5, 2, 1
    query_sha256 = "66188118bbf14f322f120033b761b78ccd919bc750c482657840f92d711217c4"


class ChainL5E2(ChainScenario):
    """OMPL's implicit chain: 5 balls (ambient 15), 2 walls, 2 extra equations."""

    id, links, n_walls, extra = "chain-l5-w2-e2-v1", 5, 2, 2
    query_sha256 = "667ef3376014675d591196805d303369502f7e3e8877ca00bcb111748e81472e"


class ChainL5E3(ChainScenario):
    """OMPL's implicit chain: 5 balls (ambient 15), 2 walls, 3 extra equations."""

    id, links, n_walls, extra = "chain-l5-w2-e3-v1", 5, 2, 3
    query_sha256 = "a184d1c53ab55af081bfa055cfaa7e81ef82d9711c090ef97b8b6451995053f5"


class ChainL5E4(ChainScenario):
    """OMPL's implicit chain: 5 balls (ambient 15), 2 walls, 4 extra equations."""

    id, links, n_walls, extra = "chain-l5-w2-e4-v1", 5, 2, 4
    query_sha256 = "f5edea8218e138384e9b0021be30e111b3127cf970440b4da6d504f839751f13"


class ChainL6(ChainScenario):
    """OMPL's implicit chain: 6 balls (ambient 18), 2 walls, 1 extra equation."""

    id, links, n_walls, extra = "chain-l6-w2-e1-v1", 6, 2, 1
    query_sha256 = "5d1e5a6772a3c657073aff1cffef9997be8a384903f343fce0d6024b0a8c0cfb"


class ChainL8(ChainScenario):
    """OMPL's implicit chain: 8 balls (ambient 24), 2 walls, 1 extra equation."""

    id, links, n_walls, extra = "chain-l8-w2-e1-v1", 8, 2, 1
    query_sha256 = "fd6016afd8b2d4e1d3ea2917e7e2d0f9ff66f2aa26f417287fe1f93ea782babb"


class ChainL12(ChainScenario):
    """OMPL's implicit chain: 12 balls (ambient 36), 2 walls, 1 extra equation."""

    id, links, n_walls, extra = "chain-l12-w2-e1-v1", 12, 2, 1
    query_sha256 = "b1ac2694985017be1f808b21a361c58b14b02df323e78c18caddf9d7a3a8b878"


class ChainL16(ChainScenario):
    """OMPL's implicit chain: 16 balls (ambient 48), 2 walls, 1 extra equation."""

    id, links, n_walls, extra = "chain-l16-w2-e1-v1", 16, 2, 1
    query_sha256 = "dd6a20485cd517f084e15495b48c95a22a00bfac394f70d2c9274fad79709851"


class ChainL20(ChainScenario):
    """OMPL's implicit chain: 20 balls (ambient 60), 2 walls, 1 extra equation."""

    id, links, n_walls, extra = "chain-l20-w2-e1-v1", 20, 2, 1
    query_sha256 = "778852fa91bd3e0895a4a4d7bc60b40fa4f7506d8aafd5ccdf58023c6be985c6"


class ParallelL3C4(ParallelScenario):
    """OMPL's parallel mechanism: 4 chains of 3 balls (ambient 36) sharing a platform."""

    id, links, n_chains = "parallel-l3-c4-v1", 3, 4
    query_sha256 = "aa002955df5e0b5765d92b72d82d456a94078a966ac0ac4006aeca8b58443156"


def _render(sc: BallMechanism, paths, file, title, labels) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cmpbench.report.figures import reproducible_metadata

    fig = plt.figure(figsize=(5.5, 4.5))
    ax = fig.add_subplot(projection="3d")
    if isinstance(sc, ChainScenario):
        u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 40), np.linspace(0, np.pi / 2, 12))
        r = sc.radius
        ax.plot_wireframe(r * np.cos(u) * np.sin(v), r * np.sin(u) * np.sin(v), r * np.cos(v), color="0.8", lw=0.4)
        uu, vv = np.meshgrid(np.linspace(0, np.pi, 90), np.linspace(0, np.pi / 2, 30))
        wx, wy, wz = r * np.cos(uu) * np.sin(vv), -r * np.sin(uu) * np.sin(vv), r * np.cos(vv)
        wy = np.concatenate([wy, -wy[:, ::-1]], axis=1)
        wx, wz = np.concatenate([wx, wx[:, ::-1]], axis=1), np.concatenate([wz, wz[:, ::-1]], axis=1)
        for centre, half, side in sc.walls:      # the closed part of each wall on the sphere
            closed = (np.abs(wx - centre) <= half) & ((wz > WALL_WIDTH + JOINT_RADIUS) | (side * wy >= 0))
            ax.plot_surface(np.where(closed, wx, np.nan), wy, wz, color="C3", alpha=0.35, linewidth=0)
    for k, path in enumerate(paths):
        path = np.asarray(path).reshape(len(path), sc.n_balls, 3)
        label = labels[k] if labels else None
        for j, frac in enumerate((0.0, 0.25, 0.5, 0.75, 1.0)):
            balls = path[int(round(frac * (len(path) - 1)))]
            for anchor, chain in sc.chains:
                pts = np.concatenate([sc.anchors[anchor][None], balls[chain]])
                ax.plot(*pts.T, "-o", color=f"C{k}", ms=2.5, lw=1.0, alpha=0.35 + 0.65 * (j in (0, 4)),
                        label=label if j == 0 else None)
        for _, chain in sc.chains:
            ax.plot(*path[:, chain[-1]].T, color=f"C{k}", lw=0.8, ls=":")
    lim = float(np.abs(sc.bounds[-1]).max()) * 0.8
    ax.set(xlim=(-lim, lim), ylim=(-lim, lim), zlim=(0, lim), xlabel="x", ylabel="y", zlabel="z")
    ax.view_init(28, -62)
    if title:
        ax.set_title(title, fontsize=9)
    if labels:
        ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(file, dpi=80, metadata=reproducible_metadata(file))   # no date: reports stay byte-stable
    plt.close(fig)
