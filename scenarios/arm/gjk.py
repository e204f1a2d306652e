"""Gilbert–Johnson–Keerthi distance between the convex cores of the compiled collision model
(Gilbert, Johnson & Keerthi, IEEE J. Robotics and Automation 1988): a link's hull against another
link's or a box's, with supports found by hill climbing on the hull's edge graph. Bounds, not
estimates: ``lower`` is a support-plane bound and ``upper`` the norm of a point of the Minkowski
difference, so the caller (:mod:`cmpbench.scenarios.arm.collision`) can decide at any precision.
"""
from __future__ import annotations

import math

import numba


@numba.njit(cache=True)
def _support_link(rot, pos, link, verts, nstart, nbr, seeds, cube, sharp, start, dx, dy, dz, out):
    """The vertex of the link's core farthest along the world direction ``d`` (written to
    ``out``, world), by hill climbing on the hull's edge graph from vertex ``start`` (< 0: from
    ``seeds``, per octant and main axis of the direction): a linear
    function on a convex polytope has no local maximum on its graph that is not global, so the
    walk ends at the maximum. ``sharp``: the core grown by the link's ``cube`` (a box link's
    margin along its axes: the sharp box). Returns the vertex (the next call's start)."""
    lx = rot[link, 0, 0] * dx + rot[link, 1, 0] * dy + rot[link, 2, 0] * dz
    ly = rot[link, 0, 1] * dx + rot[link, 1, 1] * dy + rot[link, 2, 1] * dz
    lz = rot[link, 0, 2] * dx + rot[link, 1, 2] * dy + rot[link, 2, 2] * dz
    v = start
    if v < 0:                  # start at the vertex precomputed for the direction's octant and main axis
        axis = 0 if abs(lx) >= abs(ly) and abs(lx) >= abs(lz) else (1 if abs(ly) >= abs(lz) else 2)
        v = seeds[link, (lx < 0.0) * 4 + (ly < 0.0) * 2 + (lz < 0.0), axis]
    best = lx * verts[v, 0] + ly * verts[v, 1] + lz * verts[v, 2]
    moved = True
    while moved:
        moved = False
        for k in range(nstart[v], nstart[v + 1]):
            u = nbr[k]
            t = lx * verts[u, 0] + ly * verts[u, 1] + lz * verts[u, 2]
            if t > best:
                best, v, moved = t, u, True
    x, y, z = verts[v, 0], verts[v, 1], verts[v, 2]
    if sharp:
        for k in range(3):
            sgn = 1.0 if lx * cube[link, k, 0] + ly * cube[link, k, 1] + lz * cube[link, k, 2] >= 0.0 else -1.0
            x, y, z = x + sgn * cube[link, k, 0], y + sgn * cube[link, k, 1], z + sgn * cube[link, k, 2]
    for k in range(3):
        out[k] = rot[link, k, 0] * x + rot[link, k, 1] * y + rot[link, k, 2] * z + pos[link, k]
    return v


@numba.njit(cache=True)
def _support_box(box, margin, dx, dy, dz, out):
    """The corner of the box's core (half extents less ``margin``) farthest along ``d``."""
    out[0], out[1], out[2] = box[0], box[1], box[2]
    for k in range(3):
        ax, ay, az = box[3 + k], box[6 + k], box[9 + k]
        h = box[12 + k] - margin
        if ax * dx + ay * dy + az * dz < 0.0:
            h = -h
        out[0] += h * ax
        out[1] += h * ay
        out[2] += h * az


@numba.njit(cache=True)
def _det3(a00, a01, a02, a10, a11, a12, a20, a21, a22):
    return a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20) + a02 * (a10 * a21 - a11 * a20)


@numba.njit(cache=True)
def closest_on_simplex(w, n, tmp, e):
    """Reduce the simplex ``w[:n]`` to the smallest face holding its point nearest the origin
    (every face whose affine nearest point lies strictly inside it is a candidate; single points
    always are, so the minimum over candidates is the nearest point of the simplex). Returns the
    new size; the point and its squared norm are left in ``tmp``. ``e`` is scratch."""
    best, best_mask = 1e300, 1
    bx, by, bz = 0.0, 0.0, 0.0
    for mask in range(1, 1 << n):
        o, k = -1, 0
        for i in range(n):
            if mask & (1 << i):
                if o < 0:
                    o = i
                else:
                    e[k, 0], e[k, 1], e[k, 2] = w[i, 0] - w[o, 0], w[i, 1] - w[o, 1], w[i, 2] - w[o, 2]
                    k += 1
        cx, cy, cz = w[o, 0], w[o, 1], w[o, 2]
        if k > 0:
            # edges e_j from w[o]; the affine nearest point: (EᵀE) μ = −Eᵀ w[o]
            g00 = e[0, 0] * e[0, 0] + e[0, 1] * e[0, 1] + e[0, 2] * e[0, 2]
            r0 = -(e[0, 0] * cx + e[0, 1] * cy + e[0, 2] * cz)
            m0 = m1 = m2 = 0.0
            if k == 1:
                if g00 <= 1e-30:
                    continue
                m0 = r0 / g00
            else:
                g01 = e[0, 0] * e[1, 0] + e[0, 1] * e[1, 1] + e[0, 2] * e[1, 2]
                g11 = e[1, 0] * e[1, 0] + e[1, 1] * e[1, 1] + e[1, 2] * e[1, 2]
                r1 = -(e[1, 0] * cx + e[1, 1] * cy + e[1, 2] * cz)
                if k == 2:
                    det = g00 * g11 - g01 * g01
                    if det <= 1e-14 * g00 * g11 or det <= 1e-60:
                        continue
                    m0 = (r0 * g11 - g01 * r1) / det
                    m1 = (g00 * r1 - g01 * r0) / det
                else:
                    g02 = e[0, 0] * e[2, 0] + e[0, 1] * e[2, 1] + e[0, 2] * e[2, 2]
                    g12 = e[1, 0] * e[2, 0] + e[1, 1] * e[2, 1] + e[1, 2] * e[2, 2]
                    g22 = e[2, 0] * e[2, 0] + e[2, 1] * e[2, 1] + e[2, 2] * e[2, 2]
                    r2 = -(e[2, 0] * cx + e[2, 1] * cy + e[2, 2] * cz)
                    det = _det3(g00, g01, g02, g01, g11, g12, g02, g12, g22)
                    if det <= 1e-14 * g00 * g11 * g22 or det <= 1e-90:
                        continue
                    m0 = _det3(r0, g01, g02, r1, g11, g12, r2, g12, g22) / det
                    m1 = _det3(g00, r0, g02, g01, r1, g12, g02, r2, g22) / det
                    m2 = _det3(g00, g01, r0, g01, g11, r1, g02, g12, r2) / det
            if m0 + m1 + m2 >= 1.0 or m0 <= 0.0 or (k > 1 and m1 <= 0.0) or (k > 2 and m2 <= 0.0):
                continue
            # only the face's own edges: the rows of ``e`` beyond ``k`` are stale or unset scratch,
            # and 0 · NaN would discard the candidate (the same sums as before where they are finite)
            dx, dy, dz = m0 * e[0, 0], m0 * e[0, 1], m0 * e[0, 2]
            if k > 1:
                dx, dy, dz = dx + m1 * e[1, 0], dy + m1 * e[1, 1], dz + m1 * e[1, 2]
            if k > 2:
                dx, dy, dz = dx + m2 * e[2, 0], dy + m2 * e[2, 1], dz + m2 * e[2, 2]
            cx, cy, cz = cx + dx, cy + dy, cz + dz
        nn = cx * cx + cy * cy + cz * cz
        if nn < best:
            best, best_mask, bx, by, bz = nn, mask, cx, cy, cz
    k = 0
    for i in range(n):
        if best_mask & (1 << i):
            w[k, 0], w[k, 1], w[k, 2] = w[i, 0], w[i, 1], w[i, 2]
            k += 1
    tmp[0], tmp[1], tmp[2], tmp[3] = bx, by, bz, best
    return k


@numba.njit(cache=True)
def gjk(rot, pos, a, b, box, verts, nstart, nbr, seeds, cube, sharp, margin, stop_below, stop_above, tol, scratch):
    """Gilbert–Johnson–Keerthi distance between link ``a``'s core and link ``b``'s core (``b ≥
    0``) or the core of ``box`` (``b < 0``): ``(lower, upper)`` bounds on it. ``upper`` is the
    norm of a point of the Minkowski difference, ``lower`` the support bound ``v·w / ‖v‖`` (no
    point of the difference is nearer the origin than the plane through its support ``w``
    normal to ``v``); both are exact up to rounding. Stops once ``upper < stop_below``,
    ``lower > stop_above`` or ``upper − lower ≤ tol``. ``sharp``: between the sharp boxes (a box
    link's core grown by its cube, the whole box) instead. ``scratch``: ``[10, 4]``."""
    w, e, tmp = scratch[0:4], scratch[4:7], scratch[7]
    pa, pb = scratch[8], scratch[9]
    # start along the centres' difference
    cx, cy, cz = pos[a, 0] - (pos[b, 0] if b >= 0 else box[0]), pos[a, 1] - (pos[b, 1] if b >= 0 else box[1]), \
        pos[a, 2] - (pos[b, 2] if b >= 0 else box[2])
    if cx * cx + cy * cy + cz * cz < 1e-24:
        cx = 1.0
    n = 0
    vx, vy, vz = cx, cy, cz
    lower, upper = 0.0, 1e300
    sa, sb = -1, -1
    for it in range(128):
        sa = _support_link(rot, pos, a, verts, nstart, nbr, seeds, cube, sharp, sa, -vx, -vy, -vz, pa)
        if b >= 0:
            sb = _support_link(rot, pos, b, verts, nstart, nbr, seeds, cube, sharp, sb, vx, vy, vz, pb)
        else:
            _support_box(box, 0.0 if sharp else margin, vx, vy, vz, pb)
        wx, wy, wz = pa[0] - pb[0], pa[1] - pb[1], pa[2] - pb[2]
        vv = vx * vx + vy * vy + vz * vz
        if n > 0:
            vw = vx * wx + vy * wy + vz * wz
            norm = math.sqrt(vv)
            if vw / norm > lower:
                lower = vw / norm
            if lower > stop_above or upper - lower <= tol or vv - vw <= 1e-13 * vv:
                break
        w[n, 0], w[n, 1], w[n, 2] = wx, wy, wz
        n = closest_on_simplex(w, n + 1, tmp, e)
        if tmp[3] >= vv and n > 0 and it > 0:       # no progress: converged up to rounding
            break
        vx, vy, vz = tmp[0], tmp[1], tmp[2]
        upper = min(upper, math.sqrt(tmp[3]))
        if n == 4 or tmp[3] < 1e-24:                 # the origin is in the difference: the cores meet
            return 0.0, 0.0
        if upper < stop_below or upper - lower <= tol:
            break
    return lower, upper
