"""A travel-time field that is right by construction: the one along a certified path of the query.

This is a diagnostic of the planning rule (paper eq. 14), not a planner. If the loop
``q ← q − α S² ∇⊥T`` fails with a field that is known to be right, no amount of training can
make C-NTFields plan; if it succeeds, a learned field that fails is wrong, not the rule.
``benchmarks/cntfields_diagnostic.py`` runs it on every test query of the arm scenarios.

Two pieces:

* :func:`clearance_band` moves a certified path away from the obstacles *on the manifold*. A
  taut (shortcut) path touches the obstacles, so a trail that follows it within a step length
  grazes them. It is an elastic band: each interior waypoint whose exact clearance
  (:meth:`Scenario.obstacle_distance`, the speed labels' ``d_c``) is below ``target`` moves up the
  clearance gradient (central differences), a Laplacian term keeps the band smooth, both
  tangential (``Scenario.tangent_projection``), then every waypoint is projected back onto the
  manifold and the band is resampled at even arc length.
* :class:`PathField` is the field of that band. With ``p(s)`` the band by arc length and ``τ(s)``
  the travel time along it under the labels' speed (``dτ = ds / S*(p(s))``),

  ``T(q₀, q_T) = |τ(s₀) − τ(s_T)| + D(q₀) + D(q_T)``, ``D(q) = √(‖q − p(s)‖² + σ²) − σ``,

  where ``p(s₀)`` is the band point nearest to ``q₀`` (on its polyline, densified well below α).
  ``D`` is a smoothed distance to the band, so its gradient exists everywhere and pulls an end
  back like a spring (no zig-zag across the band at step length α when ``σ ≥ α/2``); the first
  term drives each end along the band toward the other's position, at the band's slowness. The
  speed given to the loop is the exact ``S*(q)`` of the labels.
"""
from __future__ import annotations

import time

import numpy as np
from scipy.spatial import cKDTree

from cmpbench.scenario import Scenario


def resample(scenario: Scenario, path: np.ndarray, spacing: float, *, project: bool = True) -> np.ndarray:
    """``path`` at even arc-length ``spacing`` (at most), the two ends kept exactly and, with
    ``project``, the interior points projected onto the manifold (Newton steps: the cost of a
    long densification; a path already on the manifold at a fine spacing does not need it)."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(int(np.ceil(s[-1] / spacing)), 2)
    t = np.linspace(0.0, s[-1], n + 1)
    out = np.stack([np.interp(t, s, path[:, j]) for j in range(path.shape[1])], 1)
    out[0], out[-1] = path[0], path[-1]
    if project:
        for i in range(1, len(out) - 1):
            out[i] = scenario.project(out[i])[0]
    return out


def clearance_band(scenario: Scenario, path: np.ndarray, *, target: float, spacing: float = 0.02,
                   iterations: int = 40, fd_step: float = 1e-4, max_step: float = 0.01,
                   smoothing: float = 0.25, tangent_differences: bool = False,
                   deadline: float | None = None) -> np.ndarray:
    """``path`` pushed toward ``target`` clearance (m) on the manifold (module docstring). Each
    low waypoint asks for the step that would raise its clearance to ``target`` at the local
    gradient, capped at ``max_step`` (rad); the ends stay where they are, and a waypoint whose
    step would leave the bounds stays where it was. The result must still be certified by the
    validator: pushing only raises clearance where the gradient says so.

    The gradient is taken by central differences along the C-space axes (``2m`` exact distances
    per low waypoint), or with ``tangent_differences`` by forward differences along a basis of
    the manifold's tangent space (``m − k`` more: a third of that on the arms, for planners that
    pay for the push in every query). ``deadline`` (a ``time.perf_counter()`` value) ends the
    iterations early."""
    band = resample(scenario, np.asarray(path, dtype=np.float64), spacing)
    lo, hi = scenario.bounds[:, 0], scenario.bounds[:, 1]
    m = scenario.dim
    cap = 2 * target    # above every perturbed low waypoint's distance, so only those ask for exact distances
    for _ in range(iterations):
        if deadline is not None and time.perf_counter() > deadline:
            break
        clear = scenario.obstacle_distance(band, target)
        inner = np.arange(1, len(band) - 1)
        low = inner[clear[inner] < target]
        step = np.zeros_like(band)
        step[1:-1] = smoothing * (band[:-2] + band[2:] - 2 * band[1:-1])
        if len(low):
            grad = _clearance_gradient(scenario, band[low], clear[low], cap, fd_step, tangent_differences)
            norm2 = np.maximum(np.sum(grad ** 2, axis=1, keepdims=True), 1e-18)
            push = (target - clear[low])[:, None] * grad / norm2
            length = np.linalg.norm(push, axis=1, keepdims=True)
            step[low] += push * np.minimum(1.0, max_step / np.maximum(length, 1e-12))
        step[1:-1] = scenario.tangent_projection(band[1:-1], step[1:-1])
        moved = band + step
        held = ~scenario.in_bounds(moved)
        moved[held] = band[held]
        band = resample(scenario, moved, spacing)
        outside = ~scenario.in_bounds(band)       # a projection that crossed a bound by a hair
        band[outside] = np.clip(band[outside], lo, hi)
    return band


def _clearance_gradient(scenario: Scenario, q: np.ndarray, clear: np.ndarray, cap: float, h: float,
                        tangent: bool) -> np.ndarray:
    """The tangential gradient ``[N, m]`` of the exact clearance at ``q`` (clearances ``clear``)."""
    n, m = q.shape
    if not tangent:
        offsets = np.eye(m) * h
        plus = (q[:, None, :] + offsets[None]).reshape(-1, m)
        minus = (q[:, None, :] - offsets[None]).reshape(-1, m)
        grad = (scenario.obstacle_distance(plus, cap) - scenario.obstacle_distance(minus, cap)).reshape(n, m) / (2 * h)
        return scenario.tangent_projection(q, grad)
    jac = scenario.constraint_jacobian(q).reshape(n, -1, m)
    basis = np.linalg.svd(jac)[2][:, jac.shape[1]:, :]          # [N, m - k, m]: the null space of J
    moved = (q[:, None, :] + h * basis).reshape(-1, m)
    slope = (scenario.obstacle_distance(moved, cap).reshape(n, -1) - clear[:, None]) / h
    return np.einsum("nk,nkm->nm", slope, basis)


class PathField:
    """The loop's ``field(q0, qT) -> (S(q0), S(qT), ∇_{q0}T, ∇_{qT}T)`` of one band (module
    docstring). ``speed(q) -> [N]`` is the labels' ``S*``; ``spacing`` the band's densification
    (well below the loop's α), with its points projected onto the manifold unless ``project``
    is false; ``sigma`` the smoothing length of the distance term."""

    def __init__(self, scenario: Scenario, band: np.ndarray, speed, *, spacing: float, sigma: float,
                 min_speed: float = 1e-3, project: bool = True) -> None:
        self.speed, self.sigma, self.min_speed = speed, sigma, min_speed
        self.points = resample(scenario, band, spacing, project=project)
        seg = np.diff(self.points, axis=0)
        self.lengths = np.linalg.norm(seg, axis=1)
        self.tangents = seg / np.maximum(self.lengths, 1e-15)[:, None]
        self.slowness = 1.0 / np.maximum(speed(self.points), min_speed)
        self.times = np.concatenate([[0.0], np.cumsum(self.lengths * (self.slowness[:-1] + self.slowness[1:]) / 2)])
        self.tree = cKDTree(self.points)

    def nearest(self, q: np.ndarray) -> tuple[np.ndarray, float, np.ndarray, float]:
        """Foot point on the band's polyline nearest ``q``, its travel time ``τ``, the band's unit
        tangent there and the slowness there."""
        _, i = self.tree.query(q)
        best = None
        for j in (i - 1, i):
            if 0 <= j < len(self.lengths):
                t = float(np.clip((q - self.points[j]) @ self.tangents[j], 0.0, self.lengths[j]))
                foot = self.points[j] + t * self.tangents[j]
                gap = float(np.linalg.norm(q - foot))
                if best is None or gap < best[0]:
                    w = t / max(self.lengths[j], 1e-15)
                    slow = (1 - w) * self.slowness[j] + w * self.slowness[j + 1]
                    best = (gap, foot, self.times[j] + t * (self.slowness[j] + slow) / 2, self.tangents[j], slow)
        return best[1:]

    def value(self, q0: np.ndarray, q_t: np.ndarray) -> float:
        """``T(q0, qT)`` for one pair (the gradients of :meth:`__call__` are its derivatives)."""
        (f0, t0, _, _), (f_t, t_t, _, _) = self.nearest(q0), self.nearest(q_t)
        dist = lambda q, f: np.sqrt(np.sum((q - f) ** 2) + self.sigma ** 2) - self.sigma   # noqa: E731
        return abs(t0 - t_t) + dist(q0, f0) + dist(q_t, f_t)

    def __call__(self, q0: np.ndarray, q_t: np.ndarray):
        n = len(q0)
        speeds = self.speed(np.concatenate([q0, q_t]))
        g0, g_t = np.empty_like(q0), np.empty_like(q_t)
        for k in range(n):
            f0, t0, tan0, slow0 = self.nearest(q0[k])
            f_t, t_t, tan_t, slow_t = self.nearest(q_t[k])
            sign = np.sign(t0 - t_t)
            g0[k] = sign * slow0 * tan0 + (q0[k] - f0) / np.sqrt(np.sum((q0[k] - f0) ** 2) + self.sigma ** 2)
            g_t[k] = -sign * slow_t * tan_t + (q_t[k] - f_t) / np.sqrt(np.sum((q_t[k] - f_t) ** 2) + self.sigma ** 2)
        return speeds[:n], speeds[n:], g0, g_t
