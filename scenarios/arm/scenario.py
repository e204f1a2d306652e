"""An arm scenario from configuration: an :class:`~cmpbench.scenarios.arm.scene.Arm` (URDF,
joints, geometry links), a :class:`~cmpbench.scenarios.arm.task.TaskConstraint`, joint limits,
static boxes and :class:`~cmpbench.scenarios.arm.obstacles.MovingObstacle` s. From those it
builds everything a :class:`cmpbench.scenario.Scenario` needs, for any number of joints:

* validity: the compiled sphere model decides what it can (free under the outer spheres,
  colliding under the inner ones) and pybullet, the judge's geometry, decides the band between —
  the same verdict at microseconds per state;
* ``F``, ``∂F/∂q``, projection and ``d_M`` from the task constraint;
* certified segments (:mod:`cmpbench.scenarios.arm.motion`), the obstacle distance of the field
  planners' labels, the conservative torch clearance (:mod:`cmpbench.scenarios.arm.clearance`)
  and snapshots (:mod:`cmpbench.scenarios.arm.render`).
"""
from __future__ import annotations

import time

import numpy as np
import pybullet as p
import torch

from cmpbench.scenario import Scenario, as_batch
from cmpbench.scenarios.arm.clearance import MARGIN as CLEARANCE_MARGIN, ArmGeometry, chunked
from cmpbench.scenarios.arm import collision, task_kernels
from cmpbench.scenarios.arm.collision import BAND, FREE, MARGIN
from cmpbench.scenarios.arm.sphere_model import SphereModel
from cmpbench.scenarios.arm.kinematics import Kinematics
from cmpbench.scenarios.arm.scene import Arm, BulletScene
from cmpbench.scenarios.arm.urdf import link_hulls
from cmpbench.types import CmpbenchError

#: Caps (m) above which :meth:`ArmScenario.obstacle_distance` skips the sphere bound: in a
#: cluttered scene it is rarely that clear, so the pass would only add its cost.
SPHERE_CAP_USEFUL = 0.2
_WOOD, _GREY = (0.78, 0.62, 0.45, 1), (0.6, 0.6, 0.62, 1)


def portable(q: np.ndarray) -> np.ndarray:
    """Query coordinates rounded to 1e-10 rad: IK results differ across platforms and code
    paths by ~1e-15–1e-13, which would flip the query file's 12th digit; at 10 digits a flip
    is rare, and d_M stays ≤ 1e-9."""
    return np.round(q, 10)


class ArmScenario(Scenario):
    """A scenario of ``arm`` under ``task``. ``boxes``: static ``(name, centre, half extents)``,
    axis aligned (a box named ``table`` is drawn grey); ``spheres``: the fitted sphere model
    ``{link: (outer [K, 4], inner [K, 4])}`` (:mod:`cmpbench.scenarios.arm.spheres`);
    ``clearance_spheres``: spheres per link of the torch clearance's cover."""

    def __init__(self, arm: Arm, task, bounds: np.ndarray, boxes: list, *, moving=(), spheres: dict,
                 clearance_spheres: dict[str, int]) -> None:
        self.arm, self.task, self.boxes, self.moving_obstacles = arm, task, list(boxes), tuple(moving)
        self.bounds = np.asarray(bounds, dtype=np.float64)
        self._lo, self._hi = (np.ascontiguousarray(self.bounds[:, i]) for i in (0, 1))
        self.dim = len(arm.joints)
        self._one_shape = (self.dim,)
        self.constraint_dim = task.rows
        self.chain = arm.chain
        self.kin = Kinematics(self.chain, task.tips)
        self.hulls = link_hulls(arm.urdf)
        self.scene = BulletScene(arm, self.chain)
        for name, centre, half in self.boxes:
            self.scene.add_box(name, half, centre, rgba=_GREY if name == "table" else _WOOD)
        for mover in self.moving_obstacles:
            mover.attach(self.scene)
        self.spheres = self._sphere_model(spheres)
        task.bind(self.kin, self.bounds)
        self._clearance_spheres = clearance_spheres
        self._geometry: ArmGeometry | None = None
        self._motion = None

    def _sphere_model(self, fitted: dict) -> SphereModel:
        """The compiled sphere model of this arm, tool and scene. A fixed base never moves, so
        it is tested against the static boxes once, here."""
        moving = [n for n in self.arm.links if self.chain.frame(n)[0] >= 0]
        for base in set(self.arm.links) - set(moving):
            for body in self.scene.obstacles:
                if p.getClosestPoints(self.scene.robot, body, 0.0, self.scene.link_index[base], -1,
                                      physicsClientId=self.scene.client):
                    raise CmpbenchError(f"{self.id}: the robot's {base} touches obstacle {self.scene.obstacles[body]}")
        links = {n: fitted[n] for n in self.arm.links} | {t: (np.zeros((0, 4)), np.zeros((0, 4))) for t in self.task.tips}
        boxes = [(c, np.eye(3), h) for _, c, h in self.boxes]
        cores, box_links = self.scene.cores(self.arm.links, MARGIN)
        hinged = [m.sphere_box(self.task.tips[m.tip]) for m in self.moving_obstacles]
        return SphereModel(self.chain, links, boxes, moving, hinged, self.scene.self_pairs, cores, MARGIN, box_links,
                           self._subtrees(moving))

    def _subtrees(self, moving: list[str]) -> dict[str, int] | None:
        """``{link: g}``, the root subtree that moves each moving link, on a tree with several roots
        (two arms on one table); ``None`` for one."""
        lineage = self.chain.lineage()
        roots = [j for j in range(len(self.chain.parent)) if self.chain.parent[j] < 0]
        if len(roots) < 2:
            return None
        return {n: next(g for g, r in enumerate(roots) if lineage[r, self.chain.frame(n)[0]]) for n in moving}

    # ------------------------------------------------------------------ kinematics
    def tcp(self, q: np.ndarray) -> np.ndarray:
        """``[N, 4, 4]`` frame of the first tip."""
        return self.kin.tip(as_batch(q, self.dim))

    def tcp_torch(self, q: torch.Tensor) -> torch.Tensor:
        """``[N, 4, 4]`` frame of the first tip (torch, differentiable)."""
        return self.kin.poses_torch(q, self.task.tips[:1])[:, 0]

    # ------------------------------------------------------------------- constraint
    def constraint(self, q: np.ndarray) -> np.ndarray:
        if type(q) is np.ndarray and q.shape == self._one_shape and q.dtype == np.float64 and q.flags.c_contiguous:
            return self.task.one(q, False)[0]       # a sampler's per-state call: nothing else on the way
        return self.task.residual(self._checked(q))

    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        if type(q) is np.ndarray and q.shape == self._one_shape and q.dtype == np.float64 and q.flags.c_contiguous:
            return self.task.one(q, True)[1]
        return self.task.jacobian(self._checked(q))

    def project(self, q, *, tol=None, max_iter=50):
        """Gauss-Newton on ``F`` with the iterate clamped to the joint limits (compiled). Succeeds
        when ``‖F‖ < tol`` (default 1e-9) at a true root of ``F``."""
        return self.task.project(q, 1e-9 if tol is None else tol, max_iter)

    #: Steps per compiled call of :meth:`walk` (between two looks at the clock).
    WALK_CHUNK = 64

    def walk(self, q: np.ndarray, target: np.ndarray, *, step: float, min_progress: float, max_length: float,
             check_states: bool, tol: float, max_iter: int, deadline: float) -> tuple[list[np.ndarray], bool, int]:
        """ConstrainedExtend's walk from ``q`` towards ``target`` compiled
        (:mod:`cmpbench.scenarios.arm.walk`): the kept states, whether the last is ``target`` and
        how many projections it took, as :meth:`cmpbench.planners._shortcut.ConstrainedExtender.extend`
        would return them (``check_states``: each state's validity too); it looks at the clock
        every :data:`WALK_CHUNK` steps."""
        from cmpbench.scenarios.arm import motion_kernel, walk

        q, target = np.array(q, dtype=np.float64), np.ascontiguousarray(target, dtype=np.float64)
        out = np.empty((self.WALK_CHUNK, self.dim))
        task, cert = self.task, self.motion_certifier        # the certifier keeps pybullet's band verdicts
        states, walked, projections = [], 0.0, 0
        motion_kernel.CALLBACKS.append(cert)
        try:
            while True:
                n, reached, done, status, walked = walk.walk(q, target, step, min_progress, max_length, walked, check_states,
                                                             out, task.kind, task.params, self.kin.packed, self._lo, self._hi,
                                                             task.rows, tol, max_iter, *self.spheres.buffers)
                projections += done
                states.extend(out[:n].copy())
                if status == walk.DONE:
                    return states, reached, projections
                if time.perf_counter() > deadline:
                    return states, False, projections
                q = states[-1].copy()
        finally:
            motion_kernel.CALLBACKS.pop()

    def project_steps(self, q: np.ndarray, target: np.ndarray, eps: float, k: int) -> tuple[list[np.ndarray], str]:
        """CoMPNetX's up to ``k`` projected steps of ``eps`` from ``q`` towards ``target`` (its
        sampler's extension, :mod:`cmpbench.scenarios.arm.walk`) in one compiled call: the states
        and why they stopped (``reached``, ``blocked``, ``more``)."""
        from cmpbench.scenarios.arm import walk

        out, task = np.empty((k, self.dim)), self.task
        n, status = walk.steps(np.ascontiguousarray(q, dtype=np.float64), np.ascontiguousarray(target, dtype=np.float64),
                               float(eps), out, task.kind, task.params, self.kin.packed, self._lo, self._hi, task.rows,
                               1e-9, 50)
        return list(out[:n]), ("reached", "blocked", "more")[status]

    def manifold_distance_numpy(self, q: np.ndarray) -> np.ndarray:
        return self.task.distance(self.kin.frames(q)[2])

    def manifold_distance_torch(self, q: torch.Tensor) -> torch.Tensor:
        return self.task.distance_torch(self.kin.poses_torch(q, self.task.tips)).to(q.dtype)

    def _checked(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=np.float64)
        if q.shape[-1] != self.dim or q.ndim not in (1, 2):
            raise CmpbenchError(f"{self.id}: expected configurations of shape [{self.dim}] or [N, {self.dim}], "
                                f"got {list(q.shape)}")
        return np.ascontiguousarray(q)

    # --------------------------------------------------------------------- validity
    def place_obstacles(self, q: np.ndarray) -> None:
        """Pose the moving obstacles in the pybullet scene for one configuration ``q``."""
        if self.moving_obstacles:
            tips = self.kin.frames(q[None])[2][0]
            for mover in self.moving_obstacles:
                mover.place(self.scene, tips)

    def is_valid(self, q: np.ndarray) -> np.ndarray:
        """Bounds and collisions (:meth:`cmpbench.scenario.Scenario.is_valid`) in one compiled call:
        planners ask one state at a time, where numpy's per-call cost on the bounds was most of it,
        and a batch of one goes to :meth:`valid_one`, which makes no arrays in the kernel."""
        q = as_batch(q, self.dim)
        if len(q) == 1:
            return np.array([self.valid_one(np.ascontiguousarray(q[0]))])
        return self._decide(q, self._lo, self._hi)

    def collision_free(self, q: np.ndarray) -> np.ndarray:
        """:meth:`collision_free_exact`'s verdict, decided by the sphere model where it can and by
        the exact check only in the band between."""
        return self._decide(as_batch(q, self.dim), None, None)

    def valid_one(self, q: np.ndarray) -> bool:
        """:meth:`is_valid` of one state ``q [J]`` (a C-contiguous float array), as a single compiled
        call — OMPL's validity callback."""
        code = collision.classify_one(q, self._lo, self._hi, *self.spheres.buffers)
        return code == FREE or (code == BAND and bool(self.collision_free_exact(q[None])[0]))

    def rows_into(self):
        """``(function, jacobian)``: ``F`` and ``∂F/∂q`` at ``x`` written into ``out``, each one
        compiled call with no array made — OMPL's constraint callbacks."""
        task, rows = self.task, task_kernels.rows
        kind, params, chain = task.kind, task.params, self.kin.packed
        f, jac = np.empty(task.rows), np.empty((task.rows, self.dim))

        def function(x, out):
            rows(kind, params, chain, x, out, jac, False)

        def jacobian(x, out):
            rows(kind, params, chain, x, f, out, True)
        return function, jacobian

    def projection_into(self, tol: float, max_iter: int):
        """``x → converged``: :meth:`project` written into ``x`` (a writable C-contiguous float
        array), one compiled call with no array made — OMPL's projection callback."""
        task, into = self.task, task_kernels.project_into
        kind, params, chain, lo, hi, k = task.kind, task.params, self.kin.packed, self._lo, self._hi, task.rows
        f, jac, tol, max_iter = np.empty(k), np.empty((k, self.dim)), float(tol), int(max_iter)
        return lambda x: into(kind, params, chain, x, lo, hi, k, tol, max_iter, f, jac)

    def _decide(self, q: np.ndarray, lo, hi) -> np.ndarray:
        codes, n_band = self.spheres.classify_counted(q, lo, hi)
        out = codes == FREE
        if n_band:
            band = np.flatnonzero(codes == BAND)
            out[band] = self.collision_free_exact(q[band])
        return out

    def collision_free_exact(self, q: np.ndarray) -> np.ndarray:
        """pybullet's verdict per state (the judge's geometry), moving obstacles posed."""
        q = as_batch(q, self.dim)
        tips = self.kin.frames(q)[2] if self.moving_obstacles else None    # one batched FK for all
        out = np.empty(len(q), dtype=bool)
        for i, x in enumerate(q):
            for mover in self.moving_obstacles:
                mover.place(self.scene, tips[i])
            out[i] = not self.scene.colliding(x)
        return out

    @property
    def motion_certifier(self):
        """The :class:`cmpbench.scenarios.arm.motion.MotionCertifier` of this scene (built on first use)."""
        from cmpbench.scenarios.arm.motion import MotionCertifier

        if self._motion is None:
            self._motion = MotionCertifier(self)
        return self._motion

    def certify_segments(self, a: np.ndarray, b: np.ndarray) -> list[str]:
        """The certified motion check of :mod:`cmpbench.scenarios.arm.motion` (collisions,
        self-collisions, the moving obstacles and the manifold, bounded between samples)."""
        return self.motion_certifier.certify(as_batch(a, self.dim), as_batch(b, self.dim))

    def obstacle_distance(self, q: np.ndarray, cap: float) -> np.ndarray:
        """pybullet's signed distance (m, capped at ``cap``) to the obstacles and between the
        checked link pairs — the judge's geometry — rather than :meth:`clearance`, whose
        conservative bound is centimetres short and calls many free poses colliding. Where the
        sphere model's lower bound already reaches ``cap`` the answer is ``cap`` without pybullet."""
        q = as_batch(q, self.dim)
        if cap > SPHERE_CAP_USEFUL:          # the bound almost never reaches such a cap: pybullet only
            return self.motion_certifier.signed_distances(q, cap)
        out = np.minimum(self.spheres.distances(q, cap).min(axis=1), cap)
        near = out < cap          # the sphere bound proves the cap elsewhere
        if near.any():
            out[near] = self.motion_certifier.signed_distances(q[near], cap)
        return out

    @property
    def geometry(self) -> ArmGeometry:
        """Outer link models for the torch clearance (built on first use, a few seconds)."""
        if self._geometry is None:
            moving = {n for n in self.arm.links if self.chain.frame(n)[0] >= 0}
            self._geometry = ArmGeometry(self.hulls, self._clearance_spheres, moving, self.kin.poses_torch,
                                         self.scene.self_pairs)
        return self._geometry

    def clearance(self, q: torch.Tensor) -> torch.Tensor:
        """Conservative signed clearance (m) of the arm and its tool against the boxes, the moving
        obstacles and itself (:mod:`cmpbench.scenarios.arm.clearance`). Not differentiable (the
        poses are, the min/max structure is piecewise)."""
        geo = self.geometry

        def batch(x):
            with torch.no_grad():
                rot, pos = geo.poses(x)
                verts = geo.world_vertices(rot, pos)
                c = torch.minimum(geo.self_clearance(rot, pos, verts), geo.boxes_clearance(rot, pos, verts, self.boxes))
                if self.moving_obstacles:
                    tips = self.kin.frames(x.numpy())[2]
                    for mover in self.moving_obstacles:
                        centre, rot_b, half = mover.boxes(tips)
                        c = torch.minimum(c, geo.posed_box_clearance(rot, pos, verts, torch.tensor(centre),
                                                                     torch.tensor(rot_b), torch.tensor(half)))
                return c - CLEARANCE_MARGIN

        return chunked(batch, q.detach(), chunk=256).to(q.dtype)

    # ------------------------------------------------------------------------ render
    #: Where the snapshots' camera looks (world, m) and from how far; scenarios aim it at their scene.
    camera_target = (0.35, 0.0, 0.3)
    camera_distance = 1.5

    def render(self, paths, file, *, title=None, labels=None, frames: int = 3) -> None:
        from cmpbench.scenarios.arm.render import render_strip

        render_strip(self, [np.asarray(p, dtype=np.float64) for p in paths], file, frames=frames, title=title,
                     labels=labels)
