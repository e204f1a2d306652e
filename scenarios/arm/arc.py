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
from cmpbench.scenarios.arm.task import POSE_ON_ARC, TaskConstraint

_TWO_PI = 2.0 * math.pi


@numba.njit(cache=True)
def _rows(params, chain, q, f, jac, with_jacobian):
    """``F`` into ``f [5]`` and, if ``with_jacobian``, ``∂F/∂q`` into ``jac [5, J]``; returns
    whether a root here is a true one (``θ(q)`` within ``[0, θ_max]``). ``params``:
    ``[hinge_x, hinge_y, φ₀, radius, z, θ_max, R₀ (9, row-major), offset (2), ℓ]``."""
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


@numba.njit(cache=True, inline="always")
def _rel(params, t, c, s, i, j):
    """Entry ``(i, j)`` of ``H(θ)``'s rotation transposed times the tip's, ``R0ᵀ Rz(θ)ᵀ R``, for
    ``c, s = cos θ, sin θ``: written out, since the nearest-angle search evaluates it ~10² times
    per state and small arrays made there cost more than the arithmetic."""
    u0 = c * t[0, j] + s * t[1, j]                          # (Rz(θ)ᵀ R)[0, j]
    u1 = c * t[1, j] - s * t[0, j]
    return params[6 + i] * u0 + params[9 + i] * u1 + params[12 + i] * t[2, j]


@numba.njit(cache=True)
def _pose_error(params, t, theta):
    """Position error (m) and rotation angle (rad) between the tip frame ``t`` and ``H(θ)``
    (the angle as :func:`so3.angle_of` gives it, from the entries of :func:`_rel`)."""
    c, s = math.cos(theta), math.sin(theta)
    hx = params[0] + (c * params[15] - s * params[16])
    hy = params[1] + (s * params[15] + c * params[16])
    dx, dy, dz = t[0, 3] - hx, t[1, 3] - hy, t[2, 3] - params[4]
    vx = _rel(params, t, c, s, 2, 1) - _rel(params, t, c, s, 1, 2)
    vy = _rel(params, t, c, s, 0, 2) - _rel(params, t, c, s, 2, 0)
    vz = _rel(params, t, c, s, 1, 0) - _rel(params, t, c, s, 0, 1)
    trace = _rel(params, t, c, s, 0, 0) + _rel(params, t, c, s, 1, 1) + _rel(params, t, c, s, 2, 2)
    return (math.sqrt(dx * dx + dy * dy + dz * dz),
            math.atan2(math.sqrt(vx * vx + vy * vy + vz * vz) / 2, (trace - 1) / 2))


@numba.njit(cache=True)
def _cost(params, t, theta):
    pos, ang = _pose_error(params, t, theta)
    return pos ** 2 + (params[17] * ang) ** 2


@numba.njit(cache=True)
def _nearest_angle(params, t):
    """θ* ∈ [0, θ_max] minimising the pose distance to the tip frame ``t`` (a grid of 33, then 40
    golden-section steps)."""
    theta_max = params[5]
    step = theta_max / 32
    best, best_cost = 0.0, np.inf
    for i in range(33):
        theta = i * step if i < 32 else theta_max
        cost = _cost(params, t, theta)
        if cost < best_cost:
            best, best_cost = theta, cost
    lo, hi = min(max(best - step, 0.0), theta_max), min(max(best + step, 0.0), theta_max)
    g = (math.sqrt(5) - 1) / 2
    for _ in range(40):
        a, b = hi - g * (hi - lo), lo + g * (hi - lo)
        if _cost(params, t, a) < _cost(params, t, b):
            hi = b
        else:
            lo = a
    return (lo + hi) / 2


@numba.njit(cache=True)
def _nearest_angles(params, t):
    """:func:`_nearest_angle` of each tip frame of ``t [N, 4, 4]``."""
    out = np.empty(t.shape[0])
    for i in range(t.shape[0]):
        out[i] = _nearest_angle(params, t[i])
    return out


@numba.njit(cache=True)
def _exact_distance(params, tips):
    """``d_M`` from the tip frames ``[T, 4, 4]``: the pose distance to the nearest frame on the arc."""
    pos, ang = _pose_error(params, tips[0], _nearest_angle(params, tips[0]))
    return math.sqrt(pos ** 2 + (params[17] * ang) ** 2)


@numba.njit(cache=True)
def _distance(params, tips, f, tol):
    """The certified ``d_M`` at one state (``f``: its ``F``): the closed-form bound of the module
    docstring where it proves ``tol``, the exact minimisation elsewhere."""
    t = tips[0]
    bound = math.sqrt(f[0] ** 2 + f[1] ** 2 + (params[17] * math.sqrt(f[2] ** 2 + f[3] ** 2 + f[4] ** 2)) ** 2)
    theta = (math.atan2(t[1, 3] - params[1], t[0, 3] - params[0]) - params[2] + math.pi) % _TWO_PI - math.pi
    if 0.0 <= theta <= params[5] and bound <= tol:
        return bound
    return _exact_distance(params, tips)


class PoseOnArc(TaskConstraint):
    """Tip ``tip`` at ``H(θ)``, ``θ ∈ [0, theta_max]``: ``hinge`` (x, y) of the vertical axis,
    ``offset`` (x, y) of the frame from it at ``θ = 0``, its height ``z`` and rotation ``R0``;
    ``lever`` (m) weights the rotation error in ``d_M``."""

    rows = 5
    kind = POSE_ON_ARC

    def __init__(self, tip: str, hinge, offset, z: float, R0, theta_max: float, lever: float) -> None:
        self.tips = (tip,)
        self.hinge, self.offset = np.asarray(hinge, float), np.asarray(offset, float)
        self.z, self.R0, self.theta_max, self.lever = float(z), np.asarray(R0, float), float(theta_max), float(lever)
        self.radius = float(np.linalg.norm(self.offset))
        self.phi0 = float(np.arctan2(self.offset[1], self.offset[0]))
        self.params = np.concatenate([self.hinge, [self.phi0, self.radius, self.z, self.theta_max], self.R0.reshape(9),
                                      self.offset, [self.lever]])
        self.motion_coefficients = np.array([[1.0, 0.0], [0.0, self.lever]])     # hypot(move, ℓ · turn)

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
        """θ* ∈ [0, θ_max] minimising the pose distance to tip frames ``t [N, 4, 4]`` (compiled)."""
        return _nearest_angles(self.params, np.ascontiguousarray(t, dtype=np.float64))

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

