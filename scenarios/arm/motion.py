"""Certified motion check of an arm scenario: a joint-space segment is proven collision-free and
within the tolerance of the task manifold along its whole length, in the manner of Schwarzer, Saha
& Latombe ("Adaptive dynamic collision checking for single and multiple articulated robots",
IEEE T-RO 2005), with the bisection engine of :mod:`cmpbench.certify`. It reads only the chain,
the scene (static boxes, :class:`~cmpbench.scenarios.arm.obstacles.MovingObstacle` s, the sphere
model) and the :class:`~cmpbench.scenarios.arm.task.TaskConstraint`, so every arm gets it.

**Motion bound.** Joint ``i`` rotates everything distal to it about its axis, so along
``q → q + Δq`` no point of the robot moves farther than ``δ(Δq) = Σ_i R_i |Δq_i|``, where
``R_i`` bounds the distance of any point of the links distal to joint ``i`` from joint ``i``'s
origin (hence from its axis) over all configurations: by the triangle inequality along the
tree, the lengths of the fixed offsets between joint ``i`` and a link, plus the farthest vertex
of that link's collision hull from its joint. The same ``δ`` bounds how much the distance
between two links (self-collision) or a link and an obstacle can shrink. On a piece, ``R_i`` is
sharpened to the smaller end value of the distance plus how far the distal joints can move
that point (``Σ_{j distal to i} R_j |Δq_j|``); likewise for the tips, ``r_i``. On a tree with
several roots (two arms on one table), a link moves only with the joints of its own subtree, so
pybullet's bounds are also kept per subtree ``g`` against the static obstacles and for the link
pairs, and a piece is free as well when every subtree clears the obstacles by its own
``δ_g = Σ_{i ∈ g} R_i |Δq_i|`` and the pairs by ``δ`` (a pair of two subtrees approaches by at
most the sum of theirs); the sphere model's bounds are split the same way.

**Collisions.** At each sample ``q`` a lower bound ``d(q)`` on the distance between the robot
and every obstacle and between every checked link pair: first the sphere model's (a lower bound
of the hulls' distance; its points reach at most ``sphere_excess`` beyond the hulls, which the
motion bound adds), and only for pieces that does not prove but pybullet's could, its own geometry (the
judge's: ``getClosestPoints`` within ``PROBE`` m, or the gap between the pair's axis-aligned
bounding boxes where that is larger, minus ``GJK_SLACK``). A piece ``q_a → q_b`` is free when
``d(q_a) + d(q_b) > δ(q_b − q_a)``: every intermediate configuration is within ``δ·s`` of
``q_a``'s motion or ``δ·(1 − s)`` of ``q_b``'s. A moving obstacle's distance must also exceed
its own motion bound on the piece (:meth:`MovingObstacle.motion`, from how far the tips move).

**Manifold.** A tip turns by at most ``Σ |Δq_i|`` over the joints that move it (each rotates the
distal frames by ``|Δq_i|``; angles of rotations are subadditive) and its origin moves at most
``Σ r_i |Δq_i|``; the constraint turns these into a bound ``L`` on the change of ``d_M``
(:meth:`TaskConstraint.motion_bound`), and on a piece with end values ``d_a, d_b`` the maximum
is ``≤ (d_a + d_b + L) / 2``.
"""
from __future__ import annotations

from collections import OrderedDict

import numpy as np
import pybullet as p

from cmpbench.certify import certify_by_bisection

#: Distances up to this are computed by pybullet; beyond it, the lower bound is this (or the
#: boxes' gap). Pieces with both ends this clear are proven when they move at most 2·PROBE.
PROBE = 0.03
#: Configurations whose bounds are kept (a validated path's chunk fits, with its bisections).
CACHE_SIZE = 4096
#: Subtracted from every pybullet distance: room for its float rounding (10 µm; planners'
#: shortcut paths touch boards at tens of µm, which is free by the judge's own test).
GJK_SLACK = 1e-5
#: The sphere model's distances to the static obstacles and between links are computed up to
#: this (m); beyond, this is the bound. A piece moves at most ~1.9·PROBE (the first step; the
#: margin's growth adds < 1 mm), so two ends this clear prove it and more would prove nothing.
SPHERE_CAP = 2 * PROBE
#: The same for the moving obstacles, which move farther than the arm (a door by its panel's
#: radius times its swing).
SPHERE_CAP_MOVING = 1.0
#: How far pybullet's distance bound can lie above the sphere model's (m): both bound the
#: distance between the same shapes, the model's 10 µm lower, with rounding; but between two
#: boxes pybullet's distance rounds their edges by its margin (1 mm) where its contact test
#: takes them sharp, as the model's bound does, up to 2(√3 − 1) mm apart.
PYBULLET_ABOVE = 2 * (3 ** 0.5 - 1) * 0.001 + 1e-4
#: Open pieces per segment before it is called uncertifiable (each costs pybullet queries).
MAX_PIECES = 256


def _gaps(a: np.ndarray, b: np.ndarray, paired: bool = False) -> np.ndarray:
    """Distances between axis-aligned boxes ``[A, 2, 3]`` and ``[B, 2, 3]`` (lower, upper
    corner): ``[A, B]``, or ``[A]`` pairwise when ``paired``. A lower bound on the distance
    between anything inside them."""
    if not paired:
        a, b = a[:, None], b[None]
    gap = np.maximum(np.maximum(b[..., 0, :] - a[..., 1, :], a[..., 0, :] - b[..., 1, :]), 0.0)
    return np.sqrt((gap ** 2).sum(-1))


class MotionCertifier:
    """Certified segments of an :class:`cmpbench.scenarios.arm.scenario.ArmScenario`.

    Per configuration it keeps one row of values, in the column ranges named by the attributes
    ``exact`` (pybullet's distance bounds: static obstacles and link pairs, then each moving
    obstacle; NaN until a piece needs them), ``d_m``, ``radii`` (per joint, the farthest robot
    point from it), ``tip_radii`` (per tip and joint, the tip's distance from it), ``states``
    (the moving obstacles' :meth:`~MovingObstacle.state` s) and ``sphere`` (the sphere model's
    distances: static and pairs, moving)."""

    def __init__(self, scenario) -> None:
        self.sc = scenario
        scene, chain, kin = scenario.scene, scenario.chain, scenario.kin
        self.client, self.robot, self.joints = scene.client, scene.robot, scene.joints
        hulls = scenario.hulls
        n_j, n_t = kin.dof, len(kin.tips)
        lineage = chain.lineage()
        offset = np.linalg.norm(chain.origin[:, :3, 3], axis=1)          # joint parent → joint j

        def path(i, k):
            """Σ of the fixed offsets on the way from joint i (exclusive) down to joint k."""
            return sum(offset[m] for m in range(n_j) if lineage[m, k] and lineage[i, m] and m != i)

        links = list(scenario.arm.links)
        joint = {n: chain.frame(n)[0] for n in links}
        reach = {n: float(np.linalg.norm(chain.frame(n)[1][:3, 3])) + float(np.linalg.norm(hulls[n].vertices, axis=1).max())
                 for n in links}
        #: R_i: farthest robot point distal to joint i from joint i's origin (any configuration)
        self.radius = np.array([max(path(i, joint[n]) + reach[n] for n in links if joint[n] >= 0 and lineage[i, joint[n]])
                                for i in range(n_j)])
        tips = [chain.frame(t) for t in kin.tips]
        #: r_{t,i}: tip t's distance from joint i's origin (0 for joints that do not move it)
        self.tip_radius = np.array([[path(i, k) + float(np.linalg.norm(off[:3, 3])) if k >= 0 and lineage[i, k] else 0.0
                                     for i in range(n_j)] for k, off in tips])
        self.moves_tip = kin.moves_tip.astype(float)
        self.all_links = [scene.link_index[n] for n in links]
        self.moving = np.array([joint[n] >= 0 for n in links])
        self.links = [link for link, m in zip(self.all_links, self.moving) if m]     # what can meet obstacles
        moving_names = [n for n in links if joint[n] >= 0]
        self.link_joint = np.array([joint[n] for n in moving_names])
        self.link_reach = np.array([reach[n] for n in moving_names])
        self.distal = lineage[:, self.link_joint]                            # [J, K]
        roots = [j for j in range(n_j) if chain.parent[j] < 0]
        #: ``[G, J]``: the joints of each root's subtree (one group for a serial arm)
        self.groups = lineage[roots].astype(float)
        #: the subtree of each moving link (index into ``groups``)
        self.link_group = np.array([int(np.flatnonzero(lineage[roots, k])[0]) for k in self.link_joint], dtype=np.int64)
        #: pybullet's bounds per subtree against the static obstacles, then for the pairs: kept
        #: only where there are several subtrees (one subtree: the combined bound is both)
        self.n_split = len(roots) + 1 if len(roots) > 1 else 0
        self.after = (lineage & ~np.eye(n_j, dtype=bool)).astype(float)      # [i, j]: joint j is distal to i
        self.self_pairs = [(scene.link_index[a], scene.link_index[b]) for a, b in scene.self_pairs]
        self.pair_a = np.array([links.index(a) for a, _ in scene.self_pairs])
        self.pair_b = np.array([links.index(b) for _, b in scene.self_pairs])
        self.movers = list(scenario.moving_obstacles)
        mover_bodies = {m.body for m in self.movers}
        self.static = [b for b in scene.obstacles if b not in mover_bodies]
        self.static_boxes = np.array([p.getAABB(b, physicsClientId=self.client) for b in self.static])
        #: how far the shapes whose distance the sphere model bounds reach beyond the hulls' vertices
        self.sphere_excess = scenario.spheres.reach
        # the value columns
        widths = [("exact", 1 + len(self.movers) + self.n_split), ("d_m", 1), ("radii", n_j), ("tip_radii", n_t * n_j)]
        widths += [("states", sum(m.state_width for m in self.movers)), ("sphere", 2 + self.n_split)]
        start = 0
        for name, width in widths:
            setattr(self, name, slice(start, start + width))
            start += width
        self.width = start
        self._cache: OrderedDict[bytes, tuple[str, np.ndarray]] = OrderedDict()

    def forget(self) -> None:
        """Drop the cached per-configuration values (they are keyed by the exact state, so a
        planner's consecutive edges share their common end; benchmarks reset between runs)."""
        self._cache.clear()

    # ------------------------------------------------------------------ bounds
    def motion(self, dq: np.ndarray) -> np.ndarray:
        """``δ``: the most any robot point moves along ``Δq [P, J]`` (m)."""
        return np.abs(dq) @ self.radius

    def _distances(self, q: np.ndarray, probe: float = PROBE) -> np.ndarray:
        """At one configuration (moving obstacles posed): lower bounds on the distance to the
        static obstacles and between link pairs, then to each moving obstacle, then (several
        subtrees) per subtree to the static obstacles and between the pairs; distances up to
        ``probe`` are pybullet's (negative: penetration depth)."""
        cid, robot = self.client, self.robot
        p.resetJointStatesMultiDof(robot, self.joints, [[float(v)] for v in q], physicsClientId=cid)
        p.performCollisionDetection(physicsClientId=cid)       # updates the links' bounding boxes
        boxes = np.array([p.getAABB(robot, link, physicsClientId=cid) for link in self.all_links])   # [L, 2, 3]
        gaps = _gaps(boxes[self.moving], self.static_boxes)                       # [moving, static]
        self_gaps = _gaps(boxes[self.pair_a], boxes[self.pair_b], paired=True)
        n_s = len(self.static)
        split = []
        if self.n_split:
            for g in range(len(self.groups)):
                links = [link for link, group in zip(self.links, self.link_group) if group == g]
                split.append(self._bound(gaps[self.link_group == g].ravel(),
                                         lambda k: self._closest(self.static[k % n_s], links[k // n_s], probe=probe), probe))
            split.append(self._bound(self_gaps, lambda k: self._closest(robot, *self.self_pairs[k], probe=probe), probe))
            out = [min(split)]
        else:
            static = self._bound(gaps.ravel(), lambda k: self._closest(self.static[k % n_s], self.links[k // n_s], probe=probe),
                                 probe)
            out = [self._bound(self_gaps, lambda k: self._closest(robot, *self.self_pairs[k], probe=probe), probe, static)]
        for mover in self.movers:
            box = np.array(p.getAABB(mover.body, physicsClientId=cid))[None]
            near = _gaps(boxes, box)[:, 0]           # the base too: a moving obstacle may come to it
            out.append(self._bound(near, lambda k: self._closest(mover.body, self.all_links[k], probe=probe), probe))
        return np.array(out + split)

    @staticmethod
    def _bound(gaps: np.ndarray, closest, probe: float = PROBE, best: float = np.inf) -> float:
        """Lower bound over pairs (and ``best``): a pair's box gap where it is ≥ ``probe``, else
        pybullet's distance. pybullet is asked in the order of the box gaps and no further once the
        next gap, less pybullet's slack, reaches the least distance found: a positive box gap is
        below the pair's distance, so no later pair can lower the minimum — the same value as
        asking every near pair (pairs whose boxes touch, which may penetrate, are all asked), with
        far fewer queries where a close pair exists (a cabinet's training labels)."""
        near = np.flatnonzero(gaps < probe)
        if len(near) < len(gaps):
            best = min(best, float(gaps[gaps >= probe].min()))
        for k in near[np.argsort(gaps[near], kind="stable")]:
            if gaps[k] > 0 and gaps[k] - GJK_SLACK >= best:
                break
            best = min(best, closest(k))
        return best

    def _closest(self, body: int, link_a: int, link_b: int = -1, probe: float = PROBE) -> float:
        """pybullet's distance (≤ ``probe``) between ``link_a`` of the robot and ``link_b`` of ``body``."""
        pts = p.getClosestPoints(self.robot, body, probe, link_a, link_b, physicsClientId=self.client)
        return min((c[8] for c in pts), default=probe) - GJK_SLACK

    def signed_distances(self, q: np.ndarray, cap: float) -> np.ndarray:
        """Signed distance ``[N]`` (m) between the robot and the obstacles and between its
        checked link pairs, on pybullet's geometry (the judge's), capped at ``cap``; negative:
        the deepest penetration. Not cached: training labels are each computed once."""
        tips = self.sc.kin.frames(q)[2] if self.movers else None
        out = np.empty(len(q))
        for i, x in enumerate(q):
            for mover in self.movers:
                mover.place(self.sc.scene, tips[i])
            out[i] = min(self._distances(x, probe=cap).min(), cap)
        return out

    def evaluate(self, q: np.ndarray) -> tuple[list[str], np.ndarray]:
        """Per state: why it is invalid ('' if valid) and its row of values (see the class);
        states seen recently come from a cache (a path's consecutive segments, and a planner's
        consecutive edges, share their ends)."""
        keys = [x.tobytes() for x in q]
        # Read the hits before computing the misses: computing evicts the oldest entries, which
        # may be hits of this very call.
        found = {}
        for k in keys:
            if k in self._cache:
                self._cache.move_to_end(k)
                found[k] = self._cache[k]
        todo = list(dict.fromkeys(k for k in keys if k not in found))
        if todo:
            found.update(self._compute(np.array([np.frombuffer(k) for k in todo]), todo))
        values = np.empty((len(q), self.width))
        for i, k in enumerate(keys):
            values[i] = found[k][1]
        return [found[k][0] for k in keys], values

    def _compute(self, q: np.ndarray, keys: list[bytes]) -> dict[bytes, tuple[str, np.ndarray]]:
        sc = self.sc
        origins, _, tips = sc.kin.frames(q)
        d_m = sc.task.certified_distance(tips, sc.task.batch(q, False)[0], sc.tolerance)
        values = np.zeros((len(q), self.width))
        values[:, self.d_m.start], values[:, self.radii], values[:, self.tip_radii] = d_m, *self._radii(origins, tips)
        values[:, self.exact] = np.nan                 # pybullet's bounds: computed when a piece needs them
        values[:, self.sphere] = sc.spheres.distances(q, SPHERE_CAP, SPHERE_CAP_MOVING)
        if self.movers:
            values[:, self.states] = np.concatenate([m.state(tips) for m in self.movers], axis=1)
        in_bounds = sc.in_bounds(q)
        free = np.zeros(len(q), dtype=bool)
        if in_bounds.any():
            free[in_bounds] = sc.collision_free(q[in_bounds])     # the judge's verdict (sphere model first)
        computed = {}
        for i, (x, key) in enumerate(zip(q, keys)):
            if not in_bounds[i]:
                reason, values[i, self.exact], values[i, self.sphere] = "out of bounds", -np.inf, -np.inf
            else:
                reason = "" if free[i] else "in collision"
            if not reason and d_m[i] > sc.tolerance:
                reason = f"leaves the manifold: d_M {d_m[i]:.3g} > tolerance {sc.tolerance:.3g}"
            computed[key] = self._cache[key] = (reason, values[i])
        while len(self._cache) > CACHE_SIZE:
            self._cache.popitem(last=False)
        return computed

    def _radii(self, origins: np.ndarray, tips: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``[N, J]``: per joint the farthest robot point from its origin, and ``[N, T·J]``: each
        tip's distance from it (joint origins ``[N, J, 3]``, tips ``[N, T, 4, 4]``)."""
        frame = origins[:, self.link_joint]                                  # the moving links' joint origins
        span = np.linalg.norm(frame[:, None, :, :] - origins[:, :, None, :], axis=3) + self.link_reach  # [N, J, K]
        span = np.where(self.distal[None], span, 0.0).max(axis=2)
        tip = np.linalg.norm(tips[:, :, None, :3, 3] - origins[:, None], axis=3) * self.moves_tip   # [N, T, J]
        return span, tip.reshape(len(origins), -1)

    def _piece_radii(self, dq, va, vb, grow: float = 0.0):
        """Per joint, bounds over the piece of the robot's distance from the joint (its points
        grown by ``grow``) and of the tips': the smaller end value plus how far the distal joints
        can move that point (``Σ_{j distal to i} R_j |Δq_j|``), and never above the
        configuration-free bound. Robot ``[P, J]``, tips ``[P, T, J]``."""
        after = dq[:, None, :] * self.after[None]
        distal = after @ self.radius                                           # [P, J]
        reach = self.radius + grow
        robot = np.minimum(np.minimum(va[:, self.radii], vb[:, self.radii]) + grow + (after @ reach if grow else distal),
                           reach)
        ends = np.minimum(va[:, self.tip_radii], vb[:, self.tip_radii]).reshape(len(dq), len(self.tip_radius), -1)
        return robot, np.minimum(ends + distal[:, None], self.tip_radius) * self.moves_tip

    def _tip_motion(self, dq, tip_r):
        """``(turn, move)`` ``[P, T]``: bounds on each tip's rotation angle and displacement."""
        return (dq[:, None, :] * self.moves_tip[None]).sum(-1), (dq[:, None, :] * tip_r).sum(-1)

    def proven(self, qa, qb, va, vb) -> np.ndarray:
        """A piece is proven by the sphere model's distances, or failing that by pybullet's
        (computed only for such pieces) exactly as without the sphere model, so everything
        proven before still is."""
        ok = self._proven(qa, qb, va, vb, True)
        # pybullet's bounds exceed the sphere model's exact ones by at most PYBULLET_ABOVE, so it
        # is asked only where that much more could prove the piece (a capped bound says nothing;
        # the model's moving column is the nearest of all moving obstacles, a bound for each only
        # when there is one)
        hope_a, hope_b = va.copy(), vb.copy()
        for hope, v in ((hope_a, va), (hope_b, vb)):
            sph = v[:, self.sphere]
            hope[:, self.exact.start] = np.where(sph[:, 0] >= SPHERE_CAP, np.inf, sph[:, 0] + PYBULLET_ABOVE)
            moving = np.where(sph[:, 1] >= SPHERE_CAP_MOVING, np.inf, sph[:, 1] + PYBULLET_ABOVE)
            movers = slice(self.exact.start + 1, self.exact.start + 1 + len(self.movers))
            hope[:, movers] = moving[:, None] if len(self.movers) == 1 else np.inf
            split = sph[:, 2:]                   # the model's bounds per subtree and of the pairs
            hope[:, movers.stop:self.exact.stop] = np.where(split >= SPHERE_CAP, np.inf, split + PYBULLET_ABOVE)
        todo = np.flatnonzero(~ok & self._manifold_ok(qa, qb, va, vb) & self._proven(qa, qb, hope_a, hope_b, False))
        if len(todo):
            va, vb = va[todo].copy(), vb[todo].copy()
            self._exact_bounds(qa[todo], va)
            self._exact_bounds(qb[todo], vb)
            ok[todo] = self._proven(qa[todo], qb[todo], va, vb, False)
        return ok

    def _exact_bounds(self, q: np.ndarray, v: np.ndarray) -> None:
        """Fill pybullet's distance bounds where they are not computed yet, and keep them in the cache."""
        col = self.exact
        for i in np.flatnonzero(np.isnan(v[:, col.start])):
            key = q[i].tobytes()
            if key in self._cache and not np.isnan(self._cache[key][1][col.start]):
                v[i, col] = self._cache[key][1][col]
                continue
            if self.movers:
                tips = self.sc.kin.frames(q[i][None])[2][0]
                for mover in self.movers:
                    mover.place(self.sc.scene, tips)
            v[i, col] = self._distances(q[i])
            if key in self._cache:
                self._cache[key][1][col] = v[i, col]

    def _manifold(self, dq, va, vb, tip_r) -> np.ndarray:
        turn, move = self._tip_motion(dq, tip_r)
        return (va[:, self.d_m.start] + vb[:, self.d_m.start] + self.sc.task.motion_bound(turn, move)) / 2 \
            <= self.sc.tolerance

    def _manifold_ok(self, qa, qb, va, vb) -> np.ndarray:
        dq = np.abs(qb - qa)
        return self._manifold(dq, va, vb, self._piece_radii(dq, va, vb)[1])

    def _proven(self, qa, qb, va, vb, spheres: bool) -> np.ndarray:
        """The proof on the sphere model's distances (their points reach at most
        ``sphere_excess`` beyond the hulls' farthest vertices, which the motion bound adds) or
        on pybullet's."""
        dq = np.abs(qb - qa)
        robot_r, tip_r = self._piece_radii(dq, va, vb, self.sphere_excess if spheres else 0.0)
        col = self.sphere.start if spheres else self.exact.start
        delta = (dq * robot_r).sum(axis=1)
        free = va[:, col] + vb[:, col] > delta
        if self.n_split:      # each subtree clear of the obstacles by its own motion, the pairs by δ
            s = self.sphere.start + 2 if spheres else self.exact.start + 1 + len(self.movers)
            ends = va[:, s:s + self.n_split] + vb[:, s:s + self.n_split]
            free |= (ends[:, -1] > delta) & (ends[:, :-1] > (dq * robot_r) @ self.groups.T).all(axis=1)
        if self.movers:
            _, move = self._tip_motion(dq, tip_r)
            s, motions = self.states.start, []
            for mover in self.movers:
                width = mover.state_width
                motions.append(mover.motion(va[:, s:s + width], vb[:, s:s + width], move))
                s += width
            if spheres:      # the sphere model's second column is the nearest of all moving obstacles
                free &= va[:, col + 1] + vb[:, col + 1] > delta + np.max(motions, axis=0)
            else:
                for k, m in enumerate(motions):
                    free &= va[:, col + 1 + k] + vb[:, col + 1 + k] > delta + m
        return free & self._manifold(dq, va, vb, tip_r)

    def certify(self, a: np.ndarray, b: np.ndarray) -> list[str]:
        return certify_by_bisection(a, b, self.evaluate, self.proven, initial_step=1.9 * PROBE, max_pieces=MAX_PIECES,
                                    step_norm=lambda d: np.abs(d) @ self.radius)
