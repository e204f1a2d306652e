"""A *relative pose* constraint: two tip frames of a kinematic tree keep a fixed pose relative to
each other (two arms holding one rigid object: a closed kinematic chain).

With tip frames ``T_a = (R_a, p_a)``, ``T_b = (R_b, p_b)`` and the held relative pose
``T_rel = (R_rel, p_rel)`` (``T_b`` should be ``T_a · T_rel``) the six rows are

    F(q) = ( p_b − p_a − R_a p_rel,  log(R_relᵀ R_aᵀ R_b) )     (m, rad)

the position error in the world frame and the rotation error as a rotation vector (a 6-D
manifold in the joint space of both arms; every root of ``F`` is a true one). For joint ``i``
with world axis ``ω_i`` and origin ``o_i``, the position rows' column is
``[moves b] ω_i × (p_b − o_i) − [moves a] ω_i × (p_a + R_a p_rel − o_i)`` and the rotation
rows' is ``J_r⁻¹(e) R_bᵀ ω_i ([moves b] − [moves a])`` (``E = R_relᵀ R_aᵀ R_b`` turns at the
body rate ``± R_bᵀ ω_i``; :func:`cmpbench.scenarios.arm.so3.right_jacobian_inv`).

``d_M`` is the pose-metric size of the error, ``√(‖Δp‖² + ℓ² ∠(E)²)`` (``ℓ``: the lever that
turns a rotation error into a displacement at the fingers), which is ``‖(F₀:₃, ℓ F₃:₆)‖``:
the residual itself certifies. **Motion bound.** Along a piece on which tip ``t`` moves at most
``m_t`` and turns at most ``ω_t``, ``p_a + R_a p_rel`` moves at most ``m_a + ‖p_rel‖ ω_a`` and
``p_b`` at most ``m_b``; the angle of ``E`` is a bi-invariant distance on SO(3), so it changes by
at most ``ω_a + ω_b``. ``d_M`` is a norm of (position error, ℓ · angle), hence changes by at most
``√((m_a + m_b + ‖p_rel‖ ω_a)² + ℓ² (ω_a + ω_b)²)``, linear in the joint steps as the certifier
needs (Schwarzer, Saha & Latombe's bounds summed over both arms: each tip's bound sums only the
joints on its own path to the root).
"""
from __future__ import annotations

import math

import numba
import numpy as np
import torch

from cmpbench.scenarios.arm import so3
from cmpbench.scenarios.arm.kinematics import frames, moves
from cmpbench.scenarios.arm.task import RELATIVE_POSE, TaskConstraint


@numba.njit(cache=True)
def _rows(params, chain, q, f, jac, with_jacobian):
    """``F`` into ``f [6]`` and, if ``with_jacobian``, ``∂F/∂q`` into ``jac [6, J]``; every root
    is a true one. ``params``: ``[p_rel (3), R_rel (9, row-major)]``."""
    n_j = q.shape[0]
    origins, axes, tips = np.empty((n_j, 3)), np.empty((n_j, 3)), np.empty((chain.shape[0] - n_j, 4, 4))
    frames(q, chain, origins, axes, tips)
    ta, tb = tips[0], tips[1]
    ra, rb = np.ascontiguousarray(ta[:3, :3]), np.ascontiguousarray(tb[:3, :3])
    r_rel = params[3:12].reshape(3, 3)
    target = np.empty(3)                       # where tip b should be: p_a + R_a p_rel
    for k in range(3):
        target[k] = ta[k, 3] + ra[k, 0] * params[0] + ra[k, 1] * params[1] + ra[k, 2] * params[2]
        f[k] = tb[k, 3] - target[k]
    e = np.empty(3)
    so3.log((ra @ r_rel).T @ rb, e)
    f[3], f[4], f[5] = e[0], e[1], e[2]
    if with_jacobian:
        in_a, in_b = moves(chain, n_j, 0), moves(chain, n_j, 1)
        jw = np.zeros((3, n_j))
        pb = np.empty(3)
        for k in range(3):
            pb[k] = tb[k, 3]
        for i in range(n_j):
            w, o = axes[i], origins[i]
            for k in range(3):
                jac[k, i] = 0.0
            for side in (1.0, -1.0):
                if (in_b[i] if side > 0.0 else in_a[i]):
                    point = pb if side > 0.0 else target
                    rx, ry, rz = point[0] - o[0], point[1] - o[1], point[2] - o[2]
                    jac[0, i] += side * (w[1] * rz - w[2] * ry)
                    jac[1, i] += side * (w[2] * rx - w[0] * rz)
                    jac[2, i] += side * (w[0] * ry - w[1] * rx)
                    for k in range(3):
                        jw[k, i] += side * w[k]
        jac[3:6, :] = so3.right_jacobian_inv(e) @ (rb.T @ jw)
    return True


@numba.njit(cache=True)
def _distance(params, tips):
    """``d_M = √(‖Δp‖² + ℓ² ∠(E)²)`` from the tip frames ``[2, 4, 4]``: the position error
    ``p_b − p_a − R_a p_rel`` and the angle of ``E = (R_a R_rel)ᵀ R_b``."""
    ta, tb = tips[0], tips[1]
    ra = np.ascontiguousarray(ta[:3, :3])
    dp2 = 0.0
    for k in range(3):
        d = tb[k, 3] - ta[k, 3] - (ra[k, 0] * params[0] + ra[k, 1] * params[1] + ra[k, 2] * params[2])
        dp2 += d * d
    rel = (ra @ params[3:12].reshape(3, 3)).T @ np.ascontiguousarray(tb[:3, :3])
    return math.sqrt(dp2 + (params[12] * so3.angle_of(rel)) ** 2)


class RelativePose(TaskConstraint):
    """Tip ``tip_b`` held at ``T_rel`` (``[4, 4]``) in tip ``tip_a``'s frame (6 rows); ``lever``
    (m) weights the rotation error in ``d_M``."""

    rows = 6
    kind = RELATIVE_POSE

    def __init__(self, tip_a: str, tip_b: str, relative: np.ndarray, lever: float) -> None:
        self.tips = (tip_a, tip_b)
        self.relative = np.asarray(relative, dtype=np.float64)
        self.lever = float(lever)
        self.params = np.concatenate([self.relative[:3, 3], self.relative[:3, :3].reshape(9), [self.lever]])
        #: ‖p_rel‖: how far tip b's target point sits from tip a (the lever of tip a's turn)
        self.reach = float(np.linalg.norm(self.relative[:3, 3]))
        # hypot(move_a + move_b + ‖p_rel‖ turn_a, ℓ (turn_a + turn_b))
        self.motion_coefficients = np.array([[1.0, 1.0, self.reach, 0.0], [0.0, 0.0, self.lever, self.lever]])

    def distance_torch(self, tips: torch.Tensor) -> torch.Tensor:
        ta, tb = tips[:, 0], tips[:, 1]
        rel_t = torch.as_tensor(self.relative, dtype=tips.dtype)
        dp = tb[:, :3, 3] - ta[:, :3, 3] - ta[:, :3, :3] @ rel_t[:3, 3]
        rel = (ta[:, :3, :3] @ rel_t[:3, :3]).transpose(1, 2) @ tb[:, :3, :3]
        vee = torch.stack([rel[:, 2, 1] - rel[:, 1, 2], rel[:, 0, 2] - rel[:, 2, 0], rel[:, 1, 0] - rel[:, 0, 1]], 1)
        ang = torch.atan2(torch.sqrt((vee ** 2).sum(1) + 1e-30) / 2, (rel.diagonal(dim1=1, dim2=2).sum(1) - 1) / 2)
        return torch.sqrt((dp ** 2).sum(1) + (self.lever * ang) ** 2 + 1e-30)
