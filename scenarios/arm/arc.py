"""A *pose on an arc* constraint: a tip frame must equal a frame ``H(θ)`` swung about a vertical
axis (a door handle about its hinge) at some ``θ ∈ [0, θ_max]``.

``H(θ)`` has origin ``hinge + Rz(θ)·offset`` at height ``z`` and rotation ``Rz(θ)·R₀``. With
``d = p_xy − hinge`` and ``θ(q) = atan2(d) − φ₀`` (``φ₀`` the polar angle of ``offset``) the five
rows are

    F(q) = ( ‖d‖ − ‖offset‖,  p_z − z,  log(H(θ(q))ᵀ R_tip(q)) )     (m, m, rad)

(radius, height, and the rotation error at the angle the tip's position implies: a 1-D
manifold). ``d_M`` is the distance to the nearest frame on the arc in the pose metric
``√(‖Δp‖² + ℓ²∠(ΔR)²)`` (``ℓ``: the lever that turns a rotation into a displacement at the
fingers), ``min_θ`` by a grid and golden section. It is a distance to a set, hence 1-Lipschitz in
that metric, so along a piece on which the tip moves ``≤ m`` and turns ``≤ ω`` it changes by at
most ``√(m² + ℓ²ω²)``. Where ``θ(q) ∈ [0, θ_max]``, ``H(θ(q))`` is one of the frames the minimum
runs over and its distance is ``√(F₀² + F₁² + ℓ²‖F₂:₅‖²)`` in closed form (tip and frame lie at
the same angle about the axis; ``‖log‖`` is the rotation angle): an upper bound of ``d_M``.
"""
from __future__ import annotations

import math

import numba
import numpy as np
import torch

from cmpbench.scenarios.arm import so3
from cmpbench.scenarios.arm.kinematics import frames, moves
from cmpbench.scenarios.arm.task import TaskConstraint, newton_step

_TWO_PI = 2.0 * math.pi


@numba.njit(cache=True)
def _rows(params, chain, q, f, jac, with_jacobian):
    """``F`` into ``f [5]`` and, if ``with_jacobian``, ``∂F/∂q`` into ``jac [5, J]``; returns
    whether a root here is a true one (``θ(q)`` within ``[0, θ_max]``). ``params``:
    ``[hinge_x, hinge_y, φ₀, radius, z, θ_max, R₀ (9, row-major)]``."""
    n_j = q.shape[0]
    origins, axes, tips = np.empty((n_j, 3)), np.empty((n_j, 3)), np.empty((chain.shape[0] - n_j, 4, 4))
    frames(q, chain, origins, axes, tips)
    t = tips[0]
    dx, dy = t[0, 3] - params[0], t[1, 3] - params[1]
    rho = math.hypot(dx, dy)
    theta = math.atan2(dy, dx) - params[2]
    theta -= _TWO_PI * np.rint(theta / _TWO_PI)           # math.remainder(θ, 2π)
    c, s = math.cos(theta), math.sin(theta)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    h_rot = rz @ params[6:15].reshape(3, 3)
    rot = np.ascontiguousarray(t[:3, :3])
    e = np.empty(3)
    so3.log(h_rot.T @ rot, e)
    f[0], f[1] = rho - params[3], t[2, 3] - params[4]
    f[2], f[3], f[4] = e[0], e[1], e[2]
    if with_jacobian:
        moved = moves(chain, n_j, 0)
        jv, jw = np.zeros((3, n_j)), np.zeros((3, n_j))
        for i in range(n_j):
            if not moved[i]:
                continue
            w, o = axes[i], origins[i]
            rx, ry, rz_ = t[0, 3] - o[0], t[1, 3] - o[1], t[2, 3] - o[2]
            jv[0, i] = w[1] * rz_ - w[2] * ry
            jv[1, i] = w[2] * rx - w[0] * rz_
            jv[2, i] = w[0] * ry - w[1] * rx
            jw[0, i], jw[1, i], jw[2, i] = w[0], w[1], w[2]
        for i in range(n_j):
            jac[0, i] = (dx * jv[0, i] + dy * jv[1, i]) / rho
            jac[1, i] = jv[2, i]
            jw[2, i] -= (dx * jv[1, i] - dy * jv[0, i]) / (rho * rho)
        jac[2:5, :] = so3.right_jacobian_inv(e) @ (rot.T @ jw)
    x = math.atan2(dy, dx) - params[2] + math.pi           # θ wrapped to [−π, π)
    wrapped = x - _TWO_PI * math.floor(x / _TWO_PI) - math.pi
    return 0.0 <= wrapped <= params[5]


@numba.njit(cache=True)
def _one(params, chain, q, k, with_jacobian):
    f, jac = np.empty(k), np.zeros((k, q.shape[0]))
    _rows(params, chain, q, f, jac, with_jacobian)
    return f, jac


@numba.njit(cache=True)
def _batch(params, chain, qs, k, with_jacobian):
    n = qs.shape[0]
    f, jac = np.empty((n, k)), np.zeros((n, k, qs.shape[1]))
    for i in range(n):
        _rows(params, chain, qs[i], f[i], jac[i], with_jacobian)
    return f, jac


@numba.njit(cache=True)
def _project(params, chain, q0, lo, hi, k, tol, max_iter):
    q = np.minimum(np.maximum(q0.copy(), lo), hi)
    f, jac = np.empty(k), np.empty((k, q.shape[0]))
    for _ in range(max_iter):
        true_root = _rows(params, chain, q, f, jac, True)
        if f @ f < tol * tol:
            return q, true_root
        newton_step(q, f, jac, lo, hi)
    true_root = _rows(params, chain, q, f, jac, False)
    return q, (f @ f < tol * tol) and true_root


class PoseOnArc(TaskConstraint):
    """Tip ``tip`` at ``H(θ)``, ``θ ∈ [0, theta_max]``: ``hinge`` (x, y) of the vertical axis,
    ``offset`` (x, y) of the frame from it at ``θ = 0``, its height ``z`` and rotation ``R0``;
    ``lever`` (m) weights the rotation error in ``d_M``."""

    rows = 5
    _one, _batch, _project = staticmethod(_one), staticmethod(_batch), staticmethod(_project)

    def __init__(self, tip: str, hinge, offset, z: float, R0, theta_max: float, lever: float) -> None:
        self.tips = (tip,)
        self.hinge, self.offset = np.asarray(hinge, float), np.asarray(offset, float)
        self.z, self.R0, self.theta_max, self.lever = float(z), np.asarray(R0, float), float(theta_max), float(lever)
        self.radius = float(np.linalg.norm(self.offset))
        self.phi0 = float(np.arctan2(self.offset[1], self.offset[0]))
        self.params = np.concatenate([self.hinge, [self.phi0, self.radius, self.z, self.theta_max], self.R0.reshape(9)])

    def angle(self, p: np.ndarray) -> np.ndarray:
        """θ implied by tip positions ``[N, 3]`` (unclamped, wrapped to [−π, π))."""
        d = p[:, :2] - self.hinge
        return np.remainder(np.arctan2(d[:, 1], d[:, 0]) - self.phi0 + np.pi, 2 * np.pi) - np.pi

    def frames(self, theta: np.ndarray) -> np.ndarray:
        """``H(θ)`` ``[..., 4, 4]`` at angles ``theta [...]``."""
        rz = so3.rot_z(theta)
        h = np.zeros(np.shape(theta) + (4, 4))
        h[..., :3, :3] = rz @ self.R0
        h[..., :2, 3] = self.hinge + rz[..., :2, :2] @ self.offset
        h[..., 2, 3], h[..., 3, 3] = self.z, 1.0
        return h

    def nearest_angle(self, t: np.ndarray) -> np.ndarray:
        """θ* ∈ [0, θ_max] minimising the pose distance to tip frames ``t [N, 4, 4]``."""
        def cost(theta):
            h = self.frames(theta)
            pos = np.linalg.norm(t[:, None, :3, 3] - h[..., :3, 3], axis=-1) if theta.ndim == 2 else \
                np.linalg.norm(t[:, :3, 3] - h[..., :3, 3], axis=-1)
            rel = np.swapaxes(h[..., :3, :3], -1, -2) @ (t[:, None, :3, :3] if theta.ndim == 2 else t[:, :3, :3])
            return pos ** 2 + (self.lever * so3.angle(rel)) ** 2
        grid = np.linspace(0.0, self.theta_max, 33)
        best = grid[np.argmin(cost(np.broadcast_to(grid, (len(t), len(grid)))), axis=1)]
        step = grid[1] - grid[0]
        lo, hi = np.clip(best - step, 0, self.theta_max), np.clip(best + step, 0, self.theta_max)
        g = (np.sqrt(5) - 1) / 2
        for _ in range(40):
            a, b = hi - g * (hi - lo), lo + g * (hi - lo)
            left = cost(a) < cost(b)
            hi, lo = np.where(left, b, hi), np.where(left, lo, a)
        return (lo + hi) / 2

    def distance(self, tips: np.ndarray) -> np.ndarray:
        t = tips[:, 0]
        h = self.frames(self.nearest_angle(t))
        pos = np.linalg.norm(t[:, :3, 3] - h[:, :3, 3], axis=1)
        ang = so3.angle(np.swapaxes(h[:, :3, :3], 1, 2) @ t[:, :3, :3])
        return np.sqrt(pos ** 2 + (self.lever * ang) ** 2)

    def distance_torch(self, tips: torch.Tensor) -> torch.Tensor:
        """Differentiable at the (detached) nearest θ*: by the envelope theorem this is the
        gradient of the minimum over θ."""
        t = tips[:, 0]
        h = torch.tensor(self.frames(self.nearest_angle(t.detach().numpy())))
        rel = h[:, :3, :3].transpose(1, 2) @ t[:, :3, :3]
        vee = torch.stack([rel[:, 2, 1] - rel[:, 1, 2], rel[:, 0, 2] - rel[:, 2, 0], rel[:, 1, 0] - rel[:, 0, 1]], 1)
        ang = torch.atan2(torch.sqrt((vee ** 2).sum(1) + 1e-30) / 2, (rel.diagonal(dim1=1, dim2=2).sum(1) - 1) / 2)
        pos2 = ((t[:, :3, 3] - h[:, :3, 3]) ** 2).sum(1)
        return torch.sqrt(pos2 + (self.lever * ang) ** 2 + 1e-30)

    def certified_distance(self, tips: np.ndarray, f: np.ndarray, tolerance: float) -> np.ndarray:
        """The closed-form bound of the module docstring where it proves ``tolerance``, the exact
        minimisation elsewhere."""
        bound = np.sqrt(f[:, 0] ** 2 + f[:, 1] ** 2 + (self.lever * np.linalg.norm(f[:, 2:], axis=1)) ** 2)
        theta = self.angle(tips[:, 0, :3, 3])
        exact = ~((theta >= 0) & (theta <= self.theta_max) & (bound <= tolerance))
        if exact.any():
            bound[exact] = self.distance(tips[exact])
        return bound

    def motion_bound(self, turn: np.ndarray, move: np.ndarray) -> np.ndarray:
        return np.hypot(move[:, 0], self.lever * turn[:, 0])
