"""Differentiable distance to a set from an exact (non-differentiable) closest-point routine.

For a closed set ``M`` and a point ``q`` with a unique closest point ``p(q)``, the distance
``d(q) = ‖q − p(q)‖`` is differentiable with ``∇d = (q − p) / ‖q − p‖`` (the envelope theorem:
moving ``p`` along ``M`` does not change ``d`` to first order). So the torch path of a
scenario's ``d_M`` needs only the numpy closest point, computed once in float64, and this
Function supplies the exact gradient. On ``M`` itself the distance has a kink and the gradient
returned is 0, a valid subgradient of a function whose minimum is there; "on ``M``" means
``d ≤ ON_SET`` (1e-12), because a point sampled on ``M`` sits at a rounding-error distance
whose direction ``(q − p)/d`` is noise.

Second derivatives would need the curvature of ``M``; they are not provided, and asking for
them (``create_graph=True``) raises instead of silently returning a wrong Hessian.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
import torch
from torch.autograd.function import once_differentiable

from cmpbench.types import CmpbenchError

ON_SET = 1e-12
ClosestPointFn = Callable[[np.ndarray], np.ndarray]  # [N, m] float64 -> closest points [N, m]


class _ClosestPointDistance(torch.autograd.Function):
    @staticmethod
    def forward(ctx, q: torch.Tensor, closest: ClosestPointFn) -> torch.Tensor:
        q64 = q.detach().to("cpu", torch.float64).numpy()
        diff = q64 - closest(q64)
        dist = np.linalg.norm(diff, axis=-1)
        unit = np.divide(diff, dist[:, None], out=np.zeros_like(diff), where=dist[:, None] > ON_SET)
        ctx.save_for_backward(torch.as_tensor(unit, dtype=q.dtype, device=q.device))
        return torch.as_tensor(dist, dtype=q.dtype, device=q.device)

    @staticmethod
    @once_differentiable
    def backward(ctx, grad_out: torch.Tensor):
        (unit,) = ctx.saved_tensors
        return grad_out[:, None] * unit, None


def closest_point_distance(q: torch.Tensor, closest: ClosestPointFn, dim: int) -> torch.Tensor:
    """``‖q − closest(q)‖`` for ``q`` of shape ``[N, dim]`` (any dtype/device), with gradient
    ``(q − p)/‖q − p‖``; ``closest`` receives and returns float64 numpy arrays."""
    if q.ndim != 2 or q.shape[1] != dim:
        raise CmpbenchError(f"expected configurations of shape [N, {dim}], got {list(q.shape)}")
    return _ClosestPointDistance.apply(q, closest)
