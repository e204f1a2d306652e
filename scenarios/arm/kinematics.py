"""Forward kinematics, geometric Jacobians and IK of a :class:`~cmpbench.scenarios.arm.chain.Chain`
for any number of joints, serial or tree, with one or more *tips* (the frames a task constraint
reads: a tool centre point, or one per arm of a closed chain).

Two implementations, each where it pays: a compiled one (numba; :func:`frames`) that every numpy
caller and every compiled constraint kernel uses — sampling planners ask for one state at a
time, where numpy's per-call overhead on 4×4 products dominated — and a torch one
(:meth:`Kinematics.poses_torch`) for the batched, differentiable readers (``d_M`` in torch, the
torch clearance). Both follow the chain's convention (child frame ``T_parent · origin_j ·
Rot(axis_j, q_j)``), and the compiled one is the sphere model's own link-pose kernel
(:func:`cmpbench.scenarios.arm.collision._poses`), so the collision model and the constraints
see the same frames. numba's cache does not notice edits to a kernel defined in another module:
after changing ``_poses`` remove the ``__pycache__`` folders.
"""
from __future__ import annotations

import numba
import numpy as np
import torch

from cmpbench.scenarios.arm import so3
from cmpbench.scenarios.arm.chain import Chain
from cmpbench.scenarios.arm.collision import _poses


@numba.njit(cache=True)
def frames(q, jparent, jorigin, jaxis, lparent, loffset, origins, axes, tips):
    """One state: joint origins ``[J, 3]`` and axes ``[J, 3]`` (world) and the tip frames
    ``[T, 4, 4]`` into the output arrays. A joint's child frame has the joint's origin and
    keeps its axis (a rotation fixes its axis), so both come from the child frames."""
    n_j, n_l = jparent.shape[0], lparent.shape[0]
    rot, pos = np.empty((n_l, 3, 3)), np.empty((n_l, 3))
    _poses(q, jparent, jorigin, jaxis, lparent, loffset, rot, pos)
    for j in range(n_j):
        for k in range(3):
            origins[j, k] = pos[j, k]
            axes[j, k] = rot[j, k, 0] * jaxis[j, 0] + rot[j, k, 1] * jaxis[j, 1] + rot[j, k, 2] * jaxis[j, 2]
    for t in range(n_l - n_j):
        for r in range(3):
            for c in range(3):
                tips[t, r, c] = rot[n_j + t, r, c]
            tips[t, r, 3] = pos[n_j + t, r]
            tips[t, 3, r] = 0.0
        tips[t, 3, 3] = 1.0


@numba.njit(cache=True)
def frames_batch(qs, jparent, jorigin, jaxis, lparent, loffset):
    """:func:`frames` for ``qs [N, J]``: ``[N, J, 3]``, ``[N, J, 3]``, ``[N, T, 4, 4]``."""
    n, n_j, n_t = qs.shape[0], jparent.shape[0], lparent.shape[0] - jparent.shape[0]
    origins, axes, tips = np.empty((n, n_j, 3)), np.empty((n, n_j, 3)), np.empty((n, n_t, 4, 4))
    for i in range(n):
        frames(qs[i], jparent, jorigin, jaxis, lparent, loffset, origins[i], axes[i], tips[i])
    return origins, axes, tips


class Kinematics:
    """The chain with its tip links ``tips`` (names). ``args`` are the arrays the compiled
    kernels take: ``(jparent, jorigin, jaxis, lparent, loffset)``, the joints' child frames
    first, then the tips."""

    def __init__(self, chain: Chain, tips: tuple[str, ...]) -> None:
        self.chain, self.tips, self.dof = chain, tuple(tips), len(chain.names)
        frames_ = [(j, np.eye(4)) for j in range(self.dof)] + [chain.frame(t) for t in self.tips]
        self.args = (chain.parent.copy(), np.ascontiguousarray(chain.origin), np.ascontiguousarray(chain.axis),
                     np.array([k for k, _ in frames_], dtype=np.int64),
                     np.ascontiguousarray(np.stack([off for _, off in frames_])))
        lineage = chain.lineage()
        #: ``[T, J]``: joint ``j`` moves tip ``t``
        self.moves_tip = np.array([lineage[:, k] if k >= 0 else np.zeros(self.dof, bool)
                                   for k, _ in (chain.frame(t) for t in self.tips)])

    def frames(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint origins ``[N, J, 3]``, joint axes ``[N, J, 3]`` (world), tip frames ``[N, T, 4, 4]``."""
        return frames_batch(np.ascontiguousarray(np.atleast_2d(q), dtype=np.float64), *self.args)

    def tip(self, q: np.ndarray, tip: int = 0) -> np.ndarray:
        """``[N, 4, 4]`` world frame of tip ``tip``."""
        return self.frames(q)[2][:, tip]

    def tip_and_jacobian(self, q: np.ndarray, tip: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Tip frame ``[N, 4, 4]`` and its geometric Jacobian ``[N, 6, J]`` (rows: linear,
        angular; zero columns for joints that do not move the tip)."""
        origins, axes, tips = self.frames(q)
        t = tips[:, tip]
        axes = axes * self.moves_tip[tip][None, :, None]
        lever = t[:, None, :3, 3] - origins
        lin = np.stack([axes[..., 1] * lever[..., 2] - axes[..., 2] * lever[..., 1],
                        axes[..., 2] * lever[..., 0] - axes[..., 0] * lever[..., 2],
                        axes[..., 0] * lever[..., 1] - axes[..., 1] * lever[..., 0]], axis=-1)
        return t, np.concatenate([lin, axes], axis=2).transpose(0, 2, 1)

    def poses_torch(self, q: torch.Tensor, links: tuple[str, ...]) -> torch.Tensor:
        """``[N, L, 4, 4]`` world frames of ``links`` (torch, differentiable in ``q``)."""
        chain = self.chain
        q = q.to(torch.float64)
        origin, axis = torch.as_tensor(chain.origin), torch.as_tensor(chain.axis)
        eye = torch.eye(3, dtype=torch.float64)
        child = []
        for j in range(self.dof):
            x, y, z = axis[j]
            k = torch.stack([torch.stack([0 * x, -z, y]), torch.stack([z, 0 * x, -x]), torch.stack([-y, x, 0 * x])])
            s, c = torch.sin(q[:, j])[:, None, None], torch.cos(q[:, j])[:, None, None]
            rot = torch.zeros(len(q), 4, 4, dtype=torch.float64)
            rot[:, :3, :3] = eye + s * k + (1 - c) * (k @ k)
            rot[:, 3, 3] = 1.0
            base = origin[j] if chain.parent[j] < 0 else child[chain.parent[j]] @ origin[j]
            child.append(base @ rot)
        out = []
        for name in links:
            k, off = chain.frame(name)
            off = torch.as_tensor(off)
            out.append(off.expand(len(q), 4, 4) if k < 0 else child[k] @ off)
        return torch.stack(out, dim=1)


def solve_ik(kin: Kinematics, target: np.ndarray, seed: np.ndarray, bounds: np.ndarray, *, tip: int = 0,
             iters: int = 100, tol: float = 1e-22) -> tuple[np.ndarray, bool]:
    """Damped least-squares IK of tip ``tip`` to ``target`` ([4, 4]) from ``seed``, clamped to
    ``bounds``; deterministic (no randomness), so query generation is reproducible."""
    q = np.array(seed, dtype=np.float64)
    e = np.empty(3)
    for _ in range(iters):
        t, jac = kin.tip_and_jacobian(q[None], tip)
        t, j = t[0], jac[0]
        so3.log(np.ascontiguousarray(t[:3, :3].T @ target[:3, :3]), e)
        err = np.concatenate([target[:3, 3] - t[:3, 3], t[:3, :3] @ e])
        if err @ err < tol:
            return q, True
        dq = j.T @ np.linalg.solve(j @ j.T + 1e-6 * np.eye(6), err)
        q = np.clip(q + dq, bounds[:, 0], bounds[:, 1])
    return q, False
