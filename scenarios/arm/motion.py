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

**Compiled.** The bisection and every bound above run in one compiled kernel per batch of segments
(:mod:`cmpbench.scenarios.arm.motion_kernel`); this class gives it its arrays and answers its two
calls back into pybullet, for states in the sphere model's band and for pieces only pybullet's
bounds could prove, keeping what pybullet answered per configuration.
"""
from __future__ import annotations

from collections import OrderedDict

import numpy as np
import pybullet as p

from cmpbench.certify import MAX_DEPTH, uncertifiable
from cmpbench.scenarios.arm import motion_kernel, packed
from cmpbench.scenarios.arm.obstacles import HingedPanel
from cmpbench.types import CmpbenchError

#: Distances up to this are computed by pybullet; beyond it, the lower bound is this (or the
#: boxes' gap). Pieces with both ends this clear are proven when they move at most 2·PROBE.
PROBE = 0.03
#: Configurations whose pybullet answers are kept (a validated path's chunk fits, with its bisections).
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
#: How far pybullet's distance can lie above the sphere model's estimate of it (m; the model's
#: bound itself, but between a box link and a box the rounded boxes' distance, which pybullet
#: reports though its contact test takes them sharp): both are of the same shapes, the model's
#: exact to 1 µm and 1 µm below pybullet's by their slack constants, but pybullet's GJK stops
#: short of the exact distance: by up to 0.01 mm within 5 mm of contact and 0.13 mm at 2–6 cm
#: for meshes, 2 µm between boxes (measured on 50 000 states of the four arm scenarios, random
#: and on stored paths: at most 0.015 mm + 0.23 % of the distance, ``benchmarks/arm_collision.py``
#: reports it), covered by ``ROUNDING_ABOVE + ROUNDING_RELATIVE · d`` (``BOXES_ABOVE`` between
#: boxes). A piece is handed to pybullet only where this could prove it.
ROUNDING_ABOVE = 2e-5
BOXES_ABOVE = 5e-6
ROUNDING_RELATIVE = 5e-3
#: Open pieces per segment before it is called uncertifiable (each costs pybullet queries).
MAX_PIECES = 256
#: The first samples' spacing (m of robot motion, ``δ``): a piece this long is proven when both
#: ends are ~PROBE clear.
INITIAL_STEP = 1.9 * PROBE


def _gaps(a: np.ndarray, b: np.ndarray, paired: bool = False) -> np.ndarray:
    """Distances between axis-aligned boxes ``[A, 2, 3]`` and ``[B, 2, 3]`` (lower, upper
    corner): ``[A, B]``, or ``[A]`` pairwise when ``paired``. A lower bound on the distance
    between anything inside them."""
    if not paired:
        a, b = a[:, None], b[None]
    gap = np.maximum(np.maximum(b[..., 0, :] - a[..., 1, :], a[..., 0, :] - b[..., 1, :]), 0.0)
    return np.sqrt((gap ** 2).sum(-1))


class MotionCertifier:
    """Certified segments of an :class:`cmpbench.scenarios.arm.scenario.ArmScenario`: the
    configuration-free bounds of the chain (``radius``, ``tip_radius``, the subtrees), packed for the
    compiled kernel (:attr:`buffers`), and pybullet's side: its distance bounds (:meth:`_distances`)
    and state verdicts, kept per configuration, which the kernel calls back for."""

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
        if any(not isinstance(m, HingedPanel) for m in self.movers):
            raise CmpbenchError(f"{scenario.id}: the compiled motion check knows hinged panels only as moving obstacles")
        movers = np.array([[*m.hinge, m.phi0, m.theta_max, m.radius, m.tip] for m in self.movers], float).reshape(-1, 6)
        task = scenario.task
        constants = [task.kind, scenario.tolerance, self.n_split, self.sphere_excess, INITIAL_STEP, MAX_PIECES, MAX_DEPTH,
                     SPHERE_CAP, SPHERE_CAP_MOVING, ROUNDING_ABOVE, ROUNDING_RELATIVE, PROBE - GJK_SLACK, BOXES_ABOVE]
        #: the kernel's arrays (:func:`cmpbench.scenarios.arm.motion_kernel.unpack`)
        self.buffers = packed.pack([kin.packed, task.params, scenario.bounds[:, 0], scenario.bounds[:, 1], self.radius,
                                    self.tip_radius, self.moves_tip, self.after, self.groups, self.link_joint,
                                    self.link_reach, self.distal.astype(np.int64), movers, task.motion_coefficients,
                                    np.array(constants, float)])
        self._exact: OrderedDict[bytes, np.ndarray] = OrderedDict()
        self._free: OrderedDict[bytes, bool] = OrderedDict()
        #: work since the last :meth:`forget`: states the kernel evaluated, and pybullet's bound rows
        #: and state verdicts computed for it (answers kept per configuration count once)
        self.calls = {"states": 0, "exact_bounds": 0, "exact_free": 0}
        # compile (or load) the kernel now, and numba's object-mode calls back into pybullet,
        # which it compiles in every process (~0.3 s each), not inside a planner's budget
        q = np.ascontiguousarray(scenario.bounds[:, 0])
        self.certify(q[None], q[None])
        motion_kernel.CALLBACKS.append(self)
        try:
            motion_kernel.fill_exact(q, np.full(1 + len(self.movers) + self.n_split, np.nan), 1 + len(self.movers) + self.n_split)
            motion_kernel.band_free(q)
        finally:
            motion_kernel.CALLBACKS.pop()
        self.forget()

    def forget(self) -> None:
        """Drop what pybullet answered per configuration (keyed by the exact state, so a planner's
        consecutive edges share their common end; benchmarks reset between runs) and the counts."""
        self._exact.clear()
        self._free.clear()
        self.calls = dict.fromkeys(self.calls, 0)

    # ------------------------------------------------------------------ the kernel and its calls
    def certify(self, a: np.ndarray, b: np.ndarray) -> list[str]:
        """``''`` per proven segment ``a[s] → b[s]``, else why not (the first invalid state found on
        it, or that it could not be certified within the caps)."""
        a, b = np.ascontiguousarray(a, dtype=np.float64), np.ascontiguousarray(b, dtype=np.float64)
        if a.shape != b.shape or a.ndim != 2 or a.shape[1] != len(self.radius):
            raise CmpbenchError(f"{self.sc.id}: segments need starts and ends of the same shape [S, {len(self.radius)}], "
                                f"got {list(a.shape)} and {list(b.shape)}")
        n = len(a)
        verdict, fail_t, fail_reason, fail_dm = np.empty(n, np.int64), np.empty(n), np.empty(n, np.int64), np.empty(n)
        motion_kernel.CALLBACKS.append(self)
        try:
            self.calls["states"] += motion_kernel.certify(a, b, *self.sc.spheres.buffers, *self.buffers, verdict, fail_t,
                                                          fail_reason, fail_dm)
        finally:
            motion_kernel.CALLBACKS.pop()
        out = []
        for v, t, r, d in zip(verdict.tolist(), fail_t.tolist(), fail_reason.tolist(), fail_dm.tolist()):
            if v == motion_kernel.PROVEN:
                out.append("")
            elif v == motion_kernel.UNCERTIFIABLE:
                out.append(uncertifiable(MAX_DEPTH, MAX_PIECES))
            else:
                why = {motion_kernel.OUT_OF_BOUNDS: "out of bounds", motion_kernel.IN_COLLISION: "in collision"}.get(
                    r, f"leaves the manifold: d_M {d:.3g} > tolerance {self.sc.tolerance:.3g}")
                out.append(f"at t = {t:.4g}: {why}")
        return out

    def exact_bounds(self, q: np.ndarray) -> np.ndarray:
        """pybullet's distance bounds at ``q`` (the exact columns), moving obstacles posed; kept."""
        key = q.tobytes()
        if key not in self._exact:
            self.calls["exact_bounds"] += 1
            if self.movers:
                tips = self.sc.kin.frames(q[None])[2][0]
                for mover in self.movers:
                    mover.place(self.sc.scene, tips)
            self._exact[key] = self._distances(q)
            while len(self._exact) > CACHE_SIZE:
                self._exact.popitem(last=False)
        return self._exact[key]

    def exact_free(self, q: np.ndarray) -> bool:
        """pybullet's verdict on ``q``, a state in the sphere model's band; kept."""
        key = q.tobytes()
        if key not in self._free:
            self.calls["exact_free"] += 1
            self._free[key] = bool(self.sc.collision_free_exact(q[None])[0])
            while len(self._free) > CACHE_SIZE:
                self._free.popitem(last=False)
        return self._free[key]

    def tip_motion(self, qa: np.ndarray, qb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(turn, move, δ)`` the proof uses on the pieces ``qa[p] → qb[p]``: bounds on each tip's
        rotation and displacement ``[P, T]`` and on how far any robot point moves ``[P]``."""
        motion_kernel.CALLBACKS.append(self)
        try:
            return motion_kernel.tip_motion(np.ascontiguousarray(qa, dtype=np.float64),
                                            np.ascontiguousarray(qb, dtype=np.float64), *self.sc.spheres.buffers,
                                            *self.buffers)
        finally:
            motion_kernel.CALLBACKS.pop()

    # ------------------------------------------------------------------ pybullet's bounds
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
