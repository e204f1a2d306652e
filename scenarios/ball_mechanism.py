"""The ball mechanisms of OMPL's constrained-planning demos: balls in R³ joined by unit links,
the configuration the stacked ball centres (ambient dimension 3 × balls), every constraint an
implicit equation on them. The families built on :class:`BallMechanism` are the implicit chain
(:mod:`cmpbench.scenarios.implicit_chain`) and the parallel mechanism
(:mod:`cmpbench.scenarios.implicit_parallel`); the compiled kernels are in
:mod:`cmpbench.scenarios.ball_kernels`. Page: ``scenarios/docs/chain.md``.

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

**Queries.** Version 1 of each id keeps its frozen set of random pairs. From version 2 each
family draws its pairs by a rule of controlled difficulty (:meth:`BallMechanism.meets_query_rule`)
and every test query has a stored witness (:mod:`cmpbench.scenarios.witnesses`).
"""
from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import torch

from cmpbench.certify import certify_by_bisection
from cmpbench.queries import query_record, random_pairs
from cmpbench.scenario import Scenario, as_batch
from cmpbench.scenarios.ball_kernels import (JOINT_RADIUS, LINK, WALL_WIDTH, cube_hit, cubic_max_abs, free_one,
                                             interval, jacobian_one, meets, norm_range, project_one, rows_one)
from cmpbench.scenarios.hard_splits import hard_queries, sampled_path_valid
from cmpbench.types import CmpbenchError

TOLERANCE = 0.01
RESOLUTION = 0.05
GOAL_RADIUS = 0.1
NEWTON_TOL = 1e-12
#: Bisections of a segment's residual bound before it is called uncertifiable.
MAX_DEPTH = 12


def _norm(v):
    return (v * v).sum(-1) ** 0.5


def _triple(a, b, c):
    """``(a × b) · c`` over the last axis (numpy or torch)."""
    return ((a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]) * c[..., 0]
            + (a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]) * c[..., 1]
            + (a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]) * c[..., 2])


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
            rows_one(probe, *self._one, np.empty(self.constraint_dim))
            jacobian_one(probe, *self._one, np.empty((self.constraint_dim, self.dim)))
            free_one(probe, self.n_balls, self.walls, self.wall_shell)
        project_one(np.ones(self.dim), *self._one, 1e-4, 1)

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
            rows_one(as_batch(q, self.dim)[0], *self._one, out)
            return out
        return self._rows(as_batch(q, self.dim))

    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=np.float64)
        if q.ndim == 1:
            out = np.empty((self.constraint_dim, self.dim))
            jacobian_one(as_batch(q, self.dim)[0], *self._one, out)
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
            gb, gc, gd = np.cross(c - a, d - a), np.cross(d - a, b - a), np.cross(b - a, c - a)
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
        ok = project_one(q, *self._one, self.tolerance * 1e-3 if tol is None else tol, max_iter)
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
            return np.array([free_one(x, self.n_balls, self.walls, self.wall_shell) for x in q], dtype=bool)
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
        hit |= cube_hit(ua[:, :-1], w[:, :-1], JOINT_RADIUS).any(1)
        i, j = np.triu_indices(self.n_balls, 1)
        hit |= cube_hit(ua[:, i] - ua[:, j], w[:, i] - w[:, j], JOINT_RADIUS).any(1)
        for centre, half, side in self.walls:
            x = interval(ua[..., 0], w[..., 0], centre - half, centre + half)
            high = interval(ua[..., 2], w[..., 2], WALL_WIDTH + JOINT_RADIUS, np.inf)
            closed_side = (interval(ua[..., 1], w[..., 1], 0.0, np.inf) if side > 0
                           else interval(ua[..., 1], w[..., 1], -np.inf, 0.0))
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
                hit |= (meets(piece, x, high) | meets(piece, x, closed_side)).any(1)
        return hit

    def _residual_bound(self, qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
        """An upper bound on ``‖F‖₂`` along each piece ``qa → qb`` (per-row exact maxima)."""
        va, vb = self._vectors(qa), self._vectors(qb)
        low, high = norm_range(va, vb - va)
        rows = [np.maximum(high - self.norm_c, self.norm_c - low)]
        if len(self.linear):
            rows.append(np.maximum(np.abs(qa @ self.linear.T), np.abs(qb @ self.linear.T)))
        if len(self.coplanar):
            nodes = [qa + t * (qb - qa) for t in (0.0, 1 / 3, 2 / 3, 1.0)]
            vals = np.stack([self._coplanar_values(x.reshape(len(x), self.n_balls, 3)) for x in nodes], axis=-1)
            rows.append(cubic_max_abs(vals))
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
        """The default *projected chord fails* rule. Version 2: each sample projected by the
        compiled :meth:`project`, stopping at the first that fails (a wall-free 20-link chord
        took 2.7 s in the batch below, a few ms this way). Version 1 keeps the batch its frozen
        files were drawn with: the chord's samples projected at once (the same Gauss–Newton
        iteration and acceptance as :meth:`Scenario.project`)."""
        if self.version >= 2:
            return super().is_hard_query(start, goal)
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
    #: The id's version, ``-v{version}``: 1 keeps the frozen random pairs, 2 draws every split by
    #: :meth:`meets_query_rule` and keeps only witnessed test queries.
    version: int = 1
    #: Seed of every split's stream (set by the family from its dials).
    query_seed: int
    #: The name the query file records as its generator (the v1 files keep the class names they
    #: were frozen under).
    generator_name: str = ""

    #: The class attributes a registered variant sets (besides ``version``).
    dials: tuple[str, ...] = ()

    @classmethod
    def _name_variant(cls, id: str, seed: int, pins: dict[str, str], frozen: dict[str, str]) -> None:
        """Set a variant's ``id``, ``query_seed``, pinned ``query_sha256`` and ``generator_name``
        (the v1 files keep the class names they were frozen under, from ``frozen``)."""
        from cmpbench.registry import variant_target

        cls.id, cls.query_seed, cls.query_sha256 = id, seed, pins.get(id)
        family = next(c for c in cls.__mro__ if "__init_subclass__" in vars(c))
        cls.generator_name = (f"cmpbench.scenarios.implicit_chain:{frozen[id]}" if id in frozen else
                              variant_target(f"{family.__module__}:{family.__name__}",
                                             {d: getattr(cls, d) for d in (*cls.dials, "version")}))

    def meets_query_rule(self, start: np.ndarray, goal: np.ndarray) -> bool:
        """Whether a pair is a query of controlled difficulty (the family's rule; version 2)."""
        raise NotImplementedError

    def demo_query(self) -> dict:
        """The demo's own start and goal, query ``ompl-0``."""
        start, goal = self.demo_start_goal()
        return query_record("ompl-0", start, goal)

    def rule_pairs(self, rng: np.random.Generator) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """Independent valid manifold samples, paired, kept where :meth:`meets_query_rule` holds
        for the pair as the query file stores it (rounded to its digits)."""
        while True:
            rec = query_record("", *self.sample_on_manifold(2, rng))
            start, goal = np.array(rec["start"]), np.array(rec["goal"])
            if self.meets_query_rule(start, goal):
                yield start, goal

    def hard_candidates(self, rng: np.random.Generator):
        """Version 2 draws its hard candidates by the rule too (version 1: independent pairs)."""
        if self.version == 1:
            return super().hard_candidates(rng)
        return ((start, goal, {}) for start, goal in self.rule_pairs(rng))

    def witness_candidates(self) -> Iterator[dict]:
        """The test split's candidates in order, each a query record with its witness ``key``:
        the demo's query, then ``candidate-0, 1, …`` drawn by the rule from the test stream. The
        test split is the first :attr:`n_test` of them with a stored witness
        (:mod:`cmpbench.scenarios.witnesses`)."""
        yield {**self.demo_query(), "key": "ompl-0"}
        for k, (start, goal) in enumerate(self.rule_pairs(np.random.default_rng([self.query_seed, 1]))):
            yield {**query_record(f"candidate-{k}", start, goal, candidate=k), "key": f"candidate-{k}"}

    def generate_queries(self) -> dict:
        """Version 1: the demo's start and goal (``ompl-0``), then random valid pairs for every
        split. Version 2: the witnessed test candidates (:meth:`witness_candidates`), and train
        and warmup pairs by the same rule, each split from its own stream. Both: the hard split
        keeps pairs whose projected chord fails (the default rule)."""
        if self.version == 1:
            rng = np.random.default_rng(self.query_seed)
            test = [self.demo_query()] + random_pairs(self, rng, self.n_test - 1, "test")
            train, warmup = random_pairs(self, rng, self.n_train, "train"), random_pairs(self, rng, self.n_warmup, "warmup")
        else:
            from cmpbench.scenarios.witnesses import witnessed_split

            test = witnessed_split(self, self.witness_candidates(), self.n_test)
            train, warmup = (self._rule_split(stream, n, prefix) for stream, n, prefix in
                             ((2, self.n_train, "train"), (3, self.n_warmup, "warmup")))
        return {"scenario": self.id, "seed": self.query_seed, "generator": f"{self.generator_name}.generate_queries",
                "splits": {"test": test, "train": train, "warmup": warmup, "hard": hard_queries(self, self.query_seed)}}

    def _rule_split(self, stream: int, n: int, prefix: str) -> list[dict]:
        pairs = self.rule_pairs(np.random.default_rng([self.query_seed, stream]))
        return [query_record(f"{prefix}-{k}", *next(pairs)) for k in range(n)]

    def render(self, paths, file, *, title=None, labels=None) -> None:
        """The balls (and the family's scenery: the chain's sphere and walls) at each path's
        start, end and a few states between, and each path's end-ball trace."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from cmpbench.report.figures import reproducible_metadata

        fig = plt.figure(figsize=(5.5, 4.5))
        ax = fig.add_subplot(projection="3d")
        self.draw_scenery(ax)
        for k, path in enumerate(paths):
            path = np.asarray(path).reshape(len(path), self.n_balls, 3)
            label = labels[k] if labels else None
            for j, frac in enumerate((0.0, 0.25, 0.5, 0.75, 1.0)):
                balls = path[int(round(frac * (len(path) - 1)))]
                for anchor, chain in self.chains:
                    pts = np.concatenate([self.anchors[anchor][None], balls[chain]])
                    ax.plot(*pts.T, "-o", color=f"C{k}", ms=2.5, lw=1.0, alpha=0.35 + 0.65 * (j in (0, 4)),
                            label=label if j == 0 else None)
            for _, chain in self.chains:
                ax.plot(*path[:, chain[-1]].T, color=f"C{k}", lw=0.8, ls=":")
        lim = float(np.abs(self.bounds[-1]).max()) * 0.8
        ax.set(xlim=(-lim, lim), ylim=(-lim, lim), zlim=(0, lim), xlabel="x", ylabel="y", zlabel="z")
        ax.view_init(28, -62)
        if title:
            ax.set_title(title, fontsize=9)
        if labels:
            ax.legend(fontsize=7, loc="upper left")
        fig.tight_layout()
        fig.savefig(file, dpi=80, metadata=reproducible_metadata(file))   # no date: reports stay byte-stable
        plt.close(fig)

    def draw_scenery(self, ax) -> None:
        """What :meth:`render` draws besides the balls (nothing here)."""
