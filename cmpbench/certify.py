"""Certified segment checks: prove that a straight C-space segment is valid along its whole
length, not only at samples.

The engine (:func:`certify_by_bisection`) is the scheme of Schwarzer, Saha & Latombe ("Adaptive
dynamic collision checking for single and multiple articulated robots", IEEE T-RO 2005): sample
each segment at a first spacing, evaluate bounds at the samples (a lower bound on the distance to
obstacles, the manifold distance ``d_M``), and accept a piece between two samples when the values
at its ends prove it — e.g. the ends' free radii cover it, or a Lipschitz bound caps ``d_M``
between them. A piece that is not proven is bisected; a sample that is itself invalid refutes
the segment; a segment still unproven after ``max_depth`` bisections (or with more than
``max_pieces`` open pieces) is reported as *not certifiable*, never passed.

:func:`certify_point_segments` instantiates it for point robots (C-space = workspace, Euclidean
norm): ``d_M`` is a distance to a set, hence 1-Lipschitz, so on a piece of length ``h`` with end
values ``d₀, d₁`` the maximum is at most ``(d₀ + d₁ + h) / 2``; obstacles are proven absent by
free-ball covering (``r₀ + r₁ > h``, with ``r`` a lower bound on the distance to the obstacles)
or by an exact per-segment test (``blocked``).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

#: Default caps: a piece is at most ``2⁻²⁴`` of an initial piece; at most this many open pieces.
MAX_DEPTH = 24
MAX_PIECES = 4096

#: ``evaluate(q [N, m]) -> (reason [N] str or '' when the state is valid, values [N, k])``
Evaluate = Callable[[np.ndarray], tuple[list[str], np.ndarray]]
#: ``proven(qa [P, m], qb [P, m], va [P, k], vb [P, k]) -> [P] bool``
Proven = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def uncertifiable(max_depth: int, max_pieces: int) -> str:
    """The verdict on a segment still unproven at the caps."""
    return (f"could not be certified within {max_depth} bisections or {max_pieces} pieces "
            "(it grazes an obstacle or the tolerance)")


def certify_by_bisection(a: np.ndarray, b: np.ndarray, evaluate: Evaluate, proven: Proven, *,
                         initial_step: float, step_norm: Callable[[np.ndarray], np.ndarray] | None = None,
                         max_depth: int = MAX_DEPTH, max_pieces: int = MAX_PIECES) -> list[str]:
    """Certify the segments ``a[s] → b[s]`` (``[S, m]`` each). Returns one string per segment:
    ``''`` when proven, else why not (an invalid state on it, or that it could not be certified).

    The first samples are ``ceil(‖b − a‖ / initial_step)`` pieces per segment (``step_norm``
    measures ``b − a``, Euclidean by default)."""
    a, b = np.atleast_2d(np.asarray(a, dtype=np.float64)), np.atleast_2d(np.asarray(b, dtype=np.float64))
    n_seg = len(a)
    norm = step_norm or (lambda d: np.linalg.norm(d, axis=1))
    n_pieces = np.maximum(1, np.ceil(norm(b - a) / initial_step).astype(np.int64))
    if n_seg == 1 and n_pieces[0] == 1:         # a planner's short edge: often proven in one step
        reasons, values = evaluate(np.concatenate([a, b]))
        if reasons[0] or reasons[1]:
            return [f"at t = {0 if reasons[0] else 1}: {reasons[0] or reasons[1]}"]
        if proven(a, b, values[:1], values[1:])[0]:
            return [""]
    seg = np.repeat(np.arange(n_seg), n_pieces + 1)
    t = np.concatenate([np.arange(k + 1) / k for k in n_pieces])
    reasons, values = evaluate(_at(a, b, seg, t))
    verdict = [""] * n_seg
    _fail_first(verdict, seg, t, reasons)
    # pieces between consecutive samples of the same segment
    left = np.flatnonzero(seg[:-1] == seg[1:])
    p_seg, t0, t1, v0, v1 = seg[left], t[left], t[left + 1], values[left], values[left + 1]
    for depth in range(max_depth + 1):
        open_ = np.array([not verdict[s] for s in p_seg], dtype=bool)
        p_seg, t0, t1, v0, v1 = p_seg[open_], t0[open_], t1[open_], v0[open_], v1[open_]
        if not len(p_seg):
            break
        ok = proven(_at(a, b, p_seg, t0), _at(a, b, p_seg, t1), v0, v1)
        p_seg, t0, t1, v0, v1 = p_seg[~ok], t0[~ok], t1[~ok], v0[~ok], v1[~ok]
        if not len(p_seg):
            break
        stuck = (np.bincount(p_seg, minlength=n_seg) > max_pieces // 2)[p_seg] | (depth == max_depth)
        for s in np.unique(p_seg[stuck]):
            verdict[s] = uncertifiable(max_depth, max_pieces)
        p_seg, t0, t1, v0, v1 = p_seg[~stuck], t0[~stuck], t1[~stuck], v0[~stuck], v1[~stuck]
        if not len(p_seg):
            break
        tm = (t0 + t1) / 2
        reasons, vm = evaluate(_at(a, b, p_seg, tm))
        _fail_first(verdict, p_seg, tm, reasons)
        p_seg = np.concatenate([p_seg, p_seg])
        t0, t1 = np.concatenate([t0, tm]), np.concatenate([tm, t1])
        v0, v1 = np.concatenate([v0, vm]), np.concatenate([vm, v1])
    return verdict


def _at(a, b, seg, t):
    return a[seg] + t[:, None] * (b[seg] - a[seg])


def _fail_first(verdict: list[str], seg: np.ndarray, t: np.ndarray, reasons: list[str]) -> None:
    """Record, per segment not yet failed, the invalid state with the smallest ``t``."""
    bad = [i for i, r in enumerate(reasons) if r]
    for i in sorted(bad, key=lambda i: (seg[i], t[i])):
        if not verdict[seg[i]]:
            verdict[seg[i]] = f"at t = {t[i]:.4g}: {reasons[i]}"


def certify_point_segments(scenario, a: np.ndarray, b: np.ndarray, *, lipschitz: float = 1.0,
                           free_radius: Callable[[np.ndarray], np.ndarray] | None = None,
                           blocked: np.ndarray | None = None, slack: float = 0.0) -> list[str]:
    """Certify segments of a point scenario (C-space norm = Euclidean).

    ``lipschitz``: a Lipschitz constant of ``d_M`` (1 for a distance to a set). ``free_radius``:
    a lower bound on the distance to the obstacles ``[N]`` (omit for none). ``blocked`` ``[S]``:
    segments already known to hit an obstacle (an exact test). ``slack``: a bound on the error of
    the computed ``d_M`` (added to it)."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    tol = scenario.tolerance

    def evaluate(q):
        valid = scenario.in_bounds(q)
        reasons = ["" if v else "out of bounds" for v in valid]
        d = scenario.manifold_distance(q) + slack
        radius = np.full(len(q), np.inf) if free_radius is None else np.asarray(free_radius(q), dtype=np.float64)
        if free_radius is not None:
            free = scenario.collision_free(q)
            reasons = [r or ("" if f else "in collision") for r, f in zip(reasons, free)]
        reasons = [r or ("" if x <= tol else f"leaves the manifold: d_M {x:.3g} > tolerance {tol:.3g}")
                   for r, x in zip(reasons, d)]
        return reasons, np.column_stack([d, radius])

    def proven(qa, qb, va, vb):
        h = np.linalg.norm(qb - qa, axis=1)
        return ((va[:, 0] + vb[:, 0] + lipschitz * h) / 2 <= tol) & (va[:, 1] + vb[:, 1] > h)

    verdict = certify_by_bisection(a, b, evaluate, proven, initial_step=scenario.resolution)
    if blocked is not None:
        verdict = [v or ("passes through an obstacle (in collision)" if hit else "") for v, hit in zip(verdict, blocked)]
    return verdict


def segments_hit_boxes(a: np.ndarray, b: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Whether each segment ``a[s] → b[s]`` (``[S, 3]``) meets any closed axis-aligned box
    ``boxes [B, 6]`` (centre, half-sizes): the exact slab test (Kay & Kajiya 1986)."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    d = (b - a)[:, None, :]                                    # [S, 1, 3]
    lo = boxes[None, :, :3] - boxes[None, :, 3:] - a[:, None, :]  # box bounds relative to a, [S, B, 3]
    hi = boxes[None, :, :3] + boxes[None, :, 3:] - a[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        t_lo, t_hi = lo / d, hi / d
    t_near, t_far = np.minimum(t_lo, t_hi), np.maximum(t_lo, t_hi)
    parallel = d == 0                                          # inside the slab for all t, or never
    inside = (lo <= 0) & (hi >= 0)
    t_near = np.where(parallel, np.where(inside, -np.inf, np.inf), t_near)
    t_far = np.where(parallel, np.where(inside, np.inf, -np.inf), t_far)
    enter = np.maximum(t_near.max(axis=2), 0.0)
    leave = np.minimum(t_far.min(axis=2), 1.0)
    return np.any(enter <= leave, axis=1)
