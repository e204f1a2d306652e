"""An *upright axis* constraint: a direction ``u`` fixed in a tip frame (a held cup's axis) stays
world-vertical, yaw about the vertical free.

``a(q) = R_tip(q) u``; the rows are its horizontal components ``F = (a_x, a_y)`` and
``∂a/∂q_i = ω_i × a`` for the axes ``ω_i`` of the joints that move the tip. ``d_M`` is the tilt
``atan2(‖a_xy‖, a_z)`` in rad, so the upside-down roots of ``F`` (``a_z < 0``) lie at ``d_M = π``
and are not true roots. The tilt is the angle between ``a`` and the vertical, so it changes by
at most the angle the tip turns: 1-Lipschitz in that angle.
"""
from __future__ import annotations

import math

import numba
import numpy as np
import torch

from cmpbench.scenarios.arm.kinematics import frames, moves
from cmpbench.scenarios.arm.task import UPRIGHT_AXIS, TaskConstraint


@numba.njit(cache=True)
def _rows(params, chain, q, f, jac, with_jacobian):
    """``F`` into ``f [2]`` and, if ``with_jacobian``, ``∂F/∂q`` into ``jac [2, J]``; returns
    whether a root here is a true one (the axis up, not down)."""
    n_j = q.shape[0]
    origins, axes, tips = np.empty((n_j, 3)), np.empty((n_j, 3)), np.empty((chain.shape[0] - n_j, 4, 4))
    frames(q, chain, origins, axes, tips)
    t = tips[0]
    a0 = t[0, 0] * params[0] + t[0, 1] * params[1] + t[0, 2] * params[2]
    a1 = t[1, 0] * params[0] + t[1, 1] * params[1] + t[1, 2] * params[2]
    a2 = t[2, 0] * params[0] + t[2, 1] * params[1] + t[2, 2] * params[2]
    f[0], f[1] = a0, a1
    if with_jacobian:
        moved = moves(chain, n_j, 0)
        for i in range(n_j):
            if moved[i]:
                w = axes[i]
                jac[0, i] = w[1] * a2 - w[2] * a1
                jac[1, i] = w[2] * a0 - w[0] * a2
            else:
                jac[0, i] = jac[1, i] = 0.0
    return a2 > 0.0


@numba.njit(cache=True)
def _distance(params, tips):
    """``d_M``, the tilt ``atan2(‖a_xy‖, a_z)`` of ``a = R_tip u``, from the tip frames ``[T, 4, 4]``."""
    t = tips[0]
    a0 = t[0, 0] * params[0] + t[0, 1] * params[1] + t[0, 2] * params[2]
    a1 = t[1, 0] * params[0] + t[1, 1] * params[1] + t[1, 2] * params[2]
    a2 = t[2, 0] * params[0] + t[2, 1] * params[1] + t[2, 2] * params[2]
    return math.atan2(math.hypot(a0, a1), a2)


class UprightAxis(TaskConstraint):
    """The unit direction ``axis`` of tip ``tip``'s frame kept world-vertical (2 rows)."""

    rows = 2
    kind = UPRIGHT_AXIS
    motion_coefficients = np.array([[0.0, 1.0], [0.0, 0.0]])        # the tilt changes by at most the turn

    def __init__(self, tip: str, axis=(1.0, 0.0, 0.0)) -> None:
        self.tips = (tip,)
        self.params = np.asarray(axis, dtype=np.float64)

    def distance_torch(self, tips: torch.Tensor) -> torch.Tensor:
        a = tips[:, 0, :3, :3] @ torch.as_tensor(self.params)
        return torch.atan2(torch.sqrt(a[:, 0] ** 2 + a[:, 1] ** 2 + 1e-30), a[:, 2])
