"""What ``cup-v1`` and ``door-v1`` share: the arm in front of the cabinet, exact pybullet
validity, the conservative torch clearance, Newton projection with a joint-limit clamp, and
the snapshot render."""
from __future__ import annotations

import numpy as np
import torch

from cmpbench.scenario import Scenario, as_batch
from cmpbench.types import CmpbenchError
from cmpbench.scenarios.ur5e import robot as rb
from cmpbench.scenarios.ur5e.cabinet import Cabinet, table_box
from cmpbench.scenarios.arm.collision import BAND, FREE
from cmpbench.scenarios.ur5e.clearance import MARGIN, ArmGeometry, chunked

def portable(q: np.ndarray) -> np.ndarray:
    """Query coordinates rounded to 1e-10 rad: IK results differ across platforms and code
    paths by ~1e-15–1e-13, which would flip the query file's 12th digit; at 10 digits a flip
    is rare, and d_M stays ≤ 1e-9."""
    return np.round(q, 10)


#: Caps (m) above which :meth:`ArmScenario.obstacle_distance` skips the sphere bound: in the
#: cabinet it is rarely that clear, so the pass would only add its cost.
SPHERE_CAP_USEFUL = 0.2

GRIPPER = rb.Part("gripper", "box", (0.035, 0.045, 0.05), (0.0, 0.0, 0.05))   # a 2-finger gripper's body, 10 cm long


class ArmScenario(Scenario):
    """A UR5e scenario; subclasses set the tool, limits and constraint."""

    tool: rb.Tool
    cabinet: Cabinet

    def __init__(self, bounds: np.ndarray) -> None:
        self.dim = 6
        self.bounds = np.asarray(bounds, dtype=np.float64)
        self.kin = rb.Kinematics(self.tool)
        self.chain = rb.tcp_chain(self.tool)
        self.boxes = self.cabinet.boxes() + [table_box()]
        self.scene = rb.BulletScene(self.tool)
        for name, centre, half in self.boxes:
            self.scene.add_box(name, half, centre, rgba=(0.6, 0.6, 0.62, 1) if name == "table" else (0.78, 0.62, 0.45, 1))
        self._geometry: ArmGeometry | None = None
        self.spheres = self._sphere_model()

    def _hinged(self) -> list:
        """Hinged obstacles of the sphere model (the door panel)."""
        return []

    def _sphere_model(self):
        """The compiled sphere model (:mod:`cmpbench.scenarios.arm.collision`) of this arm, tool
        and scene. The base never moves, so it is tested against the static boxes once, here."""
        import pybullet as p

        from cmpbench.scenarios.arm.chain import Chain
        from cmpbench.scenarios.arm.collision import MARGIN, SphereModel
        from cmpbench.scenarios.ur5e import spheres

        fitted = spheres.load()
        names = list(rb.ARM_LINKS) + [part.name for part in self.tool.parts]
        links = {n: fitted[n] for n in names} | {"tcp": (np.zeros((0, 4)), np.zeros((0, 4)))}
        base = self.scene.link_index["base_link_inertia"]
        for body in self.scene.obstacles:
            if p.getClosestPoints(self.scene.robot, body, 0.0, base, -1, physicsClientId=self.scene.client):
                raise CmpbenchError(f"{self.id}: the robot's base touches obstacle {self.scene.obstacles[body]}")
        boxes = [(c, np.eye(3), h) for _, c, h in self.boxes]
        hulls, box_links = spheres.bullet_cores(self.scene, names, MARGIN)
        return SphereModel(Chain(rb.urdf_text(self.tool), rb.JOINTS), links, boxes, names[1:], self._hinged(),
                           self.scene.self_pairs, hulls, MARGIN, box_links)

    @property
    def motion_certifier(self):
        """:class:`cmpbench.scenarios.ur5e.motion.MotionCertifier` of this scene (built on first use)."""
        from cmpbench.scenarios.ur5e.motion import MotionCertifier

        if getattr(self, "_motion", None) is None:
            self._motion = MotionCertifier(self)
        return self._motion

    def certify_segments(self, a: np.ndarray, b: np.ndarray) -> list[str]:
        """The certified motion check of :mod:`cmpbench.scenarios.ur5e.motion` (collisions, self-collisions,
        the moving door and the manifold, bounded between samples)."""
        return self.motion_certifier.certify(as_batch(a, self.dim), as_batch(b, self.dim))

    def obstacle_distance(self, q: np.ndarray, cap: float) -> np.ndarray:
        """pybullet's signed distance (m, capped at ``cap``) to the cabinet, table, door and the
        arm itself — the judge's geometry — rather than :meth:`clearance`, whose conservative
        bound is a median ~1 cm (90 %: ~4.5 cm) short and calls many free shelf poses
        colliding (on cup-v1 a valid reference path reaches a bound of −22 mm). Where the sphere
        model's lower bound already reaches ``cap`` the answer is ``cap`` without pybullet."""
        q = as_batch(q, self.dim)
        if cap > SPHERE_CAP_USEFUL:          # the bound almost never reaches such a cap: pybullet only
            return self.motion_certifier.signed_distances(q, cap)
        out = np.minimum(self.spheres.distances(q, cap).min(axis=1), cap)
        near = out < cap          # the sphere bound proves the cap elsewhere
        if near.any():
            out[near] = self.motion_certifier.signed_distances(q[near], cap)
        return out

    # ------------------------------------------------------------------ kinematics
    def tcp(self, q: np.ndarray) -> np.ndarray:
        """``T_tcp [N, 4, 4]`` (numpy)."""
        return self.kin.forward(as_batch(q, 6))[2]

    def tcp_torch(self, q: torch.Tensor) -> torch.Tensor:
        """``T_tcp [N, 4, 4]`` from pytorch-kinematics (differentiable)."""
        return self.chain.forward_kinematics(q.to(torch.float64)).get_matrix()

    # --------------------------------------------------------------------- validity
    def _pose_obstacles(self, q: np.ndarray) -> None:
        """Move configuration-dependent obstacles (the door) before a check."""

    def is_valid(self, q: np.ndarray) -> np.ndarray:
        """Bounds and collisions in one compiled pass (the kernel tests the joint limits first):
        per state a few microseconds, which numpy's per-call overhead would otherwise exceed."""
        q = as_batch(q, self.dim)
        codes = self.spheres.classify(q, self.bounds[:, 0], self.bounds[:, 1])
        out = codes == FREE
        band = np.flatnonzero(codes == BAND)
        if len(band):
            out[band] = self.collision_free_exact(q[band])
        return out

    def collision_free(self, q: np.ndarray) -> np.ndarray:
        """:meth:`collision_free_exact`'s verdict, decided by the sphere model where it can (free
        under the outer spheres, or colliding under the inner ones) and by the exact check only in
        the band between: the same verdict at microseconds per state."""
        q = as_batch(q, self.dim)
        codes = self.spheres.classify(q)
        out = codes == FREE
        band = codes == BAND
        if band.any():
            out[band] = self.collision_free_exact(q[band])
        return out

    def collision_free_exact(self, q: np.ndarray) -> np.ndarray:
        """pybullet's verdict per state (the judge's geometry)."""
        q = as_batch(q, self.dim)
        out = np.empty(len(q), dtype=bool)
        for i, x in enumerate(q):
            self._pose_obstacles(x)
            out[i] = not self.scene.colliding(x)
        return out

    @property
    def geometry(self) -> ArmGeometry:
        """Outer link models for the torch clearance (built on first use, a few seconds)."""
        if self._geometry is None:
            self._geometry = ArmGeometry(self.tool, self.scene.self_pairs)
        return self._geometry

    def _extra_clearance(self, q: torch.Tensor, rot, pos, verts) -> torch.Tensor | None:
        """Clearance to configuration-dependent obstacles, ``[N]`` or None."""
        return None

    def clearance(self, q: torch.Tensor) -> torch.Tensor:
        """Conservative signed clearance (m) of arm, tool and held object against the cabinet,
        the table, the door and the arm itself (see :mod:`cmpbench.scenarios.ur5e.clearance`).
        Not differentiable (pytorch-kinematics poses are, the min/max structure is piecewise)."""
        geo = self.geometry

        def batch(x):
            with torch.no_grad():
                rot, pos = geo.poses(x)
                verts = geo.world_vertices(rot, pos)
                c = torch.minimum(geo.self_clearance(rot, pos, verts), geo.boxes_clearance(rot, pos, verts, self.boxes))
                extra = self._extra_clearance(x, rot, pos, verts)
                return (c if extra is None else torch.minimum(c, extra)) - MARGIN

        return chunked(batch, q.detach(), chunk=256).to(q.dtype)

    # ------------------------------------------------------------------- constraint
    def _rows(self, qb: np.ndarray, with_jacobian: bool):
        """``F [N, k]``, or ``(F, ∂F/∂q [N, k, 6])`` with the Jacobian, for a batch."""
        raise NotImplementedError

    def _true_root(self, q: np.ndarray) -> bool:
        """Whether a root of ``F`` at ``q`` lies on the manifold (F has spurious roots)."""
        return True

    def constraint(self, q: np.ndarray) -> np.ndarray:
        qb, single = self._check_batch(q)
        f = self._rows(qb, False)
        return f[0] if single else f

    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        qb, single = self._check_batch(q)
        j = self._rows(qb, True)[1]
        return j[0] if single else j

    def project(self, q, *, tol=None, max_iter=50):
        """Gauss-Newton on ``F`` with the iterate clamped to the joint limits. Succeeds when
        ``‖F‖ < tol`` (default 1e-9) at a true root (not an upside-down cup, not a door angle
        outside [0, θ_max]); there ``d_M ≤ ‖F‖`` (door) or ``d_M = asin ‖F‖`` (cup)."""
        tol = 1e-9 if tol is None else tol
        q = np.clip(np.array(q, dtype=np.float64), self.bounds[:, 0], self.bounds[:, 1])
        for _ in range(max_iter):
            f, jac = self._rows(q[None], True)
            f, jac = f[0], jac[0]
            if f @ f < tol * tol:
                return q, self._true_root(q)
            q = np.clip(q - jac.T @ np.linalg.solve(jac @ jac.T + 1e-12 * np.eye(len(f)), f),
                        self.bounds[:, 0], self.bounds[:, 1])
        f = self._rows(q[None], False)[0]
        return q, bool(f @ f < tol * tol and self._true_root(q))

    def _check_batch(self, q: np.ndarray) -> tuple[np.ndarray, bool]:
        q = np.asarray(q, dtype=np.float64)
        if q.shape[-1] != self.dim or q.ndim not in (1, 2):
            raise CmpbenchError(f"{self.id}: expected configurations of shape [6] or [N, 6], got {list(q.shape)}")
        return np.atleast_2d(q), q.ndim == 1

    # ------------------------------------------------------------------------ render
    def render(self, paths, file, *, title=None, labels=None, frames: int = 3) -> None:
        from cmpbench.scenarios.ur5e.render import render_strip

        render_strip(self, [np.asarray(p, dtype=np.float64) for p in paths], file, frames=frames, title=title,
                     labels=labels)
