"""What ``cup-v1`` and ``door-v1`` share: the arm in front of the cabinet, exact pybullet
validity, the conservative torch clearance, Newton projection with a joint-limit clamp, and
the snapshot render."""
from __future__ import annotations

import numpy as np
import torch

from cmpbench.scenario import Scenario, _as_batch
from cmpbench.types import CmpbenchError
from scenarios.ur5e import robot as rb
from scenarios.ur5e.cabinet import Cabinet, table_box
from scenarios.ur5e.clearance import MARGIN, ArmGeometry, chunked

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

    # ------------------------------------------------------------------ kinematics
    def tcp(self, q: np.ndarray) -> np.ndarray:
        """``T_tcp [N, 4, 4]`` (numpy)."""
        return self.kin.forward(_as_batch(q, 6))[2]

    def tcp_torch(self, q: torch.Tensor) -> torch.Tensor:
        """``T_tcp [N, 4, 4]`` from pytorch-kinematics (differentiable)."""
        return self.chain.forward_kinematics(q.to(torch.float64)).get_matrix()

    # --------------------------------------------------------------------- validity
    def _pose_obstacles(self, q: np.ndarray) -> None:
        """Move configuration-dependent obstacles (the door) before a check."""

    def collision_free(self, q: np.ndarray) -> np.ndarray:
        q = _as_batch(q, self.dim)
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
        the table, the door and the arm itself (see :mod:`scenarios.ur5e.clearance`).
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

    # -------------------------------------------------------------------- projection
    def project(self, q, *, tol=None, max_iter=50):
        """Gauss-Newton on ``F`` with the iterate clamped to the joint limits; success also
        requires ``d_M`` below ``tol`` (default 1e-9; ``F = 0`` has spurious roots such as an upside-down cup)."""
        tol = 1e-9 if tol is None else tol
        q = np.clip(np.array(q, dtype=np.float64), self.bounds[:, 0], self.bounds[:, 1])
        for _ in range(max_iter):
            f = self.constraint(q)
            if f @ f < tol * tol:
                break
            jac = self.constraint_jacobian(q)
            q = np.clip(q - jac.T @ np.linalg.solve(jac @ jac.T + 1e-12 * np.eye(len(f)), f),
                        self.bounds[:, 0], self.bounds[:, 1])
        return q, bool(self.manifold_distance_numpy(q[None])[0] < tol)

    def _check_batch(self, q: np.ndarray) -> tuple[np.ndarray, bool]:
        q = np.asarray(q, dtype=np.float64)
        if q.shape[-1] != self.dim or q.ndim not in (1, 2):
            raise CmpbenchError(f"{self.id}: expected configurations of shape [6] or [N, 6], got {list(q.shape)}")
        return np.atleast_2d(q), q.ndim == 1

    # ------------------------------------------------------------------------ render
    def render(self, paths, file, *, title=None, frames: int = 4) -> None:
        from scenarios.ur5e.render import render_strip

        render_strip(self, [np.asarray(p, dtype=np.float64) for p in paths], file, frames=frames, title=title)
