"""Forward kinematics, geometric Jacobians and IK of a :class:`~cmpbench.scenarios.arm.chain.Chain`
for any number of joints, serial or tree, with one or more *tips* (the frames a task constraint
reads: a tool centre point, or one per arm of a closed chain).

Two implementations, each where it pays: a compiled one (numba; :func:`frames`) that every numpy
caller and every compiled constraint kernel uses — sampling planners ask for one state at a
time, where numpy's per-call overhead on 4×4 products dominated — and a torch one
(:meth:`Kinematics.poses_torch`) for the batched, differentiable readers (``d_M`` in torch, the
torch clearance). Both follow the chain's convention (child frame ``T_parent · origin_j ·
Rot(axis_j, q_j)``). numba's cache does not notice edits to a kernel defined in another module,
so after changing :func:`frames` remove the ``__pycache__`` folders (the constraint kernels
compile it in).
"""
from __future__ import annotations

import math

import numba
import numpy as np
import torch

from cmpbench.scenarios.arm import so3
from cmpbench.scenarios.arm.chain import Chain


@numba.njit(cache=True)
def frames(q, chain, origins, axes, tips):
    """One state ``q [J]``: joint origins ``[J, 3]`` and axes ``[J, 3]`` (world) and the tip
    frames ``[T, 4, 4]`` into the output arrays. ``chain`` is :attr:`Kinematics.packed`. Frames
    are kept as their top three rows (affine), and a joint about its frame's z axis (most URDFs)
    only mixes two columns: this runs inside every Newton iteration of a projection."""
    n_j = q.shape[0]
    t = np.empty((n_j, 3, 4))                    # child frames
    for j in range(n_j):
        p, m, o = int(chain[j, 0]), t[j], chain[j]
        for r in range(3):
            for c in range(4):
                if p >= 0:
                    v = t[p, r, 0] * o[1 + c] + t[p, r, 1] * o[5 + c] + t[p, r, 2] * o[9 + c]
                    m[r, c] = v + t[p, r, 3] if c == 3 else v
                else:
                    m[r, c] = o[1 + 4 * r + c]
        x, y, z = o[13], o[14], o[15]
        for k in range(3):
            origins[j, k] = m[k, 3]
            axes[j, k] = m[k, 2] if z == 1.0 else m[k, 0] * x + m[k, 1] * y + m[k, 2] * z
        cs, sn = math.cos(q[j]), math.sin(q[j])
        if z == 1.0:                                             # · Rz(q): columns 0 and 1 mix
            for k in range(3):
                a, b = m[k, 0], m[k, 1]
                m[k, 0] = cs * a + sn * b
                m[k, 1] = cs * b - sn * a
        else:                                                    # · Rot(axis, q) (Rodrigues)
            v = 1.0 - cs
            rot = ((cs + x * x * v, x * y * v - z * sn, x * z * v + y * sn),
                   (y * x * v + z * sn, cs + y * y * v, y * z * v - x * sn),
                   (z * x * v - y * sn, z * y * v + x * sn, cs + z * z * v))
            for k in range(3):
                a, b, c_ = m[k, 0], m[k, 1], m[k, 2]
                for c in range(3):
                    m[k, c] = a * rot[0][c] + b * rot[1][c] + c_ * rot[2][c]
    for i in range(tips.shape[0]):
        p, off = int(chain[n_j + i, 0]), chain[n_j + i]
        for r in range(3):
            for c in range(4):
                if p >= 0:
                    v = t[p, r, 0] * off[1 + c] + t[p, r, 1] * off[5 + c] + t[p, r, 2] * off[9 + c]
                    tips[i, r, c] = v + t[p, r, 3] if c == 3 else v
                else:
                    tips[i, r, c] = off[1 + 4 * r + c]
        tips[i, 3, 0], tips[i, 3, 1], tips[i, 3, 2], tips[i, 3, 3] = 0.0, 0.0, 0.0, 1.0


@numba.njit(cache=True)
def moves(chain, n_j, tip):
    """``[J]`` bool: which joints move tip ``tip`` (its joint and that joint's ancestors)."""
    out = np.zeros(n_j, np.bool_)
    j = int(chain[n_j + tip, 0])
    while j >= 0:
        out[j] = True
        j = int(chain[j, 0])
    return out


@numba.njit(cache=True)
def frames_batch(qs, chain):
    """:func:`frames` for ``qs [N, J]``: ``[N, J, 3]``, ``[N, J, 3]``, ``[N, T, 4, 4]``."""
    n, n_j = qs.shape[0], qs.shape[1]
    n_t = chain.shape[0] - n_j
    origins, axes, tips = np.empty((n, n_j, 3)), np.empty((n, n_j, 3)), np.empty((n, n_t, 4, 4))
    for i in range(n):
        frames(qs[i], chain, origins[i], axes[i], tips[i])
    return origins, axes, tips


class Kinematics:
    """The chain with its tip links ``tips`` (names).

    ``packed`` is what the compiled kernels take, one array ``[J + T, 16]`` (a single argument
    keeps numba's per-call dispatch as cheap as for a hand-written 6-joint kernel): per joint
    ``(parent, origin's top three rows (12), axis (3))``, then per tip ``(joint, offset's top
    three rows (12), 0, 0, 0)``."""

    def __init__(self, chain: Chain, tips: tuple[str, ...]) -> None:
        self.chain, self.tips, self.dof = chain, tuple(tips), len(chain.names)
        rows = [np.concatenate([[chain.parent[j]], chain.origin[j, :3].reshape(12), chain.axis[j]]) for j in range(self.dof)]
        for k, off in (chain.frame(t) for t in self.tips):
            rows.append(np.concatenate([[k], off[:3].reshape(12), np.zeros(3)]))
        self.packed = np.ascontiguousarray(np.array(rows, dtype=np.float64))
        lineage = chain.lineage()
        #: ``[T, J]``: joint ``j`` moves tip ``t``
        self.moves_tip = np.array([lineage[:, k] if k >= 0 else np.zeros(self.dof, bool)
                                   for k, _ in (chain.frame(t) for t in self.tips)])

    def frames(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint origins ``[N, J, 3]``, joint axes ``[N, J, 3]`` (world), tip frames ``[N, T, 4, 4]``."""
        return frames_batch(np.ascontiguousarray(np.atleast_2d(q), dtype=np.float64), self.packed)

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
