"""Certified motion check of the UR5e scenarios: a joint-space segment is proven collision-free
and on the manifold along its whole length, in the manner of Schwarzer, Saha & Latombe
("Adaptive dynamic collision checking for single and multiple articulated robots", IEEE T-RO
2005), with the bisection engine of :mod:`cmpbench.certify`.

**Motion bound.** Joint ``i`` rotates everything distal to it about its axis, so along
``q → q + Δq`` no point of the robot moves farther than ``δ(Δq) = Σ_i R_i |Δq_i|``, where
``R_i`` bounds the distance of any point of the links distal to joint ``i`` from joint ``i``'s
origin (hence from its axis) over all configurations: by the triangle inequality along the
chain, the lengths of the fixed offsets between joint ``i`` and a link, plus the farthest vertex
of that link's collision hull from its frame. The same ``δ`` bounds how much the distance
between two links (self-collision) or a link and an obstacle can shrink.

**Collisions.** At each sample ``q`` a lower bound ``d(q)`` on the distance between the robot
and every obstacle and between every checked link pair (pybullet's own geometry, which is the
judge's: ``getClosestPoints`` within ``PROBE`` m, or the gap between the pair's axis-aligned
bounding boxes where that is larger, minus ``GJK_SLACK``). A piece ``q_a → q_b`` is free when
``d(q_a) + d(q_b) > δ(q_b − q_a)``: every intermediate configuration is within ``δ·s`` of
``q_a``'s motion or ``δ·(1 − s)`` of ``q_b``'s. The door panel moves with ``θ(q)``: its points
move at most ``R_panel |Δθ|``, and ``|Δθ| ≤ m_tcp / ρ_min`` with ``m_tcp = Σ r_i |Δq_i|`` the
TCP's motion bound and ``ρ_min`` the smallest hinge distance of the TCP on the piece; that is
added to ``δ`` for the door's distance.

**Manifold.** cup: the tilt is the angle between the cup axis and the vertical; the tool frame's
rotation between two configurations has angle ``≤ Σ |Δq_i|`` (each joint rotates the distal
frames by ``|Δq_i|``; angles of rotations are subadditive), so the tilt is 1-Lipschitz in the L1
norm of ``Δq``. door: ``d_M`` is a distance to a set (handle poses) in the pose metric
``√(‖Δp‖² + ℓ²∠(ΔR)²)``, hence 1-Lipschitz in it; along ``Δq`` the TCP moves ``≤ Σ r_i |Δq_i|``
and turns ``≤ Σ |Δq_i|``. On a piece with end values ``d_a, d_b`` and bound ``L`` the maximum is
``≤ (d_a + d_b + L) / 2``.
"""
from __future__ import annotations

from collections import OrderedDict

import numpy as np
import pybullet as p

from cmpbench.certify import certify_by_bisection
from cmpbench.scenarios.ur5e import robot as rb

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
#: The same for the door, which moves farther than the arm (by the panel's radius times its swing).
SPHERE_CAP_DOOR = 1.0
#: How far pybullet's distance bound can lie above the sphere model's (m): both bound the
#: distance between the same shapes, the model's 10 µm lower, with rounding; but between two
#: boxes pybullet's distance rounds their edges by its margin (1 mm) where its contact test
#: takes them sharp, as the model's bound does, up to 2(√3 − 1) mm apart.
PYBULLET_ABOVE = 2 * (3 ** 0.5 - 1) * 0.001 + 1e-4
#: Open pieces per segment before it is called uncertifiable (each costs pybullet queries).
MAX_PIECES = 256
#: Links carrying geometry, with the index of the last joint that moves them (-1: static).
_LINK_JOINT = {"base_link_inertia": -1, "shoulder_link": 0, "upper_arm_link": 1, "forearm_link": 2,
               "wrist_1_link": 3, "wrist_2_link": 4, "wrist_3_link": 5}


def _gaps(a: np.ndarray, b: np.ndarray, paired: bool = False) -> np.ndarray:
    """Distances between axis-aligned boxes ``[A, 2, 3]`` and ``[B, 2, 3]`` (lower, upper
    corner): ``[A, B]``, or ``[A]`` pairwise when ``paired``. A lower bound on the distance
    between anything inside them."""
    if not paired:
        a, b = a[:, None], b[None]
    gap = np.maximum(np.maximum(b[..., 0, :] - a[..., 1, :], a[..., 0, :] - b[..., 1, :]), 0.0)
    return np.sqrt((gap ** 2).sum(-1))


class MotionCertifier:
    """Certified segments for an :class:`cmpbench.scenarios.ur5e.base.ArmScenario` (cup or door)."""

    def __init__(self, scenario) -> None:
        from cmpbench.scenarios.ur5e.clearance import _link_hulls

        self.sc = scenario
        scene = scenario.scene
        self.client, self.robot, self.joints = scene.client, scene.robot, scene.joints
        hulls = _link_hulls(scenario.tool)
        kin = scenario.kin
        offsets = [float(np.linalg.norm(f[:3, 3])) for f in kin.fixed]      # joint j-1 -> joint j
        tool0 = kin.tip[:3, 3] - kin.tip[:3, :3] @ np.array([0.0, 0.0, scenario.tool.tcp_z])
        link_joint = dict(_LINK_JOINT, **{part.name: 5 for part in scenario.tool.parts})
        reach = {name: float(np.linalg.norm(hulls[name].vertices, axis=1).max())
                 + (float(np.linalg.norm(tool0)) if name not in _LINK_JOINT else 0.0) for name in link_joint}
        #: R_i: farthest robot point distal to joint i from joint i's origin (any configuration)
        self.radius = np.array([max(sum(offsets[i + 1:k + 1]) + reach[name] for name, k in link_joint.items() if k >= i)
                                for i in range(6)])
        #: r_i: the TCP's distance from joint i's origin
        self.tcp_radius = np.array([sum(offsets[i + 1:]) + float(np.linalg.norm(kin.tip[:3, 3])) for i in range(6)])
        names = list(link_joint)
        self.all_links = [scene.link_index[n] for n in names]
        self.moving = np.array([link_joint[n] >= 0 for n in names])
        self.links = [link for link, m in zip(self.all_links, self.moving) if m]     # what can meet obstacles
        # per-configuration radii: link frames are joint origins 0-5, tool parts at joint 5's
        moving_names = [n for n in names if link_joint[n] >= 0]
        self.part_reach = [n for n in moving_names if n not in _LINK_JOINT]
        self.link_reach = np.array([reach[n] for n in moving_names])
        self.distal = np.array([[link_joint[n] >= i for n in moving_names] for i in range(6)])   # [6, K]
        self.after = np.triu(np.ones((6, 6)), 1)                     # after[i, j]: joint j is distal to i
        self.self_pairs = [(scene.link_index[a], scene.link_index[b]) for a, b in scene.self_pairs]
        self.pair_a = np.array([names.index(a) for a, _ in scene.self_pairs])
        self.pair_b = np.array([names.index(b) for _, b in scene.self_pairs])
        door_body = getattr(scenario, "panel_body", None)
        self.door_body = door_body
        self.static = [b for b in scene.obstacles if b != door_body]
        self.static_boxes = np.array([p.getAABB(b, physicsClientId=self.client) for b in self.static])
        if door_body is not None:
            from cmpbench.scenarios.ur5e.door import LEVER

            _, _, half = scenario.door.panel(0.0)      # the panel spans [0, 2h₀] × [0, 2h₁] from the hinge
            self.panel_radius = float(np.hypot(2 * half[0], 2 * half[1]))
            self.lever = LEVER
        #: how far the shapes whose distance the sphere model bounds reach beyond the hulls' vertices
        self.sphere_excess = scenario.spheres.reach
        self._cache: OrderedDict[bytes, tuple[str, np.ndarray]] = OrderedDict()

    def forget(self) -> None:
        """Drop the cached per-configuration distances (they are keyed by the exact state, so a
        planner's consecutive edges share their common end; benchmarks reset between runs)."""
        self._cache.clear()

    # ------------------------------------------------------------------ bounds
    def motion(self, dq: np.ndarray) -> np.ndarray:
        """``δ``: the most any robot point moves along ``Δq [P, 6]`` (m)."""
        return np.abs(dq) @ self.radius

    def _distances(self, q: np.ndarray, probe: float = PROBE) -> tuple[bool, float, float]:
        """At one configuration (obstacles posed): (colliding, lower bound on the distance to
        the static obstacles and between link pairs, lower bound on the distance to the door);
        distances up to ``probe`` are pybullet's (negative: penetration depth)."""
        cid, robot = self.client, self.robot
        # the judge's own test (BulletScene.contacts), with the joints set in one call (15x faster)
        p.resetJointStatesMultiDof(robot, self.joints, [[float(v)] for v in q], physicsClientId=cid)
        p.performCollisionDetection(physicsClientId=cid)
        colliding = bool(rb.penetrating(cid, robot))
        boxes = np.array([p.getAABB(robot, link, physicsClientId=cid) for link in self.all_links])   # [L, 2, 3]
        gaps = _gaps(boxes[self.moving], self.static_boxes)                       # [moving, static]
        self_gaps = _gaps(boxes[self.pair_a], boxes[self.pair_b], paired=True)
        d_static = min(self._bound(gaps.ravel(), lambda k: self._closest(self.static[k % len(self.static)],
                                                                         self.links[k // len(self.static)], probe=probe), probe),
                       self._bound(self_gaps, lambda k: self._closest(robot, *self.self_pairs[k], probe=probe), probe))
        d_door = np.inf
        if self.door_body is not None:
            door_box = np.array(p.getAABB(self.door_body, physicsClientId=cid))[None]
            door_gaps = _gaps(boxes, door_box)[:, 0]         # the base too: the door moves towards it
            d_door = self._bound(door_gaps, lambda k: self._closest(self.door_body, self.all_links[k], probe=probe), probe)
        return colliding, d_static, d_door

    @staticmethod
    def _bound(gaps: np.ndarray, closest, probe: float = PROBE) -> float:
        """Lower bound over pairs: a pair's box gap where it is ≥ ``probe``, else pybullet's distance."""
        near = gaps < probe
        far = gaps[~near].min() if (~near).any() else np.inf
        return min([far] + [closest(k) for k in np.flatnonzero(near)])

    def _closest(self, body: int, link_a: int, link_b: int = -1, probe: float = PROBE) -> float:
        """pybullet's distance (≤ ``probe``) between ``link_a`` of the robot and ``link_b`` of ``body``."""
        pts = p.getClosestPoints(self.robot, body, probe, link_a, link_b, physicsClientId=self.client)
        return min((c[8] for c in pts), default=probe) - GJK_SLACK

    def signed_distances(self, q: np.ndarray, cap: float) -> np.ndarray:
        """Signed distance ``[N]`` (m) between the robot and the obstacles and between its
        checked link pairs, on pybullet's geometry (the judge's), capped at ``cap``; negative:
        the deepest penetration. Not cached: training labels are each computed once."""
        sc = self.sc
        panel = sc.panel_angle(q) if self.door_body is not None else None
        out = np.empty(len(q))
        for i, x in enumerate(q):
            if panel is not None:
                sc._place_door(float(panel[i]))
            _, d_static, d_door = self._distances(x, probe=cap)
            out[i] = min(d_static, d_door, cap)
        return out

    def evaluate(self, q: np.ndarray) -> tuple[list[str], np.ndarray]:
        """Per state: why it is invalid ('' if valid) and its values ``[d_static, d_door, d_M,
        ρ, θ, robot radii (6), TCP radii (6), sphere d_static, sphere d_door]`` (the first two
        are pybullet's, NaN until :meth:`proven` needs them); states seen recently come from a cache (a
        path's consecutive segments, and a planner's consecutive edges, share their ends)."""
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
        values = np.empty((len(q), 19))
        for i, k in enumerate(keys):
            values[i] = found[k][1]
        return [found[k][0] for k in keys], values

    def _compute(self, q: np.ndarray, keys: list[bytes]) -> dict[bytes, tuple[str, np.ndarray]]:
        sc = self.sc
        origins, _, t_tcp = sc.kin.forward(q)
        d_m = self._manifold_bound(q, t_tcp[:, :3, 3])
        tcp = t_tcp[:, :3, 3]
        values = np.zeros((len(q), 19))
        values[:, 2], values[:, 5:17] = d_m, self._radii(origins, tcp)
        values[:, :2] = np.nan                         # pybullet's bounds: computed when a piece needs them
        values[:, 17:] = sc.spheres.distances(q, SPHERE_CAP, SPHERE_CAP_DOOR)
        if self.door_body is not None:
            values[:, 3] = np.linalg.norm(tcp[:, :2] - sc.door.hinge, axis=1)
            values[:, 4] = sc.door_angle(tcp)
        in_bounds = sc.in_bounds(q)
        free = np.zeros(len(q), dtype=bool)
        if in_bounds.any():
            free[in_bounds] = sc.collision_free(q[in_bounds])     # the judge's verdict (sphere model first)
        computed = {}
        for i, (x, key) in enumerate(zip(q, keys)):
            if not in_bounds[i]:
                reason, values[i, :2], values[i, 17:] = "out of bounds", -np.inf, -np.inf
            else:
                reason = "" if free[i] else "in collision"
            if not reason and d_m[i] > sc.tolerance:
                reason = f"leaves the manifold: d_M {d_m[i]:.3g} > tolerance {sc.tolerance:.3g}"
            computed[key] = self._cache[key] = (reason, values[i])
        while len(self._cache) > CACHE_SIZE:
            self._cache.popitem(last=False)
        return computed

    def _manifold_bound(self, q: np.ndarray, tcp: np.ndarray) -> np.ndarray:
        """``d_M``, or an upper bound on it where that proves the tolerance. door: the handle
        pose at the door angle ``θ(q)`` the TCP implies is one of the poses ``d_M`` minimises
        over (if ``θ(q) ∈ [0, θ_max]``), and its distance is ``√(F₀² + F₁² + ℓ²‖F₂:₅‖²)`` in closed
        form (the TCP and the handle lie at the same angle about the hinge; ``‖log‖`` is the
        rotation angle); the exact minimisation runs only where that bound exceeds the tolerance."""
        sc = self.sc
        if self.door_body is None:
            return sc.manifold_distance(q)
        f = np.atleast_2d(sc.constraint(q))
        bound = np.sqrt(f[:, 0] ** 2 + f[:, 1] ** 2 + (self.lever * np.linalg.norm(f[:, 2:], axis=1)) ** 2)
        theta = sc.door_angle(tcp)
        exact = ~((theta >= 0) & (theta <= sc.door.theta_max) & (bound <= sc.tolerance))
        if exact.any():
            bound[exact] = sc.manifold_distance(q[exact])
        return bound

    def _radii(self, origins: np.ndarray, tcp: np.ndarray) -> np.ndarray:
        """``[N, 12]``: per joint ``i`` at each configuration, the farthest robot point and the
        TCP from joint ``i``'s origin (joint origins ``[N, 6, 3]``, TCP ``[N, 3]``)."""
        frame = np.concatenate([origins, origins[:, 5:6].repeat(len(self.part_reach), 1)], axis=1)   # link frames
        span = np.linalg.norm(frame[:, None, :, :] - origins[:, :, None, :], axis=3) + self.link_reach  # [N, 6, K]
        span = np.where(self.distal[None], span, 0.0).max(axis=2)
        return np.concatenate([span, np.linalg.norm(tcp[:, None] - origins, axis=2)], axis=1)

    def _piece_radii(self, dq, va, vb):
        """Per joint, bounds over the piece of the robot's and the TCP's distance from the joint:
        the smaller end value plus how far the distal joints can move that point (``Σ_{j>i} R_j
        |Δq_j|``), and never above the configuration-free bound."""
        distal_motion = (dq[:, None, :] * self.after[None]) @ self.radius        # [P, 6]
        robot = np.minimum(np.minimum(va[:, 5:11], vb[:, 5:11]) + distal_motion, self.radius)
        tcp = np.minimum(np.minimum(va[:, 11:17], vb[:, 11:17]) + distal_motion, self.tcp_radius)
        return robot, tcp

    def proven(self, qa, qb, va, vb) -> np.ndarray:
        """A piece is proven by the sphere model's distances, or failing that by pybullet's
        (computed only for such pieces) exactly as without the sphere model, so everything
        proven before still is."""
        ok = self._proven(qa, qb, va, vb, True)
        # pybullet's bounds exceed the sphere model's exact ones by at most PYBULLET_ABOVE, so it
        # is asked only where that much more could prove the piece
        hope_a, hope_b = va.copy(), vb.copy()
        caps = np.array([SPHERE_CAP, SPHERE_CAP_DOOR])
        hope_a[:, :2] = np.where(va[:, 17:] >= caps, np.inf, va[:, 17:] + PYBULLET_ABOVE)     # capped: unknown
        hope_b[:, :2] = np.where(vb[:, 17:] >= caps, np.inf, vb[:, 17:] + PYBULLET_ABOVE)
        todo = np.flatnonzero(~ok & self._manifold_ok(qa, qb, va, vb) & self._proven(qa, qb, hope_a, hope_b, False))
        if len(todo):
            va, vb = va[todo].copy(), vb[todo].copy()
            self._exact_bounds(qa[todo], va)
            self._exact_bounds(qb[todo], vb)
            ok[todo] = self._proven(qa[todo], qb[todo], va, vb, False)
        return ok

    def _exact_bounds(self, q: np.ndarray, v: np.ndarray) -> None:
        """Fill pybullet's distance bounds (values 0, 1) where they are not computed yet, and
        keep them in the cache."""
        for i in np.flatnonzero(np.isnan(v[:, 0])):
            key = q[i].tobytes()
            if key in self._cache and not np.isnan(self._cache[key][1][0]):
                v[i, :2] = self._cache[key][1][:2]
                continue
            if self.door_body is not None:
                self.sc._place_door(float(self.sc.panel_angle(q[i][None])[0]))
            _, v[i, 0], v[i, 1] = self._distances(q[i])
            if key in self._cache:
                self._cache[key][1][:2] = v[i, :2]

    def _manifold_ok(self, qa, qb, va, vb) -> np.ndarray:
        dq = np.abs(qb - qa)
        _, tcp_r = self._piece_radii(dq, va, vb)
        turn, tcp_move = dq.sum(axis=1), (dq * tcp_r).sum(axis=1)
        manifold = turn if self.door_body is None else np.hypot(tcp_move, self.lever * turn)
        return (va[:, 2] + vb[:, 2] + manifold) / 2 <= self.sc.tolerance

    def _proven(self, qa, qb, va, vb, spheres: bool) -> np.ndarray:
        """The proof on the sphere model's distances (values 17, 18; their points reach at most
        ``SPHERE_EXCESS`` beyond the hulls' farthest vertices, which the motion bound adds) or
        on pybullet's (values 0, 1)."""
        dq = np.abs(qb - qa)
        if spheres:
            grow = self.sphere_excess
            distal = (dq[:, None, :] * self.after[None]) @ (self.radius + grow)
            robot_r = np.minimum(np.minimum(va[:, 5:11], vb[:, 5:11]) + grow + distal, self.radius + grow)
            _, tcp_r = self._piece_radii(dq, va, vb)
            col = 17
        else:
            robot_r, tcp_r = self._piece_radii(dq, va, vb)
            col = 0
        delta = (dq * robot_r).sum(axis=1)
        free = va[:, col] + vb[:, col] > delta
        turn, tcp_move = dq.sum(axis=1), (dq * tcp_r).sum(axis=1)
        if self.door_body is None:
            manifold = turn                                   # tilt: 1-Lipschitz in ‖Δq‖₁
        else:
            manifold = np.hypot(tcp_move, self.lever * turn)
            rho_min = (va[:, 3] + vb[:, 3] - tcp_move) / 2
            with np.errstate(divide="ignore", invalid="ignore"):
                swing = np.where(rho_min > 0, tcp_move / rho_min, np.inf)
            no_wrap = np.maximum(np.abs(va[:, 4]), np.abs(vb[:, 4])) + swing < np.pi
            door_move = self.panel_radius * np.minimum(swing, self.sc.door.theta_max)
            free &= no_wrap & (va[:, col + 1] + vb[:, col + 1] > delta + door_move)
        return free & ((va[:, 2] + vb[:, 2] + manifold) / 2 <= self.sc.tolerance)

    def certify(self, a: np.ndarray, b: np.ndarray) -> list[str]:
        return certify_by_bisection(a, b, self.evaluate, self.proven, initial_step=1.9 * PROBE, max_pieces=MAX_PIECES,
                                    step_norm=lambda d: np.abs(d) @ self.radius)
