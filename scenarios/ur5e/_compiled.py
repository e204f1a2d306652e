"""Numba-compiled constraint rows, Jacobians and Newton projection of ``cup-v1`` and ``door-v1``.

Sampling planners call ``F``, ``∂F/∂q`` and ``project`` one state at a time, hundreds of
thousands of times per query; numpy's per-call overhead on 4×4 arrays made those calls
tens to hundreds of microseconds and most of every solve. These kernels compute the same
quantities in compiled scalar code (a few microseconds). The numpy implementations stay in
``cup.py``/``door.py`` as the reference (``_rows`` and ``ArmScenario.project``), and
``tests/test_ur5e_compiled.py`` checks that both agree.

Kernels take the kinematic chain as arrays (``fixed [6, 4, 4]``: the transform before each
revolute joint, ``tip [4, 4]``: last joint → TCP, from :class:`cmpbench.scenarios.ur5e.robot.Kinematics`)
and a constraint ``kind`` (:data:`CUP_UPRIGHT` or :data:`DOOR_HANDLE`) with its parameters
packed into one float array (:func:`door_params`). ``cache=True`` keeps the machine code in
``__pycache__`` so a new process loads it instead of compiling (the first compile takes tens of
seconds); :meth:`CompiledRows.warm_up` (run by the scenarios' constructors) does that load or
compile outside any timed ``solve``.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from cmpbench.scenarios.ur5e.base import ArmScenario

CUP_UPRIGHT, DOOR_HANDLE = 0, 1
_TWO_PI = 2.0 * math.pi


def door_params(door) -> np.ndarray:
    """``[hinge_x, hinge_y, φ₀, r_handle, z_handle, θ_max, R0 (9, row-major)]`` of a
    :class:`cmpbench.scenarios.ur5e.cabinet.Door`."""
    return np.concatenate([np.asarray(door.hinge, float), [door.phi0, door.radius, door.handle_z, door.theta_max],
                           np.asarray(door.R0, float).reshape(9)])


@numba.njit(cache=True)
def forward(fixed, tip, q, origins, axes, t):
    """Joint origins ``[6, 3]``, joint axes ``[6, 3]`` (world) and ``T_tcp [4, 4]`` into the
    output arrays (each joint is ``T_fixed · Rz(q_i)``)."""
    acc, tmp = np.eye(4), np.empty((4, 4))
    for i in range(6):
        _matmul4(acc, fixed[i], tmp)
        acc, tmp = tmp, acc
        for k in range(3):
            origins[i, k] = acc[k, 3]
            axes[i, k] = acc[k, 2]
        c, s = math.cos(q[i]), math.sin(q[i])
        for k in range(4):
            x, y = acc[k, 0], acc[k, 1]
            acc[k, 0] = c * x + s * y
            acc[k, 1] = c * y - s * x
    _matmul4(acc, tip, t)


@numba.njit(cache=True)
def _matmul4(a, b, out):
    """``out = a b`` for 4 × 4 matrices, without allocating."""
    for r in range(4):
        for c in range(4):
            out[r, c] = a[r, 0] * b[0, c] + a[r, 1] * b[1, c] + a[r, 2] * b[2, c] + a[r, 3] * b[3, c]


@numba.njit(cache=True)
def _rotation_log(r, out):
    """Rotation vector of ``r [3, 3]`` (angle ≤ π), as ``robot.rotation_log``."""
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
def _right_jacobian_inv(e):
    """``J_r⁻¹(e) [3, 3]`` of SO(3)."""
    a = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    skew = np.zeros((3, 3))
    skew[0, 1], skew[0, 2], skew[1, 2] = -e[2], e[1], -e[0]
    skew[1, 0], skew[2, 0], skew[2, 1] = e[2], -e[1], e[0]
    coef = 1.0 / 12.0 if a < 1e-6 else 1.0 / (a * a) - (1.0 + math.cos(a)) / (2.0 * a * math.sin(a))
    return np.eye(3) + 0.5 * skew + coef * (skew @ skew)


@numba.njit(cache=True)
def _door_angle(p, params):
    """θ implied by a TCP position, wrapped to [−π, π) (``DoorScenario.door_angle``)."""
    x = math.atan2(p[1] - params[1], p[0] - params[0]) - params[2] + math.pi
    return x - _TWO_PI * math.floor(x / _TWO_PI) - math.pi


@numba.njit(cache=True)
def rows(kind, params, fixed, tip, q, f, jac, with_jacobian):
    """``F(q)`` into ``f [k]`` and, if ``with_jacobian``, ``∂F/∂q`` into ``jac [k, 6]``.
    Returns whether ``q``'s root (if it is one) is a true one: the cup upright, the door angle
    in [0, θ_max]."""
    origins, axes, t = np.empty((6, 3)), np.empty((6, 3)), np.empty((4, 4))
    forward(fixed, tip, q, origins, axes, t)
    if kind == CUP_UPRIGHT:   # F = (a_x, a_y) of the cup axis a = R e_x; ∂a/∂q_i = ω_i × a
        f[0], f[1] = t[0, 0], t[1, 0]
        if with_jacobian:
            for i in range(6):
                w = axes[i]
                jac[0, i] = w[1] * t[2, 0] - w[2] * t[1, 0]
                jac[1, i] = w[2] * t[0, 0] - w[0] * t[2, 0]
        return t[2, 0] > 0.0
    dx, dy = t[0, 3] - params[0], t[1, 3] - params[1]
    rho = math.hypot(dx, dy)
    theta = math.atan2(dy, dx) - params[2]
    theta -= _TWO_PI * np.rint(theta / _TWO_PI)           # math.remainder(θ, 2π)
    c, s = math.cos(theta), math.sin(theta)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    h_rot = rz @ params[6:15].reshape(3, 3)
    rot = np.ascontiguousarray(t[:3, :3])
    e = np.empty(3)
    _rotation_log(h_rot.T @ rot, e)
    f[0], f[1] = rho - params[3], t[2, 3] - params[4]
    f[2], f[3], f[4] = e[0], e[1], e[2]
    if with_jacobian:
        jv, jw = np.empty((3, 6)), np.empty((3, 6))
        for i in range(6):
            w, o = axes[i], origins[i]
            rx, ry, rz_ = t[0, 3] - o[0], t[1, 3] - o[1], t[2, 3] - o[2]
            jv[0, i] = w[1] * rz_ - w[2] * ry
            jv[1, i] = w[2] * rx - w[0] * rz_
            jv[2, i] = w[0] * ry - w[1] * rx
            jw[0, i], jw[1, i], jw[2, i] = w[0], w[1], w[2]
        for i in range(6):
            jac[0, i] = (dx * jv[0, i] + dy * jv[1, i]) / rho
            jac[1, i] = jv[2, i]
            jw[2, i] -= (dx * jv[1, i] - dy * jv[0, i]) / (rho * rho)
        d_e = _right_jacobian_inv(e) @ (rot.T @ jw)
        jac[2:5, :] = d_e
    theta_wrapped = _door_angle(t[:, 3], params)
    return 0.0 <= theta_wrapped <= params[5]


@numba.njit(cache=True)
def rows_one(kind, params, fixed, tip, q, k, with_jacobian):
    """``F [k]`` and ``∂F/∂q [k, 6]`` (zeros unless ``with_jacobian``) for one state ``q [6]``."""
    f, jac = np.empty(k), np.zeros((k, 6))
    rows(kind, params, fixed, tip, q, f, jac, with_jacobian)
    return f, jac


@numba.njit(cache=True)
def rows_batch(kind, params, fixed, tip, qs, k, with_jacobian):
    """``F [N, k]`` and ``∂F/∂q [N, k, 6]`` (zeros unless ``with_jacobian``) for ``qs [N, 6]``."""
    n = qs.shape[0]
    f, jac = np.empty((n, k)), np.zeros((n, k, 6))
    for i in range(n):
        rows(kind, params, fixed, tip, qs[i], f[i], jac[i], with_jacobian)
    return f, jac


@numba.njit(cache=True)
def project(kind, params, fixed, tip, q0, lo, hi, k, tol, max_iter):
    """``ArmScenario.project`` compiled: Gauss-Newton on ``F`` with the iterate clamped to the
    joint limits ``[lo, hi]``; succeeds when ``‖F‖ < tol`` at a true root."""
    q = np.minimum(np.maximum(q0.copy(), lo), hi)
    f, jac, gram, y = np.empty(k), np.empty((k, 6)), np.empty((k, k)), np.empty(k)
    for _ in range(max_iter):
        true_root = rows(kind, params, fixed, tip, q, f, jac, True)
        if f @ f < tol * tol:
            return q, true_root
        for r in range(k):   # J Jᵀ + 1e-12 I, solved in place (Cholesky: it is symmetric positive definite)
            for c in range(r + 1):
                gram[r, c] = jac[r] @ jac[c] + (1e-12 if r == c else 0.0)
        _cholesky_solve(gram, f, y, k)
        for i in range(6):
            step = 0.0
            for r in range(k):
                step += jac[r, i] * y[r]
            q[i] = min(max(q[i] - step, lo[i]), hi[i])
    true_root = rows(kind, params, fixed, tip, q, f, jac, False)
    return q, (f @ f < tol * tol) and true_root


@numba.njit(cache=True)
def _cholesky_solve(a, b, x, k):
    """``x = a⁻¹ b`` for a symmetric positive definite ``a [k, k]`` (lower triangle used,
    overwritten by its Cholesky factor); no allocation, for the tiny systems of a Newton step."""
    for j in range(k):
        d = a[j, j]
        for m in range(j):
            d -= a[j, m] * a[j, m]
        a[j, j] = math.sqrt(d)
        for r in range(j + 1, k):
            v = a[r, j]
            for m in range(j):
                v -= a[r, m] * a[j, m]
            a[r, j] = v / a[j, j]
    for r in range(k):           # L z = b
        v = b[r]
        for m in range(r):
            v -= a[r, m] * x[m]
        x[r] = v / a[r, r]
    for r in range(k - 1, -1, -1):   # Lᵀ x = z
        v = x[r]
        for m in range(r + 1, k):
            v -= a[m, r] * x[m]
        x[r] = v / a[r, r]


def chain_arrays(kin) -> tuple[np.ndarray, np.ndarray]:
    """``(fixed [6, 4, 4], tip [4, 4])`` of a :class:`cmpbench.scenarios.ur5e.robot.Kinematics`."""
    return np.ascontiguousarray(np.stack(kin.fixed), dtype=np.float64), np.ascontiguousarray(kin.tip, dtype=np.float64)


class CompiledRows:
    """The compiled kernels bound to one scenario's chain and constraint: the methods the
    scenarios delegate ``constraint``, ``constraint_jacobian`` and ``project`` to."""

    def __init__(self, kind: int, kin, k: int, bounds: np.ndarray, params: np.ndarray | None = None) -> None:
        self.kind, self.k = kind, k
        self.fixed, self.tip = chain_arrays(kin)
        self.params = np.zeros(15) if params is None else np.ascontiguousarray(params, dtype=np.float64)
        self.lo, self.hi = (np.ascontiguousarray(bounds[:, i], dtype=np.float64) for i in (0, 1))
        self.warm_up()

    def warm_up(self) -> None:
        """Load (or, on the first run, compile) every kernel now, outside any timed solve."""
        q = (self.lo + self.hi) / 2
        self.batch(np.stack([q, q]), True)
        # numba specialises on the read-only flag too, and OMPL hands its states over as
        # read-only views: warm both variants, or the first OMPL query compiles inside solve.
        frozen = q.copy()
        frozen.flags.writeable = False
        for state in (q, frozen):
            self.one(state, True)
            self.one(state, False)
            self.project(state, 1e-9, 2)

    def batch(self, qs: np.ndarray, with_jacobian: bool) -> tuple[np.ndarray, np.ndarray]:
        return rows_batch(self.kind, self.params, self.fixed, self.tip, np.ascontiguousarray(qs, dtype=np.float64),
                          self.k, with_jacobian)

    def one(self, q: np.ndarray, with_jacobian: bool) -> tuple[np.ndarray, np.ndarray]:
        return rows_one(self.kind, self.params, self.fixed, self.tip, q, self.k, with_jacobian)

    def project(self, q: np.ndarray, tol: float, max_iter: int) -> tuple[np.ndarray, bool]:
        out, ok = project(self.kind, self.params, self.fixed, self.tip, np.asarray(q, dtype=np.float64),
                          self.lo, self.hi, self.k, float(tol), int(max_iter))
        return out, bool(ok)


def _one_state(q) -> bool:
    return isinstance(q, np.ndarray) and q.shape == (6,) and q.dtype == np.float64 and q.flags.c_contiguous


class CompiledConstraint:
    """Mixin for an :class:`cmpbench.scenarios.ur5e.base.ArmScenario` whose ``F``, ``∂F/∂q`` and
    ``project`` run on the compiled kernels; the class sets ``constraint_kind`` and the
    instance ``self.compiled`` (a :class:`CompiledRows`). The numpy reference stays reachable
    as ``constraint_numpy``, ``constraint_jacobian_numpy`` and ``project_numpy``."""

    compiled: CompiledRows

    def constraint(self, q: np.ndarray) -> np.ndarray:
        if _one_state(q):   # a sampler's per-state call: no batch bookkeeping
            return self.compiled.one(q, False)[0]
        qb, single = self._check_batch(q)
        f = self.compiled.batch(qb, False)[0]
        return f[0] if single else f

    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        if _one_state(q):
            return self.compiled.one(q, True)[1]
        qb, single = self._check_batch(q)
        jac = self.compiled.batch(qb, True)[1]
        return jac[0] if single else jac

    def project(self, q, *, tol=None, max_iter=50):
        """The compiled ``ArmScenario.project``: the same iteration, the same root up to rounding."""
        return self.compiled.project(q, 1e-9 if tol is None else tol, max_iter)

    def constraint_numpy(self, q: np.ndarray) -> np.ndarray:
        return ArmScenario.constraint(self, q)

    def constraint_jacobian_numpy(self, q: np.ndarray) -> np.ndarray:
        return ArmScenario.constraint_jacobian(self, q)

    def project_numpy(self, q, *, tol=None, max_iter=50):
        return ArmScenario.project(self, q, tol=tol, max_iter=max_iter)
