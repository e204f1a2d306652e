"""A compiled, conservative model of an arm and its scene, the fast path of every collision
query (numba; a few microseconds per state).

Each geometry link carries *outer* spheres whose union contains the surface of its collision
shape as pybullet collides it, and *inner* spheres inside it (:mod:`cmpbench.scenarios.arm.spheres`
proves both), and its *core*: the vertices pybullet itself collides (a mesh's hull, a box shrunk
by Bullet's margin), which Bullet grows by its collision margin. Obstacles are boxes, exactly:
static ones, and *hinged* ones (a door panel) whose angle about a vertical hinge is the polar
angle of the tool centre point about it, clamped to ``[0, θ_max]``. Forward kinematics of the
link frames runs in the same kernel (:class:`cmpbench.scenarios.arm.chain.Chain`).

Per state and per checked pair (a link and an obstacle, or one of the self-collision pairs the
exact checker tests):

* the link's bounding ball, then its ``COARSE`` balls (each holding a run of outer spheres),
  miss the other side, and neither holds the other ⇒ the pair is free;
* one of its largest inner spheres overlaps the other side by more than ``DEPTH`` ⇒ it collides;
* otherwise an exact test decides: Gilbert–Johnson–Keerthi on the cores (Gilbert, Johnson &
  Keerthi, IEEE J. Robotics and Automation 1988) brackets their distance; pybullet's shapes
  touch when it is at most twice the margin, and between two boxes Bullet's contact test takes
  the boxes sharp, so there the sharp boxes' distance decides freedom. A pair within ``EPS`` of
  contact is in the *band* and the state is left to the exact checker.

So ``classify`` never contradicts the exact checker, and hardly any state needs it.
``distances`` is the exact test's lower bound less ``SLACK``: below the exact checker's distance
wherever that is ≥ 0, ≤ 0 where the shapes touch.
"""
from __future__ import annotations

import math

import numba
import numpy as np

FREE, COLLIDING, BAND, OUT_OF_BOUNDS = 0, 1, 2, 3
#: Coarse balls per link: its outer spheres, ordered along its long axis, in this many runs, each
#: held by one ball; the first, cheap test of every pair.
COARSE = 4
#: Inner-sphere overlap (m) taken as proof of a collision (pybullet's contact test has µm noise).
DEPTH = 1e-4
#: Growth of the hulls in the nesting test (m): the shapes' margin (1 mm) and rounding, and the
#: 0.04 mm by which a 64-gon misses a cylinder.
HULL_PAD = 0.0015
#: Half-width (m) of the undecided band of the exact test around contact: the exact checker's
#: own rounding near contact is far below it, and only states this close to contact go to it.
EPS = 2e-5
#: Subtracted from the exact distance bounds (m): the exact checker's float slack (10 µm) and ours.
SLACK = 2e-5
#: Precision (m) to which distances are computed (their lower bound is used).
DISTANCE_TOL = 1e-6
#: Bullet's collision margin (m): meshes collide as their hull grown by it; primitives keep
#: their size, with edges rounded by it (a core shrunk by it, grown by it).
MARGIN = 0.001
#: Directions of the links' outer polytopes (link frames): the axes and 64 Fibonacci directions, ±.
_HALF = np.concatenate([np.eye(3), np.stack([np.sqrt(1 - (1 - (2 * np.arange(64) + 1) / 64) ** 2)
                                             * np.cos(np.pi * (1 + 5 ** 0.5) * (np.arange(64) + 0.5)),
                                             np.sqrt(1 - (1 - (2 * np.arange(64) + 1) / 64) ** 2)
                                             * np.sin(np.pi * (1 + 5 ** 0.5) * (np.arange(64) + 0.5)),
                                             1 - (2 * np.arange(64) + 1) / 64], axis=1)])
DIRECTIONS = np.ascontiguousarray(np.concatenate([_HALF, -_HALF]))


@numba.njit(cache=True)
def _poses(q, jparent, jorigin, jaxis, lparent, loffset, rot, pos):
    """World rotation ``rot [L, 3, 3]`` and position ``pos [L, 3]`` of every link frame."""
    n_j = jparent.shape[0]
    t = np.empty((n_j, 4, 4))
    m = np.empty((4, 4))
    for j in range(n_j):
        p = jparent[j]
        for r in range(4):
            for c in range(4):
                if p >= 0:
                    m[r, c] = t[p, r, 0] * jorigin[j, 0, c] + t[p, r, 1] * jorigin[j, 1, c] + \
                              t[p, r, 2] * jorigin[j, 2, c] + t[p, r, 3] * jorigin[j, 3, c]
                else:
                    m[r, c] = jorigin[j, r, c]
        x, y, z = jaxis[j, 0], jaxis[j, 1], jaxis[j, 2]
        c_, s_ = math.cos(q[j]), math.sin(q[j])
        v = 1.0 - c_
        rr = ((c_ + x * x * v, x * y * v - z * s_, x * z * v + y * s_),
              (y * x * v + z * s_, c_ + y * y * v, y * z * v - x * s_),
              (z * x * v - y * s_, z * y * v + x * s_, c_ + z * z * v))
        for r in range(4):
            for c in range(3):
                t[j, r, c] = m[r, 0] * rr[0][c] + m[r, 1] * rr[1][c] + m[r, 2] * rr[2][c]
            t[j, r, 3] = m[r, 3]
    for link in range(lparent.shape[0]):
        p = lparent[link]
        for r in range(3):
            for c in range(4):
                if p >= 0:
                    val = t[p, r, 0] * loffset[link, 0, c] + t[p, r, 1] * loffset[link, 1, c] + \
                          t[p, r, 2] * loffset[link, 2, c] + t[p, r, 3] * loffset[link, 3, c]
                else:
                    val = loffset[link, r, c]
                if c < 3:
                    rot[link, r, c] = val
                else:
                    pos[link, r] = val


@numba.njit(cache=True)
def _world(rot, pos, link, local, out):
    for k in range(3):
        out[k] = rot[link, k, 0] * local[0] + rot[link, k, 1] * local[1] + rot[link, k, 2] * local[2] + pos[link, k]


@numba.njit(cache=True)
def _box_sd(p, box):
    """Signed distance from point ``p`` to the box ``(centre 3, rotation 9 row-major, half 3)``."""
    dx, dy, dz = p[0] - box[0], p[1] - box[1], p[2] - box[2]
    out2, inside = 0.0, -1e300
    for k in range(3):
        loc = box[3 + k] * dx + box[6 + k] * dy + box[9 + k] * dz      # Rᵀ (p − c)
        e = abs(loc) - box[12 + k]
        if e > 0.0:
            out2 += e * e
        if e > inside:
            inside = e
    return math.sqrt(out2) if out2 > 0.0 else inside


@numba.njit(cache=True)
def _outside_hull(p, rot, pos, link, dirs, hsup):
    """Whether the point ``p`` (world; the first three entries) is outside the link's outer
    polytope ``{x : g·x ≤ h(g)}`` over the directions ``dirs`` (``hsup`` = the hull's supports),
    which holds the hull. A link with no hull data is never proven outside."""
    if hsup.shape[1] == 0 or hsup[link, 0] == -np.inf:
        return False
    dx, dy, dz = p[0] - pos[link, 0], p[1] - pos[link, 1], p[2] - pos[link, 2]
    lx = rot[link, 0, 0] * dx + rot[link, 1, 0] * dy + rot[link, 2, 0] * dz
    ly = rot[link, 0, 1] * dx + rot[link, 1, 1] * dy + rot[link, 2, 1] * dz
    lz = rot[link, 0, 2] * dx + rot[link, 1, 2] * dy + rot[link, 2, 2] * dz
    for d in range(dirs.shape[0]):
        if dirs[d, 0] * lx + dirs[d, 1] * ly + dirs[d, 2] * lz > hsup[link, d] + HULL_PAD:
            return True
    return False


@numba.njit(cache=True)
def _gap(p, r, q, t):
    return math.sqrt((p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 + (p[2] - q[2]) ** 2) - r - t


@numba.njit(cache=True)
def _hinged_box(hinged, h, rot, pos, box):
    """Pose of hinged box ``h``: ``[hx, hy, φ₀, θ_max, lx, ly, cz, half (3), tcp link]``."""
    p = hinged[h]
    tcp = int(p[10])
    x = math.atan2(pos[tcp, 1] - p[1], pos[tcp, 0] - p[0]) - p[2] + math.pi
    theta = x - 2.0 * math.pi * math.floor(x / (2.0 * math.pi)) - math.pi
    theta = min(max(theta, 0.0), p[3])
    c, s = math.cos(theta), math.sin(theta)
    box[0], box[1], box[2] = p[0] + c * p[4] - s * p[5], p[1] + s * p[4] + c * p[5], p[6]
    box[3], box[4], box[5], box[6], box[7], box[8], box[9], box[10], box[11] = c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0
    box[12], box[13], box[14] = p[7], p[8], p[9]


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
def _closest_on_simplex(w, n, tmp, e):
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
def _gjk(rot, pos, a, b, box, verts, nstart, nbr, seeds, cube, sharp, margin, stop_below, stop_above, tol, scratch):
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
        n = _closest_on_simplex(w, n + 1, tmp, e)
        if tmp[3] >= vv and n > 0 and it > 0:       # no progress: converged up to rounding
            break
        vx, vy, vz = tmp[0], tmp[1], tmp[2]
        upper = min(upper, math.sqrt(tmp[3]))
        if n == 4 or tmp[3] < 1e-24:                 # the origin is in the difference: the cores meet
            return 0.0, 0.0
        if upper < stop_below or upper - lower <= tol:
            break
    return lower, upper


@numba.njit(cache=True)
def _near_box(wc, coarse, link, box):
    """Lower bound on the distance from the link's surface to the box: its coarse balls'."""
    d = 1e300
    for c in range(coarse.shape[1]):
        d = min(d, _box_sd(wc[link, c], box) - coarse[link, c, 3])
    return d


@numba.njit(cache=True)
def _near_pair(wc, coarse, a, b):
    """Lower bound on the distance between two links' surfaces: their coarse balls'."""
    d = 1e300
    for c in range(coarse.shape[1]):
        for e in range(coarse.shape[1]):
            d = min(d, _gap(wc[a, c], coarse[a, c, 3], wc[b, e], coarse[b, e, 3]))
    return d


@numba.njit(cache=True)
def _state(q, mode, cap, cap_hinged, jparent, jorigin, jaxis, lparent, loffset, lbound, coarse, deep, centroid,
           boxes, box_mask, hinged, hinged_mask, pairs, hverts, hstart, nstart, nbr, seeds, cube, lbox, dirs, hsup, margin,
           lslot, rot, pos, bc, wc, wd, wcent, allb, gs, bs, out):
    """mode 0: return FREE / COLLIDING / BAND. mode 1: ``out[0]`` = a lower bound on the exact
    checker's distance to the static boxes and between the pairs (capped at ``cap``), ``out[1]``
    = to the hinged boxes (capped at ``cap_hinged``) and, with several slots (``bs``), ``out[2:]``
    the bound of each slot: the static boxes' distance to the links of slot ``lslot[link]``,
    then, last, the pairs'. With one slot the pairs and the boxes share it, so each pruning
    limit is the least distance found so far. The rest are the model's arrays and per-batch scratch."""
    n_l = lparent.shape[0]
    _poses(q, jparent, jorigin, jaxis, lparent, loffset, rot, pos)
    for link in range(n_l):
        _world(rot, pos, link, lbound[link], bc[link])
        _world(rot, pos, link, centroid[link], wcent[link])
        for c in range(coarse.shape[1]):
            _world(rot, pos, link, coarse[link, c], wc[link, c])
            _world(rot, pos, link, deep[link, c], wd[link, c])
    n_b, n_h = boxes.shape[0], hinged.shape[0]
    for h in range(n_h):
        _hinged_box(hinged, h, rot, pos, allb[n_b + h])
    code = FREE
    for k in range(bs.shape[0]):
        bs[k] = cap
    pair_slot = bs.shape[0] - 1
    best1 = cap_hinged
    contact = 2.0 * margin                   # core distance at which the grown shapes touch
    for link in range(n_l):
        if hstart[link] == hstart[link + 1]:
            continue
        for b in range(n_b + n_h):
            if (b < n_b and not box_mask[link, b]) or (b >= n_b and not hinged_mask[link, b - n_b]):
                continue
            box = allb[b]
            limit = 0.0 if mode == 0 else (bs[lslot[link]] if b < n_b else best1)
            if _box_sd(bc[link], box) - lbound[link, 3] > limit:        # the ball holds the whole hull
                continue
            if _near_box(wc, coarse, link, box) > limit and _outside_hull(box, rot, pos, link, dirs, hsup):
                continue                     # the balls hold the surface, and the box is not inside the link
            if mode == 1:
                if lbox[link]:           # two boxes: the sharp boxes' distance is the smaller
                    lo, _ = _gjk(rot, pos, link, -1, box, hverts, nstart, nbr, seeds, cube, True, margin, -1.0,
                                 limit + SLACK, DISTANCE_TOL, gs)
                    lo += contact
                else:
                    lo, _ = _gjk(rot, pos, link, -1, box, hverts, nstart, nbr, seeds, cube, False, margin, -1.0,
                                 limit + contact + SLACK, DISTANCE_TOL, gs)
                if b < n_b:
                    bs[lslot[link]] = min(bs[lslot[link]], lo - contact - SLACK)
                else:
                    best1 = min(best1, lo - contact - SLACK)
                continue
            for c in range(deep.shape[1]):              # an inner sphere deep in the box
                if _box_sd(wd[link, c], box) - deep[link, c, 3] < -DEPTH:
                    return COLLIDING
            lo, hi = _gjk(rot, pos, link, -1, box, hverts, nstart, nbr, seeds, cube, False, margin, contact - EPS, contact + EPS,
                          0.5 * EPS, gs)
            if hi < contact - EPS:
                return COLLIDING
            if lo <= contact + EPS:
                code = BAND
            elif lbox[link]:             # two boxes: Bullet's contacts take the sharp boxes
                lo, _ = _gjk(rot, pos, link, -1, box, hverts, nstart, nbr, seeds, cube, True, margin, -1.0, EPS, 0.5 * EPS, gs)
                if lo <= EPS:
                    code = BAND
    for k in range(pairs.shape[0]):
        a, b = pairs[k, 0], pairs[k, 1]
        limit = 0.0 if mode == 0 else bs[pair_slot]
        if _gap(bc[a], lbound[a, 3], bc[b], lbound[b, 3]) > limit:
            continue
        if _near_pair(wc, coarse, a, b) > limit and _outside_hull(wcent[a], rot, pos, b, dirs, hsup) \
                and _outside_hull(wcent[b], rot, pos, a, dirs, hsup):   # neither link holds the other
            continue
        if mode == 1:
            lo, _ = _gjk(rot, pos, a, b, allb[0], hverts, nstart, nbr, seeds, cube, False, margin, -1.0, limit + contact + SLACK,
                         DISTANCE_TOL, gs)
            bs[pair_slot] = min(bs[pair_slot], lo - contact - SLACK)
            continue
        for c in range(deep.shape[1]):                  # inner spheres overlapping deeply
            for e in range(deep.shape[1]):
                if _gap(wd[a, c], deep[a, c, 3], wd[b, e], deep[b, e, 3]) < -DEPTH:
                    return COLLIDING
        lo, hi = _gjk(rot, pos, a, b, allb[0], hverts, nstart, nbr, seeds, cube, False, margin, contact - EPS, contact + EPS,
                      0.5 * EPS, gs)
        if hi < contact - EPS:
            return COLLIDING
        if lo <= contact + EPS:
            code = BAND
    out[0], out[1] = bs.min(), best1
    if out.shape[0] > 2:
        out[2:] = bs
    return code


@numba.njit(cache=True)
def _scratch(n_l, n_c, n_b, n_h, boxes, n_slots):
    """Per-batch scratch, zeroed: a kernel that read a cell before writing it would otherwise see
    whatever the allocator left there, and judge the same state differently from run to run."""
    allb = np.zeros((max(n_b + n_h, 1), 15))
    allb[:n_b] = boxes
    return np.zeros((n_l, 3, 3)), np.zeros((n_l, 3)), np.zeros((n_l, 3)), np.zeros((n_l, n_c, 3)), np.zeros((n_l, n_c, 3)), \
        np.zeros((n_l, 3)), \
        allb, np.zeros((10, 4)), np.zeros(n_slots)


@numba.njit(cache=True)
def classify_batch(qs, lo, hi, jparent, jorigin, jaxis, lparent, loffset, lbound, coarse, deep, centroid,
                   boxes, box_mask, hinged, hinged_mask, pairs, hverts, hstart, nstart, nbr, seeds, cube, lbox, dirs, hsup, margin,
                   lslot, n_slots):
    """``[N] int8``: FREE, COLLIDING, BAND or OUT_OF_BOUNDS per state of ``qs [N, J]``."""
    n = qs.shape[0]
    codes = np.empty(n, np.int8)
    out = np.empty(2)
    rot, pos, bc, wc, wd, wcent, allb, gs, bs = _scratch(lparent.shape[0], coarse.shape[1], boxes.shape[0],
                                                         hinged.shape[0], boxes, n_slots)
    for i in range(n):
        inside = True
        for j in range(qs.shape[1]):
            if not (lo[j] <= qs[i, j] <= hi[j]):
                inside = False
        if not inside:
            codes[i] = OUT_OF_BOUNDS
            continue
        codes[i] = _state(qs[i], 0, 0.0, 0.0, jparent, jorigin, jaxis, lparent, loffset, lbound, coarse,
                          deep, centroid, boxes, box_mask, hinged, hinged_mask, pairs, hverts, hstart, nstart, nbr, seeds, cube, lbox, dirs, hsup, margin,
                          lslot, rot, pos, bc, wc, wd, wcent, allb, gs, bs, out)
    return codes


@numba.njit(cache=True)
def distances_batch(qs, cap, cap_hinged, jparent, jorigin, jaxis, lparent, loffset, lbound, coarse, deep, centroid,
                    boxes, box_mask, hinged, hinged_mask, pairs, hverts, hstart, nstart, nbr, seeds, cube, lbox, dirs, hsup, margin,
                    lslot, n_slots):
    """``[N, 2]`` (one slot) or ``[N, 2 + n_slots]``: lower bounds on the exact checker's distance
    to the static boxes and link pairs, capped at ``cap``, to the hinged boxes, capped at
    ``cap_hinged``, and per slot (:func:`_state`)."""
    n = qs.shape[0]
    res = np.empty((n, 2 + (n_slots if n_slots > 1 else 0)))
    rot, pos, bc, wc, wd, wcent, allb, gs, bs = _scratch(lparent.shape[0], coarse.shape[1], boxes.shape[0],
                                                         hinged.shape[0], boxes, n_slots)
    for i in range(n):
        _state(qs[i], 1, cap, cap_hinged, jparent, jorigin, jaxis, lparent, loffset, lbound, coarse, deep, centroid,
               boxes, box_mask, hinged, hinged_mask, pairs, hverts, hstart, nstart, nbr, seeds, cube, lbox, dirs, hsup, margin,
               lslot, rot, pos, bc, wc, wd, wcent, allb, gs, bs, res[i])
    return res


class SphereModel:
    """The kernels bound to one robot and scene.

    ``chain``: :class:`cmpbench.scenarios.arm.chain.Chain`; ``links``: ``{name: (outer [K, 4],
    inner [K, 4])}`` in link frames (a link with no spheres, e.g. the tool centre point, is a
    frame only); ``boxes``: static ``(centre [3], rotation [3, 3], half [3])``; ``static_links``:
    the links tested against them; ``hinged``: ``(hinge [2], φ₀, θ_max, centre at θ = 0 relative
    to the hinge [2], centre z, half [3], tcp link name)`` per hinged box, tested against every
    link; ``pairs``: the self-collision pairs (link names); ``hulls``: ``{name: [V, 3]}``, each
    link's *core* as the exact checker collides it (the hull's vertices for a mesh; for a box the
    corners of the box shrunk by ``margin``), which it grows by ``margin``; obstacle boxes are
    given at full size and collide as their core shrunk by ``margin``, grown by it (Bullet's
    convention). ``box_links``: ``{name: rotation [3, 3]}`` of the links whose shape is a box
    (columns: its axes in the link frame): Bullet's contacts between two boxes take them sharp.
    ``groups``: ``{name: g}`` for a tree with several independently moving subtrees (two arms),
    ``g`` in ``0 … G − 1``: :meth:`distances` then also bounds each group's distance to the static
    boxes and the pairs' on their own, so a motion check can pay each group's motion against its
    own clearance (links not named join group 0)."""

    def __init__(self, chain, links: dict, boxes, static_links, hinged, pairs, hulls: dict,
                 margin: float = MARGIN, box_links: dict | None = None, groups: dict | None = None) -> None:
        self.margin = float(margin)
        self.names = list(links)
        index = {n: i for i, n in enumerate(self.names)}
        frames = [chain.frame(n) for n in self.names]
        self.lparent = np.array([k for k, _ in frames], dtype=np.int64)
        self.loffset = np.ascontiguousarray(np.stack([off for _, off in frames]))
        self.jparent, self.jorigin, self.jaxis = chain.parent.copy(), np.ascontiguousarray(chain.origin), chain.axis.copy()

        def pack(which):
            sph = [np.asarray(links[n][which], float).reshape(-1, 4) for n in self.names]
            start = np.concatenate([[0], np.cumsum([len(x) for x in sph])]).astype(np.int64)
            return np.ascontiguousarray(np.concatenate(sph)), start

        self.osph, self.ostart = pack(0)
        self.coarse = np.zeros((len(self.names), COARSE, 4))
        for i in range(len(self.names)):
            o = self.osph[self.ostart[i]:self.ostart[i + 1]]
            if len(o) > 1:                        # order along the principal axis
                o = o[np.argsort(o[:, :3] @ np.linalg.svd(o[:, :3] - o[:, :3].mean(0))[2][0])]
            runs = [r for r in np.array_split(o, COARSE) if len(r)]
            for c in range(COARSE if runs else 0):
                run = runs[min(c, len(runs) - 1)]
                centre = (run[:, :3].min(0) + run[:, :3].max(0)) / 2
                self.coarse[i, c] = (*centre, (np.linalg.norm(run[:, :3] - centre, axis=1) + run[:, 3]).max() + 1e-9)
        self.isph, self.istart = pack(1)
        self.deep = np.zeros((len(self.names), COARSE, 4))   # the largest inner sphere of each run
        for i in range(len(self.names)):
            inner = self.isph[self.istart[i]:self.istart[i + 1]]
            if len(inner) > 1:
                inner = inner[np.argsort(inner[:, :3] @ np.linalg.svd(inner[:, :3] - inner[:, :3].mean(0))[2][0])]
            runs = [r for r in np.array_split(inner, COARSE) if len(r)]
            for c in range(COARSE if runs else 0):
                run = runs[min(c, len(runs) - 1)]
                self.deep[i, c] = run[np.argmax(run[:, 3])]
        bound = np.zeros((len(self.names), 4))
        for i in range(len(self.names)):          # a ball around each link's outer spheres
            o = self.osph[self.ostart[i]:self.ostart[i + 1]]
            if len(o):
                c = (o[:, :3].min(0) + o[:, :3].max(0)) / 2
                bound[i] = (*c, (np.linalg.norm(o[:, :3] - c, axis=1) + o[:, 3]).max() + 1e-9)
        self.lbound = bound
        self.boxes = np.array([np.concatenate([c, np.asarray(r, float).reshape(9), h]) for c, r, h in boxes]).reshape(-1, 15)
        self.box_mask = np.zeros((len(self.names), len(self.boxes)), dtype=np.bool_)
        for n in static_links:
            self.box_mask[index[n]] = True
        self.hinged = np.array([[*h[0], h[1], h[2], *h[3], h[4], *h[5], index[h[6]]] for h in hinged],
                               dtype=np.float64).reshape(-1, 11)
        self.hinged_mask = np.ones((len(self.names), len(self.hinged)), dtype=np.bool_)
        self.pairs = np.array([[index[a], index[b]] for a, b in pairs], dtype=np.int64).reshape(-1, 2)
        verts, graphs = [], []
        for n in self.names:
            v, nbrs = _hull_graph(np.asarray(hulls[n], float).reshape(-1, 3) if n in hulls else np.zeros((0, 3)))
            graphs.append([np.asarray(x, np.int64) + sum(len(w) for w in verts) for x in nbrs])
            verts.append(v)
        self.hverts = np.ascontiguousarray(np.concatenate(verts))
        self.hstart = np.concatenate([[0], np.cumsum([len(v) for v in verts])]).astype(np.int64)
        flat = [x for g in graphs for x in g]
        self.nstart = np.concatenate([[0], np.cumsum([len(x) for x in flat])]).astype(np.int64)
        self.nbr = np.concatenate(flat + [np.zeros(0, np.int64)]).astype(np.int64)
        self.seeds = np.zeros((len(self.names), 8, 3), np.int64)   # hill-climbing starts
        for i in range(len(self.names)):
            v = self.hverts[self.hstart[i]:self.hstart[i + 1]]
            for o in range(8) if len(v) else ():
                signs = np.array([-1.0 if o & 4 else 1.0, -1.0 if o & 2 else 1.0, -1.0 if o & 1 else 1.0])
                for axis in range(3):
                    self.seeds[i, o, axis] = self.hstart[i] + np.argmax(v @ (signs * (1.0 + np.eye(3)[axis])))
        self.lbox = np.array([n in (box_links or {}) for n in self.names], dtype=np.bool_)
        self.cube = np.zeros((len(self.names), 3, 3))         # rows: a box link's axes times the margin
        for i, n in enumerate(self.names):
            if self.lbox[i]:
                self.cube[i] = self.margin * np.asarray(box_links[n], float).T
        self.dirs = DIRECTIONS
        self.hsup = np.stack([(v @ DIRECTIONS.T).max(0) if len(v) else np.full(len(DIRECTIONS), -np.inf)
                              for v in verts])
        self.centroid = np.stack([v.mean(0) if len(v) else np.zeros(3) for v in verts])   # inside each core
        self._args = (self.jparent, self.jorigin, self.jaxis, self.lparent, self.loffset, self.lbound, self.coarse,
                      self.deep, self.centroid, self.boxes, self.box_mask, self.hinged, self.hinged_mask,
                      self.pairs, self.hverts, self.hstart, self.nstart, self.nbr, self.seeds, self.cube, self.lbox, self.dirs, self.hsup, self.margin)
        n_groups = max(groups.values()) + 1 if groups else 1
        #: slots of :meth:`distances`' per-group columns: each group's, then the pairs' (one slot
        #: for everything when there is one group)
        self.n_slots = n_groups + 1 if n_groups > 1 else 1
        lslot = np.array([(groups or {}).get(n, 0) for n in self.names], dtype=np.int64)
        self._args += (lslot, self.n_slots)
        #: how far the shapes whose distance :meth:`distances` bounds reach beyond the cores' vertices
        #: (a sharp box's corner lies √3 margins out; 10 µm for the cores' float rounding)
        self.reach = math.sqrt(3.0) * self.margin + 1e-5
        self._free_lo, self._free_hi = np.full(chain.parent.shape[0], -np.inf), np.full(chain.parent.shape[0], np.inf)
        q = np.zeros((2, chain.parent.shape[0]))
        self.classify(q)                            # compile now (cached on disk)
        self.distances(q, 1.0)

    def classify(self, q: np.ndarray, lo: np.ndarray | None = None, hi: np.ndarray | None = None) -> np.ndarray:
        """``[N] int8`` codes (FREE, COLLIDING, BAND, OUT_OF_BOUNDS) for ``q [N, J]``."""
        lo = self._free_lo if lo is None else np.ascontiguousarray(lo, dtype=np.float64)
        hi = self._free_hi if hi is None else np.ascontiguousarray(hi, dtype=np.float64)
        return classify_batch(_writable(q), lo, hi, *self._args)

    def distances(self, q: np.ndarray, cap: float, cap_hinged: float | None = None) -> np.ndarray:
        """``[N, 2]``: lower bounds on the exact checker's distance to the static boxes and link
        pairs, capped at ``cap``, and to the hinged boxes, capped at ``cap_hinged`` (default
        ``cap``); ≤ 0 where the shapes touch. With ``groups``, ``[N, 2 + G + 1]``: then each
        group's distance to the static boxes and the pairs', each capped at ``cap``."""
        return distances_batch(_writable(q), float(cap), float(cap if cap_hinged is None else cap_hinged), *self._args)


def _hull_graph(points: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """The extreme points of ``points`` and each one's neighbours on the hull's edge graph (the
    support of a convex set is attained at its extreme points)."""
    from scipy.spatial import ConvexHull

    if len(points) < 4:
        return points, [np.delete(np.arange(len(points)), i) for i in range(len(points))]
    hull = ConvexHull(points)
    keep = hull.vertices
    new = np.full(len(points), -1)
    new[keep] = np.arange(len(keep))
    edges = {(int(new[a]), int(new[b])) for tri in hull.simplices for a in tri for b in tri if a != b}
    nbrs = [[] for _ in keep]
    for a, b in edges:
        nbrs[a].append(b)
    return points[keep], [np.array(sorted(x), np.int64) for x in nbrs]


def _writable(q: np.ndarray) -> np.ndarray:
    """``q`` as a C-contiguous float array numba has compiled for (OMPL hands states over
    read-only, which would be a second specialisation and its compile time)."""
    q = np.ascontiguousarray(q, dtype=np.float64)
    return q if q.flags.writeable else q.copy()
