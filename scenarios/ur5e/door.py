"""``door-v1``: open the cabinet door by its handle.

The gripper holds the handle bar, so the tool centre point frame (13 cm along tool0's z, on
the bar axis between the fingers) must equal the handle frame ``H(θ)`` at some door angle
``θ ∈ [0, θ_max]`` (see :class:`cmpbench.scenarios.ur5e.cabinet.Door`). With ``d = p_xy − hinge``,
``θ(q) = atan2(d) − φ₀`` and the five rows are

    F(q) = ( ‖d‖ − r_handle,  p_z − z_handle,  log(H(θ(q))ᵀ R_tcp(q)) )     (m, m, rad)

(radius, height, and the rotation error at the door angle the tool position implies: a
1-D manifold, one curve per IK branch). ``d_M`` is the distance to the nearest handle pose on
the arc, ``min_θ sqrt(‖p − h(θ)‖² + (ℓ · ∠(H(θ)ᵀ R))²)`` with ℓ = 0.1 m (a rotation by
``e`` rad moves the fingertips, 10 cm out, by about ``ℓe``), in metres. The door panel is an
obstacle posed at ``θ(q)`` clamped to ``[0, θ_max]``; the handle itself is held, not an
obstacle.
"""
from __future__ import annotations

import math

import numpy as np
import pybullet as pb
import torch

from cmpbench.queries import query_record
from cmpbench.scenario import as_batch
from cmpbench.scenarios.ur5e import robot as rb
from cmpbench.scenarios.ur5e.base import GRIPPER, ArmScenario, portable
from cmpbench.scenarios.ur5e._compiled import DOOR_HANDLE, CompiledConstraint, CompiledRows, door_params
from cmpbench.scenarios.hard_splits import door_candidates, door_far_chord, hard_queries
from cmpbench.scenarios.ur5e.cabinet import Cabinet, Door

QUERY_SEED = 20261215
LEVER = 0.1                      # ℓ (m) weighting the orientation error in d_M
#: Joint limits (rad): the door sweeps the arm through pan ∈ [1.3, 2.9], so pan ∈ [0, π];
#: lift ∈ [−π, 0], one elbow and one wrist branch (elbow, wrist 2 ∈ [0, π]); wrists 1, 3 ±π.
BOUNDS = np.array([[0.0, np.pi], [-np.pi, 0.0], [0.0, np.pi], [-np.pi, np.pi], [0.0, np.pi], [-np.pi, np.pi]])
#: IK seed of the kept branch at θ = 0, found once by exploration; the branch is followed by
#: continuation in θ from there.
BRANCH_SEED = np.array([0.0, -2.5, 1.0, 2.0, -1.57, -1.57])
ARC_STEPS = 158                  # continuation steps over [0, θ_max] (0.01 rad each)


def _right_jacobian_inv(e: np.ndarray) -> np.ndarray:
    """``J_r⁻¹(e)`` ``[N, 3, 3]`` of SO(3), mapping body angular velocity to d log."""
    a = np.linalg.norm(e, axis=1)
    skew = np.zeros((len(e), 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -e[:, 2], e[:, 1], -e[:, 0]
    skew -= skew.transpose(0, 2, 1)
    safe = np.where(a < 1e-6, 1.0, a)
    coef = np.where(a < 1e-6, 1.0 / 12.0, 1.0 / safe ** 2 - (1 + np.cos(safe)) / (2 * safe * np.sin(safe)))
    return np.eye(3) + 0.5 * skew + coef[:, None, None] * skew @ skew


class DoorScenario(CompiledConstraint, ArmScenario):
    id = "door-v1"
    capabilities = frozenset({"implicit_constraint", "arm", "obstacles", "own_projection"})
    query_sha256 = "4efcb35556c247f20b947158ab7606585eb8bf21aefcfba3a8019940ba90b181"

    tool = rb.Tool(parts=(GRIPPER,), tcp_z=0.13)
    cabinet = Cabinet(front=0.35, centre_y=0.5)

    def __init__(self) -> None:
        self.door = Door(self.cabinet, handle_z=0.40)      # before the sphere model, which holds the panel
        super().__init__(BOUNDS)
        self.constraint_dim = 5
        self.tolerance = 0.01     # m: ~1 cm at the fingers, what a parallel gripper on a 24 mm bar absorbs
        self.resolution = 0.02
        self.goal_radius = 0.02
        self.compiled = CompiledRows(DOOR_HANDLE, self.kin, 5, self.bounds, door_params(self.door))   # F, ∂F/∂q, project
        centre, rot, half = self.door.panel(0.0)
        self.panel_body = self.scene.add_box("door", half, centre, rgba=(0.55, 0.4, 0.3, 1))
        # the handle bar is drawn, not collided: the gripper holds it
        self.handle_body = self.scene.add_visual(
            pb.GEOM_CYLINDER, {"radius": self.door.bar_radius, "length": 2 * self.door.bar_half_length,
                              "rgbaColor": [0.85, 0.85, 0.9, 1]}, self.door.handle_pose(0.0)[:3, 3])
        self._arc: np.ndarray | None = None

    # ---------------------------------------------------------------- door angle
    def door_angle(self, p: np.ndarray) -> np.ndarray:
        """θ implied by TCP positions ``[N, 3]`` (unclamped, wrapped to [−π, π))."""
        d = p[:, :2] - self.door.hinge
        return np.remainder(np.arctan2(d[:, 1], d[:, 0]) - self.door.phi0 + np.pi, 2 * np.pi) - np.pi

    def panel_angle(self, q: np.ndarray) -> np.ndarray:
        """Where the held door is at configurations ``[N, 6]``: θ(q) clamped to [0, θ_max]."""
        return np.clip(self.door_angle(self.tcp(q)[:, :3, 3]), 0.0, self.door.theta_max)

    def _place_door(self, theta: float) -> None:
        quat = (0.0, 0.0, np.sin(theta / 2), np.cos(theta / 2))   # Rz(θ)
        self.scene.move(self.panel_body, self.door.panel(theta)[0], quat)
        self.scene.move(self.handle_body, self.door.handle_pose(theta)[:3, 3], quat)

    def _pose_obstacles(self, q: np.ndarray) -> None:
        self._place_door(float(self.panel_angle(q[None])[0]))

    def _hinged(self) -> list:
        centre, _, half = self.door.panel(0.0)
        local = np.array([self.door.thickness / 2, centre[1] - self.door.hinge[1]])
        return [(self.door.hinge, self.door.phi0, self.door.theta_max, local, centre[2], half, "tcp")]

    def collision_free_exact(self, q: np.ndarray) -> np.ndarray:
        q = as_batch(q, self.dim)
        out = np.empty(len(q), dtype=bool)
        for i, (x, theta) in enumerate(zip(q, self.panel_angle(q))):   # one batched FK for all door angles
            self._place_door(float(theta))
            out[i] = not self.scene.colliding(x)
        return out

    def _extra_clearance(self, q, rot, pos, verts):
        panels = [self.door.panel(t) for t in self.panel_angle(q.detach().numpy())]
        centre = torch.tensor(np.array([c for c, _, _ in panels]))
        box_rot = torch.tensor(np.array([r for _, r, _ in panels]))
        return self.geometry.posed_box_clearance(rot, pos, verts, centre, box_rot, torch.tensor(panels[0][2]))

    # ------------------------------------------------------------------ manifold
    def _nearest_theta(self, t: np.ndarray) -> np.ndarray:
        """θ* ∈ [0, θ_max] minimising the pose distance (grid, then golden section)."""
        def cost(theta):
            h = self._handle_frames(theta)
            pos = np.linalg.norm(t[:, None, :3, 3] - h[..., :3, 3], axis=-1) if theta.ndim == 2 else \
                np.linalg.norm(t[:, :3, 3] - h[..., :3, 3], axis=-1)
            rel = np.swapaxes(h[..., :3, :3], -1, -2) @ (t[:, None, :3, :3] if theta.ndim == 2 else t[:, :3, :3])
            return pos ** 2 + (LEVER * rotation_angle(rel)) ** 2
        grid = np.linspace(0.0, self.door.theta_max, 33)
        best = grid[np.argmin(cost(np.broadcast_to(grid, (len(t), len(grid)))), axis=1)]
        step = grid[1] - grid[0]
        lo, hi = np.clip(best - step, 0, self.door.theta_max), np.clip(best + step, 0, self.door.theta_max)
        g = (np.sqrt(5) - 1) / 2
        for _ in range(40):
            a, b = hi - g * (hi - lo), lo + g * (hi - lo)
            left = cost(a) < cost(b)
            hi, lo = np.where(left, b, hi), np.where(left, lo, a)
        return (lo + hi) / 2

    def _handle_frames(self, theta: np.ndarray) -> np.ndarray:
        """Handle frames ``[..., 4, 4]`` at door angles ``theta [...]`` (vectorised handle_pose)."""
        rz = rot_z_batch(theta)
        h = np.zeros(theta.shape + (4, 4))
        h[..., :3, :3] = rz @ self.door.R0
        h[..., :2, 3] = self.door.hinge + rz[..., :2, :2] @ self.door.handle_offset
        h[..., 2, 3], h[..., 3, 3] = self.door.handle_z, 1.0
        return h

    def manifold_distance_numpy(self, q: np.ndarray) -> np.ndarray:
        t = self.tcp(q)
        h = self._handle_frames(self._nearest_theta(t))
        pos = np.linalg.norm(t[:, :3, 3] - h[:, :3, 3], axis=1)
        ang = rotation_angle(np.swapaxes(h[:, :3, :3], 1, 2) @ t[:, :3, :3])
        return np.sqrt(pos ** 2 + (LEVER * ang) ** 2)

    def manifold_distance_torch(self, q: torch.Tensor) -> torch.Tensor:
        """Differentiable in ``q`` at the (detached) nearest θ*: by the envelope theorem this is
        the gradient of the min over θ."""
        t = self.tcp_torch(q)
        h = torch.tensor(self._handle_frames(self._nearest_theta(t.detach().numpy())))
        rel = h[:, :3, :3].transpose(1, 2) @ t[:, :3, :3]
        vee = torch.stack([rel[:, 2, 1] - rel[:, 1, 2], rel[:, 0, 2] - rel[:, 2, 0], rel[:, 1, 0] - rel[:, 0, 1]], 1)
        ang = torch.atan2(torch.sqrt((vee ** 2).sum(1) + 1e-30) / 2, (rel.diagonal(dim1=1, dim2=2).sum(1) - 1) / 2)
        pos2 = ((t[:, :3, 3] - h[:, :3, 3]) ** 2).sum(1)
        return torch.sqrt(pos2 + (LEVER * ang) ** 2 + 1e-30).to(q.dtype)

    def _rows(self, qb: np.ndarray, with_jacobian: bool):
        if len(qb) == 1:
            return self._rows_one(qb, with_jacobian)
        t, jac = self.kin.tcp_and_jacobian(qb) if with_jacobian else (self.kin.forward(qb)[2], None)
        p, rot = t[:, :3, 3], t[:, :3, :3]
        d = p[:, :2] - self.door.hinge
        rho = np.linalg.norm(d, axis=1)
        theta = self.door_angle(p)
        h_rot = rot_z_batch(theta) @ self.door.R0
        e = rb.rotation_log(np.swapaxes(h_rot, 1, 2) @ rot)
        f = np.concatenate([(rho - self.door.radius)[:, None], (p[:, 2] - self.door.handle_z)[:, None], e], axis=1)
        if not with_jacobian:
            return f
        jv, jw = jac[:, :3], jac[:, 3:]
        d_rho = np.einsum("nk,nkj->nj", d / rho[:, None], jv[:, :2])
        perp = np.stack([-d[:, 1], d[:, 0]], axis=1) / rho[:, None] ** 2
        d_theta = np.einsum("nk,nkj->nj", perp, jv[:, :2])
        omega_b = np.swapaxes(rot, 1, 2) @ (jw - np.array([0.0, 0.0, 1.0])[None, :, None] * d_theta[:, None, :])
        d_e = _right_jacobian_inv(e) @ omega_b
        return f, np.concatenate([d_rho[:, None], jv[:, 2:3], d_e], axis=1)

    def _rows_one(self, qb: np.ndarray, with_jacobian: bool):
        """:meth:`_rows` for one state (OMPL's per-state calls) with scalar arithmetic."""
        if with_jacobian:
            t, jac = self.kin.tcp_and_jacobian(qb)
            t, jac = t[0], jac[0]
        else:
            t = self.kin.forward(qb)[2][0]
        p, rot = t[:3, 3], t[:3, :3]
        dx, dy = p[0] - self.door.hinge[0], p[1] - self.door.hinge[1]
        rho = math.hypot(dx, dy)
        theta = math.remainder(math.atan2(dy, dx) - self.door.phi0, 2 * math.pi)
        c, s = math.cos(theta), math.sin(theta)
        h_rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ self.door.R0
        e = rb.rotation_log((h_rot.T @ rot)[None])[0]
        f = np.array([[rho - self.door.radius, p[2] - self.door.handle_z, e[0], e[1], e[2]]])
        if not with_jacobian:
            return f
        jv, jw = jac[:3], jac[3:].copy()
        d_theta = (dx * jv[1] - dy * jv[0]) / (rho * rho)
        jw[2] -= d_theta
        d_e = _right_jacobian_inv(e[None])[0] @ (rot.T @ jw)
        return f, np.vstack([(dx * jv[0] + dy * jv[1]) / rho, jv[2], d_e])[None]

    def _true_root(self, q: np.ndarray) -> bool:
        theta = self.door_angle(self.tcp(q[None])[:, :3, 3])[0]
        return bool(0.0 <= theta <= self.door.theta_max)

    # ------------------------------------------------------------------ sampling
    @property
    def arc(self) -> np.ndarray:
        """The kept IK branch: configurations at ``ARC_STEPS + 1`` door angles over [0, θ_max],
        by continuation from :data:`BRANCH_SEED` (deterministic)."""
        if self._arc is None:
            thetas = np.linspace(0.0, self.door.theta_max, ARC_STEPS + 1)
            q, ok = rb.solve_ik(self.kin, self.door.handle_pose(0.0), BRANCH_SEED, self.bounds)
            out = []
            for th in thetas:
                q, ok = rb.solve_ik(self.kin, self.door.handle_pose(th), q, self.bounds)
                if not ok:
                    raise RuntimeError(f"door-v1: the IK branch is lost at θ = {th:.3f}")
                out.append(q)
            self._arc = np.array(out)
        return self._arc

    def at_angle(self, theta: float) -> np.ndarray:
        """The kept branch's configuration at door angle ``theta`` (IK from the nearest arc point)."""
        arc = self.arc
        i = int(round(theta / self.door.theta_max * ARC_STEPS))
        q, ok = rb.solve_ik(self.kin, self.door.handle_pose(theta), arc[min(max(i, 0), ARC_STEPS)], self.bounds)
        if not ok:
            raise RuntimeError(f"door-v1: IK failed at θ = {theta:.3f}")
        return q

    def reference_path(self, query) -> np.ndarray:
        """The kept branch from the query's start angle to its goal angle (0.01 rad steps):
        shows that the query is solvable (benchmarks/ur5e_reference_paths.py); not a planner."""
        a, b = (float(self.door_angle(self.tcp(x[None])[:, :3, 3])[0]) for x in (query.start, query.goal))
        thetas = np.linspace(a, b, max(2, int(np.ceil(abs(b - a) / 0.01)) + 1))
        return np.array([query.start] + [self.at_angle(t) for t in thetas[1:-1]] + [query.goal])

    def sample_on_manifold(self, n: int, rng: np.random.Generator) -> np.ndarray:
        out: list[np.ndarray] = []
        while len(out) < n:
            q = self.at_angle(rng.uniform(0.0, self.door.theta_max))
            if self.is_valid(q[None])[0]:
                out.append(q)
        return np.array(out)

    def _pairs(self, rng, n, prefix):
        records = []
        while len(records) < n:
            a, b = rng.uniform(0.0, 0.5), rng.uniform(1.2, self.door.theta_max)
            qa, qb = self.at_angle(a), self.at_angle(b)
            if self.is_valid(np.stack([qa, qb])).all():
                records.append(query_record(f"{prefix}-{len(records)}", portable(qa), portable(qb),
                                            start_theta=round(a, 6), goal_theta=round(b, 6)))
        return records

    #: Hard queries: 25 (the door has a single, short family of queries).
    hard_count = 25

    def hard_candidates(self, rng: np.random.Generator):
        """Door-angle pairs in either order (:func:`~cmpbench.scenarios.hard_splits.door_candidates`)."""
        return door_candidates(self, rng)

    def is_hard_query(self, start: np.ndarray, goal: np.ndarray) -> bool:
        """*Chord far off the manifold* (the projected chord never fails on the door)."""
        return door_far_chord(self, start, goal)

    def generate_queries(self) -> dict:
        """30 test pairs from closed or partly open (θ ∈ [0, 0.5]) to open (θ ∈ [1.2, π/2]),
        all on the kept branch, whose continuation over [0, θ_max] is collision-free (tested)."""
        rng = np.random.default_rng(QUERY_SEED)
        return {"scenario": self.id, "seed": QUERY_SEED, "generator": "scenarios.ur5e:DoorScenario.generate_queries",
                "splits": {"test": self._pairs(rng, 30, "test"), "train": self._pairs(rng, 100, "train"),
                           "warmup": self._pairs(rng, 5, "warmup"), "hard": hard_queries(self, QUERY_SEED)}}


def rotation_angle(rel: np.ndarray) -> np.ndarray:
    """Angle of rotations ``[..., 3, 3]``, accurate near 0 (atan2 form, unlike arccos)."""
    vee = np.stack([rel[..., 2, 1] - rel[..., 1, 2], rel[..., 0, 2] - rel[..., 2, 0], rel[..., 1, 0] - rel[..., 0, 1]], -1)
    return np.arctan2(np.linalg.norm(vee, axis=-1) / 2, (np.trace(rel, axis1=-2, axis2=-1) - 1) / 2)


def rot_z_batch(theta: np.ndarray) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    out = np.zeros(np.shape(theta) + (3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1], out[..., 2, 2] = c, -s, s, c, 1.0
    return out
