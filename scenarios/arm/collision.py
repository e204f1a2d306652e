"""A compiled, conservative sphere model of an arm and its scene, the fast path of every
collision query (numba; a state costs about a microsecond).

Each geometry link carries *outer* spheres whose union contains its collision shape as pybullet
collides it, and *inner* spheres inside the shape (:mod:`cmpbench.scenarios.arm.spheres` proves
both). Obstacles are boxes, exactly: static ones, and *hinged* ones (a door panel) whose angle
about a vertical hinge is the polar angle of the tool centre point about it, clamped to
``[0, θ_max]``. Forward kinematics of the link frames runs in the same kernel
(:class:`cmpbench.scenarios.arm.chain.Chain`).

Per state and per checked pair (a link and an obstacle, or one of the self-collision pairs the
exact checker tests):

* no outer sphere meets the other side ⇒ the pair is free;
* an inner sphere overlaps it by more than ``DEPTH`` ⇒ the pair collides (pybullet reports any
  real penetration of this depth);
* otherwise the pair is in the *band* and the state is left to the exact checker.

So ``classify`` never contradicts the exact checker; only band states need it. ``distances``
is the outer model's distance, a lower bound of the exact one wherever the exact one is ≥ 0
(the union holds the shape; ≤ 0 where the shapes touch).

Every per-link test first compares the link's bounding sphere, so links far from an obstacle
cost one sphere–box test.
"""
from __future__ import annotations

import math

import numba
import numpy as np

FREE, COLLIDING, BAND, OUT_OF_BOUNDS = 0, 1, 2, 3
#: Outer spheres per cluster: a link's spheres are ordered along its long axis and tested in
#: runs of this many behind one ball around them.
GROUP = 12
#: Inner-sphere overlap (m) taken as proof of a collision (pybullet's contact test has µm noise).
DEPTH = 1e-4
#: Growth of the hulls in the separating-axis test (m): pybullet's collision margin (1 mm) and
#: rounding, and the 0.04 mm by which a 64-gon misses a cylinder.
HULL_PAD = 0.0015
#: Depth (m) of a hull vertex inside a box taken as proof of a collision.
VERTEX_DEPTH = 0.002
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
def _separated(rot, pos, link, box, hverts, hstart, dirs, hsup):
    """Separating-axis proof that the link's hull grown by ``HULL_PAD`` misses the box: along the
    box's axes (hull vertices projected) or the link's directions (precomputed supports)."""
    if hstart[link] == hstart[link + 1]:
        return False
    dx, dy, dz = pos[link, 0] - box[0], pos[link, 1] - box[1], pos[link, 2] - box[2]
    for k in range(3):
        bx, by, bz = box[3 + k], box[6 + k], box[9 + k]                  # box axis k (world)
        ux = rot[link, 0, 0] * bx + rot[link, 1, 0] * by + rot[link, 2, 0] * bz  # in the link frame
        uy = rot[link, 0, 1] * bx + rot[link, 1, 1] * by + rot[link, 2, 1] * bz
        uz = rot[link, 0, 2] * bx + rot[link, 1, 2] * by + rot[link, 2, 2] * bz
        off = bx * dx + by * dy + bz * dz
        lo, hi = 1e300, -1e300
        for v in range(hstart[link], hstart[link + 1]):
            t = ux * hverts[v, 0] + uy * hverts[v, 1] + uz * hverts[v, 2]
            lo, hi = min(lo, t), max(hi, t)
        if lo + off > box[12 + k] + HULL_PAD or hi + off < -box[12 + k] - HULL_PAD:
            return True
    for d in range(dirs.shape[0]):
        ux = rot[link, 0, 0] * dirs[d, 0] + rot[link, 0, 1] * dirs[d, 1] + rot[link, 0, 2] * dirs[d, 2]
        uy = rot[link, 1, 0] * dirs[d, 0] + rot[link, 1, 1] * dirs[d, 1] + rot[link, 1, 2] * dirs[d, 2]
        uz = rot[link, 2, 0] * dirs[d, 0] + rot[link, 2, 1] * dirs[d, 1] + rot[link, 2, 2] * dirs[d, 2]
        reach = 0.0                                                       # the box's support along u
        for k in range(3):
            reach += box[12 + k] * abs(ux * box[3 + k] + uy * box[6 + k] + uz * box[9 + k])
        # link ⊂ {u·x ≤ h(g) + u·p}; box ⊂ {u·x ≥ u·c − reach}
        if hsup[link, d] + ux * dx + uy * dy + uz * dz + HULL_PAD < -reach:
            return True
    return False


@numba.njit(cache=True)
def _pairs_separated(rot, pos, a, b, hverts, hstart, dirs, hsup):
    """Separating-axis proof that two links' hulls, each grown by ``HULL_PAD``, are apart: along
    the directions of the link with more hull vertices (its supports), against the vertices of
    the other."""
    if hstart[a + 1] - hstart[a] < hstart[b + 1] - hstart[b]:
        a, b = b, a
    if hstart[b] == hstart[b + 1] or hsup[a, 0] == -np.inf:
        return False
    for d in range(dirs.shape[0]):
        ux = rot[a, 0, 0] * dirs[d, 0] + rot[a, 0, 1] * dirs[d, 1] + rot[a, 0, 2] * dirs[d, 2]
        uy = rot[a, 1, 0] * dirs[d, 0] + rot[a, 1, 1] * dirs[d, 1] + rot[a, 1, 2] * dirs[d, 2]
        uz = rot[a, 2, 0] * dirs[d, 0] + rot[a, 2, 1] * dirs[d, 1] + rot[a, 2, 2] * dirs[d, 2]
        top = hsup[a, d] + ux * pos[a, 0] + uy * pos[a, 1] + uz * pos[a, 2] + 2.0 * HULL_PAD
        wx = rot[b, 0, 0] * ux + rot[b, 1, 0] * uy + rot[b, 2, 0] * uz       # u in b's frame
        wy = rot[b, 0, 1] * ux + rot[b, 1, 1] * uy + rot[b, 2, 1] * uz
        wz = rot[b, 0, 2] * ux + rot[b, 1, 2] * uy + rot[b, 2, 2] * uz
        low = 1e300
        base = ux * pos[b, 0] + uy * pos[b, 1] + uz * pos[b, 2] - top
        for v in range(hstart[b], hstart[b + 1]):
            t = wx * hverts[v, 0] + wy * hverts[v, 1] + wz * hverts[v, 2] + base
            if t < low:
                low = t
                if low <= 0.0:
                    break
        if low > 0.0:
            return True
    return False


@numba.njit(cache=True)
def _vertex_in_balls(rot, pos, a, b, hverts, hstart, ic, isph, istart):
    """Whether a hull vertex of one link lies ``VERTEX_DEPTH`` deep in an inner sphere of the
    other (inner centres ``ic`` already posed)."""
    p = np.empty(3)
    for first, second in ((a, b), (b, a)):
        for v in range(hstart[first], hstart[first + 1]):
            _world(rot, pos, first, hverts[v], p)
            for s in range(istart[second], istart[second + 1]):
                if (p[0] - ic[s, 0]) ** 2 + (p[1] - ic[s, 1]) ** 2 + (p[2] - ic[s, 2]) ** 2 \
                        < (isph[s, 3] - VERTEX_DEPTH) ** 2 and isph[s, 3] > VERTEX_DEPTH:
                    return True
    return False


@numba.njit(cache=True)
def _vertex_inside(rot, pos, link, box, hverts, hstart):
    """Whether a hull vertex lies ``VERTEX_DEPTH`` deep inside the box (pybullet's shape holds
    the hull up to the rounding of primitive corners by its margin, which that depth covers)."""
    p = np.empty(3)
    for v in range(hstart[link], hstart[link + 1]):
        _world(rot, pos, link, hverts[v], p)
        if _box_sd(p, box) < -VERTEX_DEPTH:
            return True
    return False


@numba.njit(cache=True)
def _gap(p, r, q, t):
    return math.sqrt((p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 + (p[2] - q[2]) ** 2) - r - t


@numba.njit(cache=True)
def _clusters(rot, pos, cb, start, link, out, done):
    """World centres of the link's cluster balls (at each cluster's first index)."""
    if done[link]:
        return
    for g in range(start[link], start[link + 1], GROUP):
        _world(rot, pos, link, cb[g], out[g])
    done[link] = True


@numba.njit(cache=True)
def _centres(rot, pos, sph, start, link, out, done):
    if done[link]:
        return
    for s in range(start[link], start[link + 1]):
        _world(rot, pos, link, sph[s], out[s])
    done[link] = True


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
def _state(q, mode, cap, jparent, jorigin, jaxis, lparent, loffset, lbound, osph, cb, ostart, isph, istart,
           boxes, box_mask, hinged, hinged_mask, pairs, hverts, hstart, dirs, hsup, out):
    """mode 0: return FREE / COLLIDING / BAND. mode 1: ``out[0]`` = outer distance to the static
    boxes and between the pairs, ``out[1]`` = to the hinged boxes, each capped at ``cap``."""
    n_l = lparent.shape[0]
    rot, pos = np.empty((n_l, 3, 3)), np.empty((n_l, 3))
    _poses(q, jparent, jorigin, jaxis, lparent, loffset, rot, pos)
    bc = np.empty((n_l, 3))
    for link in range(n_l):
        _world(rot, pos, link, lbound[link], bc[link])
    oc, ic, cc = np.empty((osph.shape[0], 3)), np.empty((isph.shape[0], 3)), np.empty((osph.shape[0], 3))
    odone, idone, cdone = np.zeros(n_l, np.bool_), np.zeros(n_l, np.bool_), np.zeros(n_l, np.bool_)
    n_b, n_h = boxes.shape[0], hinged.shape[0]
    allb = np.empty((n_b + n_h, 15))
    allb[:n_b] = boxes
    for h in range(n_h):
        _hinged_box(hinged, h, rot, pos, allb[n_b + h])
    code = FREE
    best = np.array([cap, cap])
    for link in range(n_l):
        if ostart[link] == ostart[link + 1]:
            continue
        for b in range(n_b + n_h):
            if (b < n_b and not box_mask[link, b]) or (b >= n_b and not hinged_mask[link, b - n_b]):
                continue
            slot = 0 if b < n_b else 1
            box = allb[b]
            d = _box_sd(bc[link], box) - lbound[link, 3]
            if mode == 0:
                if d > 0.0:
                    continue
                _clusters(rot, pos, cb, ostart, link, cc, cdone)
                free = True
                for g in range(ostart[link], ostart[link + 1], GROUP):
                    if _box_sd(cc[g], box) - cb[g, 3] > 0.0:
                        continue
                    _centres(rot, pos, osph, ostart, link, oc, odone)
                    for s in range(g, min(g + GROUP, ostart[link + 1])):
                        if _box_sd(oc[s], box) - osph[s, 3] <= 0.0:
                            free = False
                            break
                    if not free:
                        break
                if free and _outside_hull(box, rot, pos, link, dirs, hsup):    # the box is not inside the link
                    continue
                if _separated(rot, pos, link, box, hverts, hstart, dirs, hsup):
                    continue
                _centres(rot, pos, isph, istart, link, ic, idone)
                for s in range(istart[link], istart[link + 1]):
                    if _box_sd(ic[s], box) - isph[s, 3] < -DEPTH:
                        return COLLIDING
                if _vertex_inside(rot, pos, link, box, hverts, hstart):
                    return COLLIDING
                code = BAND
            else:
                if d >= best[slot]:
                    continue
                _clusters(rot, pos, cb, ostart, link, cc, cdone)
                for g in range(ostart[link], ostart[link + 1], GROUP):
                    if _box_sd(cc[g], box) - cb[g, 3] >= best[slot]:
                        continue
                    _centres(rot, pos, osph, ostart, link, oc, odone)
                    for s in range(g, min(g + GROUP, ostart[link + 1])):
                        d = _box_sd(oc[s], box) - osph[s, 3]
                        if d < best[slot]:
                            best[slot] = d
                if best[slot] > 0.0 and not _outside_hull(box, rot, pos, link, dirs, hsup):
                    best[slot] = 0.0            # nesting not ruled out: no bound
    for k in range(pairs.shape[0]):
        a, b = pairs[k, 0], pairs[k, 1]
        dab = math.sqrt((bc[a, 0] - bc[b, 0]) ** 2 + (bc[a, 1] - bc[b, 1]) ** 2 + (bc[a, 2] - bc[b, 2]) ** 2) \
            - lbound[a, 3] - lbound[b, 3]
        if mode == 0:
            if dab > 0.0:
                continue
        elif dab >= best[0]:
            continue
        _clusters(rot, pos, cb, ostart, a, cc, cdone)
        _clusters(rot, pos, cb, ostart, b, cc, cdone)
        _centres(rot, pos, osph, ostart, a, oc, odone)
        _centres(rot, pos, osph, ostart, b, oc, odone)
        free = True
        for g in range(ostart[a], ostart[a + 1], GROUP):
            limit = 0.0 if mode == 0 else best[0]
            if _gap(cc[g], cb[g, 3], bc[b], lbound[b, 3]) > limit:
                continue
            for h in range(ostart[b], ostart[b + 1], GROUP):
                limit = 0.0 if mode == 0 else best[0]
                if _gap(cc[g], cb[g, 3], cc[h], cb[h, 3]) > limit:
                    continue
                for s in range(g, min(g + GROUP, ostart[a + 1])):
                    for t in range(h, min(h + GROUP, ostart[b + 1])):
                        d = _gap(oc[s], osph[s, 3], oc[t], osph[t, 3])
                        if mode == 0:
                            if d <= 0.0:
                                free = False
                                break
                        elif d < best[0]:
                            best[0] = d
                    if mode == 0 and not free:
                        break
                if mode == 0 and not free:
                    break
            if mode == 0 and not free:
                break
        if free or (mode == 1 and best[0] > 0.0):
            _centres(rot, pos, isph, istart, a, ic, idone)
            _centres(rot, pos, isph, istart, b, ic, idone)
            if not (_outside_hull(ic[istart[a]], rot, pos, b, dirs, hsup)
                    and _outside_hull(ic[istart[b]], rot, pos, a, dirs, hsup)):
                if mode == 0:
                    free = False                 # one link may hold the other: undecided
                else:
                    best[0] = 0.0
        if mode == 1 or free:
            continue
        if _pairs_separated(rot, pos, a, b, hverts, hstart, dirs, hsup):
            continue
        _centres(rot, pos, isph, istart, a, ic, idone)
        _centres(rot, pos, isph, istart, b, ic, idone)
        for s in range(istart[a], istart[a + 1]):
            if _gap(ic[s], isph[s, 3], bc[b], lbound[b, 3]) >= -DEPTH:
                continue
            for t in range(istart[b], istart[b + 1]):
                d = math.sqrt((ic[s, 0] - ic[t, 0]) ** 2 + (ic[s, 1] - ic[t, 1]) ** 2 + (ic[s, 2] - ic[t, 2]) ** 2) \
                    - isph[s, 3] - isph[t, 3]
                if d < -DEPTH:
                    return COLLIDING
        if _vertex_in_balls(rot, pos, a, b, hverts, hstart, ic, isph, istart):
            return COLLIDING
        code = BAND
    out[0], out[1] = best[0], best[1]
    return code


@numba.njit(cache=True)
def classify_batch(qs, lo, hi, jparent, jorigin, jaxis, lparent, loffset, lbound, osph, cb, ostart, isph, istart,
                   boxes, box_mask, hinged, hinged_mask, pairs, hverts, hstart, dirs, hsup):
    """``[N] int8``: FREE, COLLIDING, BAND or OUT_OF_BOUNDS per state of ``qs [N, J]``."""
    n = qs.shape[0]
    codes = np.empty(n, np.int8)
    out = np.empty(2)
    for i in range(n):
        inside = True
        for j in range(qs.shape[1]):
            if not (lo[j] <= qs[i, j] <= hi[j]):
                inside = False
        if not inside:
            codes[i] = OUT_OF_BOUNDS
            continue
        codes[i] = _state(qs[i], 0, 0.0, jparent, jorigin, jaxis, lparent, loffset, lbound, osph, cb, ostart, isph,
                          istart, boxes, box_mask, hinged, hinged_mask, pairs, hverts, hstart, dirs, hsup, out)
    return codes


@numba.njit(cache=True)
def distances_batch(qs, cap, jparent, jorigin, jaxis, lparent, loffset, lbound, osph, cb, ostart, isph, istart,
                    boxes, box_mask, hinged, hinged_mask, pairs, hverts, hstart, dirs, hsup):
    """``[N, 2]``: the outer model's distance to the static boxes and link pairs, and to the hinged
    boxes, capped at ``cap``."""
    n = qs.shape[0]
    res = np.empty((n, 2))
    for i in range(n):
        _state(qs[i], 1, cap, jparent, jorigin, jaxis, lparent, loffset, lbound, osph, cb, ostart, isph, istart,
               boxes, box_mask, hinged, hinged_mask, pairs, hverts, hstart, dirs, hsup, res[i])
    return res


class SphereModel:
    """The kernels bound to one robot and scene.

    ``chain``: :class:`cmpbench.scenarios.arm.chain.Chain`; ``links``: ``{name: (outer [K, 4],
    inner [K, 4])}`` in link frames (a link with no spheres, e.g. the tool centre point, is a
    frame only); ``boxes``: static ``(centre [3], rotation [3, 3], half [3])``; ``static_links``:
    the links tested against them; ``hinged``: ``(hinge [2], φ₀, θ_max, centre at θ = 0 relative
    to the hinge [2], centre z, half [3], tcp link name)`` per hinged box, tested against every
    link; ``pairs``: the self-collision pairs (link names)."""

    def __init__(self, chain, links: dict, boxes, static_links, hinged, pairs, hulls: dict) -> None:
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
        self.cb = np.zeros_like(self.osph)       # cluster balls, at each run's first index
        for i in range(len(self.names)):
            lo, hi = self.ostart[i], self.ostart[i + 1]
            o = self.osph[lo:hi]
            if len(o) > 1:                        # order along the principal axis
                axis = np.linalg.svd(o[:, :3] - o[:, :3].mean(0))[2][0]
                self.osph[lo:hi] = o[np.argsort(o[:, :3] @ axis)]
            for g in range(lo, hi, GROUP):
                run = self.osph[g:min(g + GROUP, hi)]
                c = (run[:, :3].min(0) + run[:, :3].max(0)) / 2
                self.cb[g] = (*c, (np.linalg.norm(run[:, :3] - c, axis=1) + run[:, 3]).max() + 1e-9)
        self.isph, self.istart = pack(1)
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
        verts = [np.asarray(hulls[n], float).reshape(-1, 3) if n in hulls else np.zeros((0, 3)) for n in self.names]
        self.hverts = np.ascontiguousarray(np.concatenate(verts))
        self.hstart = np.concatenate([[0], np.cumsum([len(v) for v in verts])]).astype(np.int64)
        self.dirs = DIRECTIONS
        self.hsup = np.stack([(v @ DIRECTIONS.T).max(0) if len(v) else np.full(len(DIRECTIONS), -np.inf)
                              for v in verts])
        self._args = (self.jparent, self.jorigin, self.jaxis, self.lparent, self.loffset, self.lbound, self.osph,
                      self.cb, self.ostart, self.isph, self.istart, self.boxes, self.box_mask, self.hinged, self.hinged_mask,
                      self.pairs, self.hverts, self.hstart, self.dirs, self.hsup)
        self._free_lo, self._free_hi = np.full(chain.parent.shape[0], -np.inf), np.full(chain.parent.shape[0], np.inf)
        q = np.zeros((2, chain.parent.shape[0]))
        frozen = q.copy()
        frozen.flags.writeable = False              # OMPL hands states over read-only: compile both now
        for x in (q, frozen):
            self.classify(x)
            self.distances(x, 1.0)

    def classify(self, q: np.ndarray, lo: np.ndarray | None = None, hi: np.ndarray | None = None) -> np.ndarray:
        """``[N] int8`` codes (FREE, COLLIDING, BAND, OUT_OF_BOUNDS) for ``q [N, J]``."""
        return classify_batch(q, self._free_lo if lo is None else lo, self._free_hi if hi is None else hi, *self._args)

    def distances(self, q: np.ndarray, cap: float) -> np.ndarray:
        """``[N, 2]``: outer-model distance to the static boxes and link pairs, and to the hinged boxes."""
        return distances_batch(q, float(cap), *self._args)
