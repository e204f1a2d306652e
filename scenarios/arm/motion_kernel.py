"""The certified motion check of an arm, compiled end to end (numba): the bisection of
:func:`cmpbench.certify.certify_by_bisection` (samples at a first spacing, pieces proven from their
ends' values, the rest bisected, level by level, with its caps) over the bounds of
:mod:`cmpbench.scenarios.arm.motion` — the sphere model's distances, the link sweep radii, the tips'
motion, the task's ``d_M`` and motion bound, the hinged obstacles' swing — in one call per batch of
segments. pybullet, the judge's geometry, is called back (:func:`numba.objmode`) only for a state
the sphere model leaves in its band and for a piece the model cannot prove but pybullet's bounds
could (:func:`_in_exact`). Each piece gets the verdict the Python certifier gave it — proven by
the model, or else by pybullet's bounds, else bisected — decided more cheaply: a piece the
model's lower bounds on pybullet's distances prove, pybullet would; one the model proves on both
halves is proven either way (:func:`certify`'s look-ahead), so pybullet is asked only for the rest.

Per state one row of values (:func:`layout` names the columns); per segment the verdict
(:data:`PROVEN`, :data:`INVALID` at ``fail_t`` for ``fail_reason``, :data:`UNCERTIFIABLE`).
"""
from __future__ import annotations

import math

import numba
import numpy as np

from cmpbench.scenarios.arm import collision, packed, task_kernels
from cmpbench.scenarios.arm.kinematics import frames

PROVEN, INVALID, UNCERTIFIABLE = 0, 1, 2
VALID, OUT_OF_BOUNDS, IN_COLLISION, OFF_MANIFOLD = 0, 1, 2, 3
#: Python callbacks for pybullet (the certifier that runs the kernel pushes itself here).
CALLBACKS: list = []


def _exact_bounds(q: np.ndarray) -> np.ndarray:
    return CALLBACKS[-1].exact_bounds(q)


def _exact_free(q: np.ndarray) -> bool:
    return CALLBACKS[-1].exact_free(q)


@numba.njit(cache=True)
def layout(n_j, n_t, n_m, n_split):
    """Start of each column range of a state's row — exact (pybullet's bounds: static and pairs,
    each moving obstacle, each subtree and the pairs), d_m, radii (per joint), tip radii (per tip and
    joint), states (``(ρ, θ)`` per moving obstacle), sphere (the model's bounds: static and pairs,
    moving, per slot), then for each sphere bound the model's estimates of pybullet's distance
    (other pairs, box against box) and a lower bound on it
    (:func:`cmpbench.scenarios.arm.collision._distances`) — and the row's width."""
    exact = 0
    d_m = exact + 1 + n_m + n_split
    radii = d_m + 1
    tip = radii + n_j
    states = tip + n_t * n_j
    sphere = states + 2 * n_m
    estimate = sphere + 2 + n_split
    below = estimate + 2 * (2 + n_split)
    return exact, d_m, radii, tip, states, sphere, estimate, below, below + 2 + n_split


@numba.njit(cache=True)
def unpack(cf, ci):
    """The certifier's arrays (:attr:`cmpbench.scenarios.arm.motion.MotionCertifier.buffers`)."""
    return (packed.f2(cf, ci, 0), packed.f1(cf, ci, 1), packed.f1(cf, ci, 2), packed.f1(cf, ci, 3),
            packed.f1(cf, ci, 4), packed.f2(cf, ci, 5), packed.f2(cf, ci, 6), packed.f2(cf, ci, 7),
            packed.f2(cf, ci, 8), packed.i1(cf, ci, 9), packed.f1(cf, ci, 10), packed.i2(cf, ci, 11),
            packed.f2(cf, ci, 12), packed.f2(cf, ci, 13), packed.f1(cf, ci, 14))


@numba.njit(cache=True)
def _evaluate(q, row, m, w, c, origins, axes, tips):
    """Fill ``row`` for state ``q``; returns its reason code (VALID, OUT_OF_BOUNDS, …)."""
    chain, params, lo, hi, radius, tip_radius, moves_tip, after, groups, link_joint, link_reach, distal, movers, \
        coef, scal = c
    kind, tol, n_split = int(scal[0]), scal[1], int(scal[2])
    n_j, n_t, n_m = q.shape[0], tip_radius.shape[0], movers.shape[0]
    exact, d_m, radii, tip, states, sphere, estimate, below, width = layout(n_j, n_t, n_m, n_split)
    frames(q, chain, origins, axes, tips)
    row[d_m] = task_kernels.distance(kind, params, chain, q, tips, tol)
    for i in range(n_j):
        span = 0.0
        for k in range(link_joint.shape[0]):
            if distal[i, k]:
                o = origins[link_joint[k]]
                d = math.sqrt((o[0] - origins[i, 0]) ** 2 + (o[1] - origins[i, 1]) ** 2 + (o[2] - origins[i, 2]) ** 2)
                span = max(span, d + link_reach[k])
        row[radii + i] = span
        for t in range(n_t):
            p = tips[t]
            d = math.sqrt((p[0, 3] - origins[i, 0]) ** 2 + (p[1, 3] - origins[i, 1]) ** 2 + (p[2, 3] - origins[i, 2]) ** 2)
            row[tip + t * n_j + i] = d * moves_tip[t, i]
    row[exact:d_m] = np.nan                       # pybullet's: computed when a piece needs them
    out, boxes = row[sphere:estimate], estimate + 2 + n_split
    collision._distances(q, scal[7], scal[8], m, w, out, row[estimate:boxes], row[boxes:below], row[below:width])
    for k in range(n_m):
        p = tips[int(movers[k, 5])]
        dx, dy = p[0, 3] - movers[k, 0], p[1, 3] - movers[k, 1]
        row[states + 2 * k] = math.sqrt(dx * dx + dy * dy)
        row[states + 2 * k + 1] = (math.atan2(dy, dx) - movers[k, 2] + math.pi) % (2 * math.pi) - math.pi
    for j in range(n_j):
        if not (q[j] >= lo[j] and q[j] <= hi[j]):
            row[exact:d_m] = -np.inf
            row[sphere:width] = -np.inf
            return OUT_OF_BOUNDS
    if not (out[0] > collision.EPS - collision.SLACK and out[1] > collision.EPS - collision.SLACK):
        # (a bound this far from contact proves the state free: the band's exact test would)
        code = collision._classify(q, m, w)
        if code == collision.COLLIDING or (code == collision.BAND and not band_free(q)):
            return IN_COLLISION
    return OFF_MANIFOLD if row[d_m] > tol else VALID


@numba.njit(cache=True)
def _swing(movers, k, va, vb, move, states):
    """How far hinged box ``k`` can move on a piece whose tip ``movers[k, 5]`` moves ``move``
    (:meth:`cmpbench.scenarios.arm.obstacles.HingedPanel.motion`)."""
    rho_min = (va[states + 2 * k] + vb[states + 2 * k] - move) / 2
    swing = move / rho_min if rho_min > 0 else np.inf
    if max(abs(va[states + 2 * k + 1]), abs(vb[states + 2 * k + 1])) + swing < math.pi:
        return movers[k, 4] * min(swing, movers[k, 3])
    return np.inf


@numba.njit(cache=True)
def _proven(qa, qb, va, vb, spheres, c, dq, distal_r, robot_r, move, turn):
    """Whether the piece ``qa → qb`` (rows ``va``, ``vb``) is proven on the sphere model's bounds
    (``spheres``) or on the exact columns (:class:`cmpbench.scenarios.arm.motion.MotionCertifier`'s
    proof; the rest are scratch)."""
    chain, params, lo, hi, radius, tip_radius, moves_tip, after, groups, link_joint, link_reach, distal, movers, \
        coef, scal = c
    tol, n_split, excess = scal[1], int(scal[2]), scal[3]
    n_j, n_t, n_m = qa.shape[0], tip_radius.shape[0], movers.shape[0]
    exact, d_m, radii, tip, states, sphere, estimate, below, width = layout(n_j, n_t, n_m, n_split)
    grow = excess if spheres else 0.0
    for j in range(n_j):
        dq[j] = abs(qb[j] - qa[j])
    delta = 0.0
    for i in range(n_j):
        d, g = 0.0, 0.0
        for j in range(n_j):
            d += dq[j] * after[i, j] * radius[j]
            g += dq[j] * after[i, j] * (radius[j] + grow)
        distal_r[i] = d
        robot_r[i] = min(min(va[radii + i], vb[radii + i]) + grow + (g if grow else d), radius[i] + grow)
        delta += dq[i] * robot_r[i]
    for t in range(n_t):
        mv, tn = 0.0, 0.0
        for i in range(n_j):
            r = min(min(va[tip + t * n_j + i], vb[tip + t * n_j + i]) + distal_r[i], tip_radius[t, i]) * moves_tip[t, i]
            mv += dq[i] * r
            tn += dq[i] * moves_tip[t, i]
        move[t], turn[t] = mv, tn
    col = sphere if spheres else exact
    free = va[col] + vb[col] > delta
    if n_split:               # each subtree clear of the obstacles by its own motion, the pairs by δ
        s = sphere + 2 if spheres else exact + 1 + n_m
        each = va[s + n_split - 1] + vb[s + n_split - 1] > delta
        for g in range(n_split - 1):
            own = 0.0
            for i in range(n_j):
                own += dq[i] * robot_r[i] * groups[g, i]
            each = each and va[s + g] + vb[s + g] > own
        free = free or each
    if n_m:
        worst = 0.0
        for k in range(n_m):
            motion = _swing(movers, k, va, vb, move[int(movers[k, 5])], states)
            worst = max(worst, motion)
            if not spheres and not va[col + 1 + k] + vb[col + 1 + k] > delta + motion:
                free = False
        if spheres and not va[col + 1] + vb[col + 1] > delta + worst:   # the model's nearest moving obstacle
            free = False
    x0, x1 = 0.0, 0.0                 # the task's motion bound: hypot(c₀ · x, c₁ · x), x = (move, turn)
    for t in range(n_t):
        x0 += coef[0, t] * move[t]
        x1 += coef[1, t] * move[t]
    for t in range(n_t):
        x0 += coef[0, n_t + t] * turn[t]
        x1 += coef[1, n_t + t] * turn[t]
    return free and (va[d_m] + vb[d_m] + math.hypot(x0, x1)) / 2 <= tol


@numba.njit(cache=True)
def _in_exact(v, out, c, hope):
    """The row ``v`` with its exact columns replaced from the sphere model's: with ``hope``, by the
    most pybullet's bounds could be — the model's estimates of pybullet's distance plus how far
    pybullet's GJK can overshoot them (:data:`cmpbench.scenarios.arm.motion.ROUNDING_ABOVE`), infinite
    where the model's bound is capped (it says nothing there), so that asking pybullet only where
    this proves a piece asks it wherever it could prove one; else by the least they can be — the
    model's lower bound on every pair's distance as pybullet reports it, and pybullet's own cap
    (``PROBE``), so that a piece this proves pybullet would prove."""
    scal = c[14]
    n_split, cap, cap_moving, above, relative, probe = int(scal[2]), scal[7], scal[8], scal[9], scal[10], scal[11]
    boxes_above = scal[12]
    n_j, n_t, n_m = c[4].shape[0], c[5].shape[0], c[12].shape[0]
    exact, d_m, radii, tip, states, sphere, estimate, below, width = layout(n_j, n_t, n_m, n_split)
    out[:] = v
    for k in range(n_m):
        out[exact + 1 + k] = np.inf if hope else min(v[below + 1], probe)   # the model's: the nearest of them
    for k in range(2 + n_split):
        if k == 1 and (n_m != 1 or not hope):    # the model's moving column bounds each only for one
            continue
        col = exact + (k if k < 2 else 1 + n_m + k - 2)
        if hope:
            e, eb = v[estimate + k], v[estimate + 2 + n_split + k]
            most = min(e + above + relative * max(e, 0.0), eb + boxes_above + relative * max(eb, 0.0))
            out[col] = np.inf if v[sphere + k] >= (cap_moving if k == 1 else cap) else most
        else:
            out[col] = min(v[below + k], probe)


@numba.njit(cache=True)
def band_free(q):
    """pybullet's verdict on a state in the sphere model's band (a call back)."""
    with numba.objmode(free="boolean"):
        free = _exact_free(q)
    return free


@numba.njit(cache=True)
def fill_exact(q, v, n_exact):
    """pybullet's bounds into ``v[:n_exact]`` unless there already (a call back)."""
    if np.isnan(v[0]):
        with numba.objmode(row="float64[:]"):
            row = _exact_bounds(q)
        v[:n_exact] = row


@numba.njit(cache=True)
def certify(a, b, fb, ib, sf, si, cf, ci, verdict, fail_t, fail_reason, fail_dm):
    """Certify the segments ``a[s] → b[s]`` (``[S, J]``) into ``verdict``, ``fail_t``,
    ``fail_reason`` and ``fail_dm`` (``[S]`` each): the sphere model's buffers ``fb … si``, the
    certifier's ``cf, ci``. Returns how many states were evaluated."""
    m = collision.unpack(fb, ib)
    w = collision.scratch(sf, si, m[9])
    c = unpack(cf, ci)
    radius, tip_radius, movers, scal = c[4], c[5], c[12], c[14]
    n_split, step, max_pieces, max_depth = int(scal[2]), scal[4], int(scal[5]), int(scal[6])
    n_seg, n_j = a.shape
    n_t, n_m = tip_radius.shape[0], movers.shape[0]
    n_exact = 1 + n_m + n_split
    width = layout(n_j, n_t, n_m, n_split)[8]
    d_m = layout(n_j, n_t, n_m, n_split)[1]
    origins, axes, tips = np.empty((n_j, 3)), np.empty((n_j, 3)), np.empty((n_t, 4, 4))
    dq, distal_r, robot_r = np.empty(n_j), np.empty(n_j), np.empty(n_j)
    move, turn, hope_a, hope_b = np.empty(n_t), np.empty(n_t), np.empty(width), np.empty(width)
    # the first samples: ceil(δ(b − a) / step) pieces per segment
    first = np.empty(n_seg, np.int64)
    n_first = 0
    for s in range(n_seg):
        norm = 0.0
        for j in range(n_j):
            norm += abs(b[s, j] - a[s, j]) * radius[j]
        first[s] = max(1, int(math.ceil(norm / step))) if norm / step < 1e9 else 1    # NaN: out of bounds at t = 0
        n_first += first[s] + 1
    cap = 4 * n_first + 64
    qs, rows, reason = np.empty((cap, n_j)), np.empty((cap, width)), np.empty(cap, np.int64)
    p_seg, p_t0, p_t1 = np.empty(n_first, np.int64), np.empty(n_first), np.empty(n_first)
    p_i0, p_i1, p_im = np.empty(n_first, np.int64), np.empty(n_first, np.int64), np.full(n_first, -1, np.int64)
    ahead_seg, ahead_i0, ahead_i1 = np.empty(n_first, np.int64), np.empty(n_first, np.int64), np.empty(n_first, np.int64)
    verdict[:] = PROVEN
    n, n_p = 0, 0
    for s in range(n_seg):
        best = -1
        for k in range(first[s] + 1):
            t = k / first[s]
            for j in range(n_j):
                qs[n, j] = a[s, j] + t * (b[s, j] - a[s, j])
            reason[n] = _evaluate(qs[n], rows[n], m, w, c, origins, axes, tips)
            if reason[n] != VALID and best < 0:
                best = n
                fail_t[s], fail_reason[s], fail_dm[s] = t, reason[n], rows[n, d_m]
            if k:
                p_seg[n_p], p_t0[n_p], p_t1[n_p], p_i0[n_p], p_i1[n_p] = s, (k - 1) / first[s], t, n - 1, n
                n_p += 1
            n += 1
        if best >= 0:
            verdict[s] = INVALID
    count = np.zeros(n_seg, np.int64)
    for depth in range(max_depth + 1):
        if n + n_p > qs.shape[0]:        # room for this level's look-ahead midpoints
            size = 2 * (n + n_p)
            qs, rows, reason = _grown(qs, size), _grown(rows, size), _grown(reason, size)
        if n_p > ahead_seg.shape[0]:
            ahead_seg, ahead_i0, ahead_i1 = _grown(ahead_seg, n_p), _grown(ahead_i0, n_p), _grown(ahead_i1, n_p)
        keep, n_ahead = 0, 0
        for p in range(n_p):              # the open pieces of segments still open, unless proven now
            s = p_seg[p]
            if verdict[s] != PROVEN:
                continue
            i0, i1, im = p_i0[p], p_i1[p], p_im[p]
            qa, qb, va, vb = qs[i0], qs[i1], rows[i0], rows[i1]
            if _proven(qa, qb, va, vb, True, c, dq, distal_r, robot_r, move, turn):
                continue
            _in_exact(va, hope_a, c, False)      # the model's lower bounds on pybullet's: what they prove it would
            _in_exact(vb, hope_b, c, False)
            if _proven(qa, qb, hope_a, hope_b, False, c, dq, distal_r, robot_r, move, turn):
                continue
            _in_exact(va, hope_a, c, True)
            _in_exact(vb, hope_b, c, True)
            if _proven(qa, qb, hope_a, hope_b, False, c, dq, distal_r, robot_r, move, turn):
                if depth < max_depth:
                    # pybullet could prove it, but first the model one level down: where it proves
                    # both halves, the piece is proven whatever pybullet would say (had pybullet
                    # failed, the halves were next, and the model proves them)
                    if im < 0:
                        t = (p_t0[p] + p_t1[p]) / 2
                        for j in range(n_j):
                            qs[n, j] = a[s, j] + t * (b[s, j] - a[s, j])
                        reason[n] = _evaluate(qs[n], rows[n], m, w, c, origins, axes, tips)
                        im, n = n, n + 1
                    if reason[im] == VALID and _proven(qa, qs[im], va, rows[im], True, c, dq, distal_r, robot_r, move, turn) \
                            and _proven(qs[im], qb, rows[im], vb, True, c, dq, distal_r, robot_r, move, turn):
                        ahead_seg[n_ahead], ahead_i0[n_ahead], ahead_i1[n_ahead] = s, i0, i1
                        n_ahead += 1
                        continue
                fill_exact(qa, va, n_exact)
                fill_exact(qb, vb, n_exact)
                if _proven(qa, qb, va, vb, False, c, dq, distal_r, robot_r, move, turn):
                    continue
            p_seg[keep], p_t0[keep], p_t1[keep], p_i0[keep], p_i1[keep], p_im[keep] = s, p_t0[p], p_t1[p], i0, i1, im
            keep += 1
        n_p = keep
        count[:] = 0
        for p in range(n_p):
            count[p_seg[p]] += 1
        for k in range(n_ahead):          # the pieces the look-ahead proved count as open where pybullet would fail
            count[ahead_seg[k]] += 1
        for k in range(n_ahead):          # them: ask it where that decides whether the segment is stuck
            s = ahead_seg[k]
            if count[s] > max_pieces // 2:
                qa, qb, va, vb = qs[ahead_i0[k]], qs[ahead_i1[k]], rows[ahead_i0[k]], rows[ahead_i1[k]]
                fill_exact(qa, va, n_exact)
                fill_exact(qb, vb, n_exact)
                if _proven(qa, qb, va, vb, False, c, dq, distal_r, robot_r, move, turn):
                    count[s] -= 1
        if not n_p:
            break
        keep = 0
        for p in range(n_p):
            s = p_seg[p]
            if count[s] > max_pieces // 2 or depth == max_depth:
                verdict[s] = UNCERTIFIABLE
                continue
            p_seg[keep], p_t0[keep], p_t1[keep], p_i0[keep], p_i1[keep], p_im[keep] = s, p_t0[p], p_t1[p], p_i0[p], \
                p_i1[p], p_im[p]
            keep += 1
        n_p = keep
        if not n_p:
            break
        if n + n_p > qs.shape[0]:        # room for this level's midpoints
            size = 2 * (n + n_p)
            qs, rows, reason = _grown(qs, size), _grown(rows, size), _grown(reason, size)
        if 2 * n_p > p_seg.shape[0]:
            size = 4 * n_p
            p_seg, p_t0, p_t1, p_i0, p_i1, p_im = _grown(p_seg, size), _grown(p_t0, size), _grown(p_t1, size), \
                _grown(p_i0, size), _grown(p_i1, size), _grown(p_im, size)
        for p in range(n_p):             # bisect: the midpoint (evaluated now, or by the look-ahead), then each half
            s, t, im = p_seg[p], (p_t0[p] + p_t1[p]) / 2, p_im[p]
            if im < 0:
                for j in range(n_j):
                    qs[n, j] = a[s, j] + t * (b[s, j] - a[s, j])
                reason[n] = _evaluate(qs[n], rows[n], m, w, c, origins, axes, tips)
                im, n = n, n + 1
            if reason[im] != VALID and verdict[s] == PROVEN:
                fail_t[s], fail_reason[s], fail_dm[s] = t, reason[im], rows[im, d_m]
                verdict[s] = -1          # failed at this level: the smallest t of its midpoints wins
            elif reason[im] != VALID and verdict[s] == -1 and t < fail_t[s]:
                fail_t[s], fail_reason[s], fail_dm[s] = t, reason[im], rows[im, d_m]
            p_seg[n_p + p], p_t0[n_p + p], p_t1[n_p + p], p_i0[n_p + p], p_i1[n_p + p] = s, t, p_t1[p], im, p_i1[p]
            p_t1[p], p_i1[p] = t, im
            p_im[p], p_im[n_p + p] = -1, -1
        for s in range(n_seg):
            if verdict[s] == -1:
                verdict[s] = INVALID
        n_p *= 2
    return n


@numba.njit(cache=True)
def _grown(x, size):
    out = np.empty((size,) + x.shape[1:], x.dtype)
    out[:x.shape[0]] = x
    return out


@numba.njit(cache=True)
def tip_motion(qa, qb, fb, ib, sf, si, cf, ci):
    """``(turn, move, δ)`` of each piece ``qa[p] → qb[p]``: the bounds on each tip's rotation and
    displacement ``[P, T]`` and on the robot's motion ``[P]`` the proof uses (pybullet's geometry,
    no sphere growth) — what the tests hold against finite motions."""
    m = collision.unpack(fb, ib)
    w = collision.scratch(sf, si, m[9])
    c = unpack(cf, ci)
    n_j, n_t, n_m, n_split = qa.shape[1], c[5].shape[0], c[12].shape[0], int(c[14][2])
    width = layout(n_j, n_t, n_m, n_split)[8]
    origins, axes, tips = np.empty((n_j, 3)), np.empty((n_j, 3)), np.empty((n_t, 4, 4))
    dq, distal_r, robot_r = np.empty(n_j), np.empty(n_j), np.empty(n_j)
    va, vb = np.empty(width), np.empty(width)
    turn, move, delta = np.empty((qa.shape[0], n_t)), np.empty((qa.shape[0], n_t)), np.empty(qa.shape[0])
    for p in range(qa.shape[0]):
        _evaluate(qa[p], va, m, w, c, origins, axes, tips)
        _evaluate(qb[p], vb, m, w, c, origins, axes, tips)
        _proven(qa[p], qb[p], va, vb, False, c, dq, distal_r, robot_r, move[p], turn[p])
        delta[p] = (dq * robot_r).sum()
    return turn, move, delta
