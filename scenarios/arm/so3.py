"""Rotations: the SO(3) logarithm, the inverse right Jacobian and rotation angles, compiled
(numba) because the constraint kernels call them per state, with numpy forms only where a
batched reader needs them (``d_M``)."""
from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def log(r, out):
    """Rotation vector of ``r [3, 3]`` (angle ≤ π) into ``out [3]``."""
    cos = min(1.0, max(-1.0, (r[0, 0] + r[1, 1] + r[2, 2] - 1.0) / 2.0))
    angle = math.acos(cos)
    sin = math.sin(angle)
    if sin < 1e-6 and cos < 0.0:   # near π the skew part vanishes: axis from the symmetric part
        j = 0
        for k in range(1, 3):
            if r[k, k] > r[j, j]:
                j = k
        norm = 0.0
        for k in range(3):
            out[k] = (r[j, k] + (1.0 if j == k else 0.0)) / 2.0
            norm += out[k] * out[k]
        norm = math.sqrt(norm)
        for k in range(3):
            out[k] = angle * out[k] / norm
        return
    scale = 0.5 + angle * angle / 12.0 if sin < 1e-6 else angle / (2.0 * sin)
    out[0] = scale * (r[2, 1] - r[1, 2])
    out[1] = scale * (r[0, 2] - r[2, 0])
    out[2] = scale * (r[1, 0] - r[0, 1])


@numba.njit(cache=True)
def right_jacobian_inv(e):
    """``J_r⁻¹(e) [3, 3]``: maps a body angular velocity to the rate of ``log``, which is how a
    rotation error's Jacobian follows from the joint axes."""
    a = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    skew = np.zeros((3, 3))
    skew[0, 1], skew[0, 2], skew[1, 2] = -e[2], e[1], -e[0]
    skew[1, 0], skew[2, 0], skew[2, 1] = e[2], -e[1], e[0]
    coef = 1.0 / 12.0 if a < 1e-6 else 1.0 / (a * a) - (1.0 + math.cos(a)) / (2.0 * a * math.sin(a))
    return np.eye(3) + 0.5 * skew + coef * (skew @ skew)


@numba.njit(cache=True)
def angle_of(r):
    """:func:`angle` of one rotation ``r [3, 3]``, compiled."""
    vx, vy, vz = r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]
    return math.atan2(math.sqrt(vx * vx + vy * vy + vz * vz) / 2, (r[0, 0] + r[1, 1] + r[2, 2] - 1) / 2)


def angle(rel: np.ndarray) -> np.ndarray:
    """Angle of rotations ``[..., 3, 3]``, accurate near 0 (atan2 form, unlike arccos)."""
    vee = np.stack([rel[..., 2, 1] - rel[..., 1, 2], rel[..., 0, 2] - rel[..., 2, 0], rel[..., 1, 0] - rel[..., 0, 1]], -1)
    return np.arctan2(np.linalg.norm(vee, axis=-1) / 2, (np.trace(rel, axis1=-2, axis2=-1) - 1) / 2)


def rot_z(theta) -> np.ndarray:
    """Rotations ``[..., 3, 3]`` about z by ``theta [...]``."""
    c, s = np.cos(theta), np.sin(theta)
    out = np.zeros(np.shape(theta) + (3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1], out[..., 2, 2] = c, -s, s, c, 1.0
    return out
