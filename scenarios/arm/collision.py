"""A compiled, conservative model of an arm and its scene, the fast path of every collision
query (numba; about a microsecond per free state far from contact): its kernels. The model's
arrays are built by :class:`cmpbench.scenarios.arm.sphere_model.SphereModel` and handed over in two
flat buffers (:mod:`cmpbench.scenarios.arm.packed`).

Each geometry link carries *outer* spheres whose union contains the surface of its collision
shape as pybullet collides it, and *inner* spheres inside it (:mod:`cmpbench.scenarios.arm.spheres`
proves both), and its *core*: the vertices pybullet itself collides (a mesh's hull, a box shrunk
by Bullet's margin), which Bullet grows by its collision margin. Obstacles are boxes, exactly:
static ones, and *hinged* ones (a door panel) whose angle about a vertical hinge is the polar
angle of the tool centre point about it, clamped to ``[0, θ_max]``. Forward kinematics of the
link frames runs in the same kernel (:class:`cmpbench.scenarios.arm.chain.Chain`).

Per state and per checked pair (a link and an obstacle, or one of the self-collision pairs the
exact checker tests), cheapest first:

* the link's bounding ball, then its ``COARSE`` balls (each holding a run of outer spheres),
  miss the other side, and neither holds the other ⇒ the pair is free;
* one of its largest inner spheres overlaps the other side by more than ``DEPTH`` ⇒ it collides;
* the outer spheres of every run whose coarse ball is near miss the other side (and neither
  holds the other) ⇒ free; an inner sphere of a run near the other side overlaps it by more than
  ``DEPTH`` ⇒ it collides (each run's spheres are placed in the world only when a test needs them);
* otherwise, once every pair has had these tests (so a state colliding somewhere stops before
  any exact test), an exact test decides: Gilbert–Johnson–Keerthi on the cores
  (:mod:`cmpbench.scenarios.arm.gjk`) brackets their distance; pybullet's shapes touch when it is at
  most twice the margin, and between two boxes Bullet's contact test takes the boxes sharp, so
  there the sharp boxes' distance decides freedom. A pair within ``EPS`` of contact is in the
  *band* and the state is left to the exact checker.

So ``classify`` never contradicts the exact checker, and hardly any state needs it.
``distances`` is the exact test's lower bound less ``SLACK``: below the exact checker's distance
wherever that is ≥ 0, ≤ 0 where the shapes touch. It visits the pairs in a fixed order, each
against the least distance found so far in its slot (a sphere bound that proves a pair farther
than that, with room for ``SLACK`` and ``DISTANCE_TOL``, spares its exact test), so the value is
the minimum over the pairs' exact tests whatever the sphere levels spare.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from cmpbench.scenarios.arm import packed
from cmpbench.scenarios.arm.gjk import gjk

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
#: Subtracted from the exact distance bounds (m): the slack the motion check takes off pybullet's
#: distances (10 µm) and 1 µm for this model's own (its bounds are exact to ``DISTANCE_TOL``), so
#: the model's bound stays below pybullet's, whose GJK only ever overestimates (on 8 000 free
#: states within 2 mm of contact of the four arm scenarios it lay exactly 10 µm above the model's
#: bound with 20 µm here): whatever the model proves, pybullet's bounds would.
SLACK = 1.1e-5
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
#: The model's arrays, in the order :class:`~cmpbench.scenarios.arm.sphere_model.SphereModel` packs them.
FIELDS = ("jparent", "jorigin", "jaxis", "lparent", "loffset", "lbound", "coarse", "deep", "centroid", "boxes",
          "box_mask", "hinged", "hinged_mask", "pairs", "hverts", "hstart", "nstart", "nbr", "seeds", "cube", "lbox",
          "dirs", "hsup", "hout", "osph", "orun", "isph", "irun", "ibound", "lslot", "margin", "n_slots")


@numba.njit(cache=True)
def unpack(fb, ib):
    """The model's arrays (:data:`FIELDS`) as views of its two buffers."""
    return (packed.i1(fb, ib, 0), packed.f3(fb, ib, 1), packed.f2(fb, ib, 2), packed.i1(fb, ib, 3),
            packed.f3(fb, ib, 4), packed.f2(fb, ib, 5), packed.f3(fb, ib, 6), packed.f3(fb, ib, 7),
            packed.f2(fb, ib, 8), packed.f2(fb, ib, 9), packed.i2(fb, ib, 10), packed.f2(fb, ib, 11),
            packed.i2(fb, ib, 12), packed.i2(fb, ib, 13), packed.f2(fb, ib, 14), packed.i1(fb, ib, 15),
            packed.i1(fb, ib, 16), packed.i1(fb, ib, 17), packed.i3(fb, ib, 18), packed.f3(fb, ib, 19),
            packed.i1(fb, ib, 20), packed.f2(fb, ib, 21), packed.f2(fb, ib, 22), packed.f1(fb, ib, 23),
            packed.f2(fb, ib, 24), packed.i3(fb, ib, 25), packed.f2(fb, ib, 26), packed.i3(fb, ib, 27),
            packed.f3(fb, ib, 28), packed.i1(fb, ib, 29), packed.scalar(fb, ib, 30), int(packed.scalar(fb, ib, 31)))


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
def _outside_hull(p, rot, pos, link, dirs, hsup, hout):
    """Whether the point ``p`` (world; the first three entries) is outside the link's outer
    polytope ``{x : g·x ≤ h(g)}`` over the directions ``dirs`` (``hsup`` = the hull's supports),
    which holds the hull. A link with no hull data is never proven outside. A point farther from
    the link's origin than ``hout[link]`` (the polytope's circumradius bound) is outside without
    the directions: some direction lies within the set's covering angle of it."""
    if hsup.shape[1] == 0 or hsup[link, 0] == -np.inf:
        return False
    dx, dy, dz = p[0] - pos[link, 0], p[1] - pos[link, 1], p[2] - pos[link, 2]
    if dx * dx + dy * dy + dz * dz > hout[link] * hout[link]:
        return True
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


def scratch_arrays(n_links: int, n_boxes: int, n_hinged: int, n_pairs: int, n_outer: int, n_inner: int,
                   n_slots: int) -> list[np.ndarray]:
    """The arrays a kernel over the model writes, for :func:`cmpbench.scenarios.arm.packed.pack`:
    kept by the model and reused by every call (a one-state call would otherwise spend as long
    allocating them as checking the state). Kernels hold the GIL, so calls never overlap."""
    n_c = COARSE
    return [np.zeros((n_links, 3, 3)), np.zeros((n_links, 3)), np.zeros((n_links, 3)), np.zeros((n_links, n_c, 3)),
            np.zeros((n_links, n_c, 3)), np.zeros((n_links, 3)), np.zeros((max(n_boxes + n_hinged, 1), 15)),
            np.zeros((10, 4)), np.zeros((max(n_outer, 1), 3)), np.zeros((max(n_inner, 1), 3)),
            np.zeros((n_links, n_c), np.int64), np.zeros((n_links, n_c), np.int64), np.zeros(1, np.int64),
            np.zeros((n_links * (n_boxes + n_hinged) + n_pairs, 2), np.int64), np.zeros(n_slots), np.zeros(n_slots),
            np.zeros(n_slots), np.zeros(n_slots), np.zeros(n_links * (n_boxes + n_hinged) + n_pairs), np.zeros(3)]


@numba.njit(cache=True)
def scratch(sf, si, boxes):
    """Views of the scratch buffers (:func:`scratch_arrays`), the exact test's zeroed and the
    static boxes in place, so a call's verdicts never depend on the calls before it. The sphere
    runs' world positions are read only after a state has placed them: a run's stamp equals the
    state's tick then (the tick grows with every state, so the stamps never need resetting)."""
    w = (packed.f3(sf, si, 0), packed.f2(sf, si, 1), packed.f2(sf, si, 2), packed.f3(sf, si, 3),
         packed.f3(sf, si, 4), packed.f2(sf, si, 5), packed.f2(sf, si, 6), packed.f2(sf, si, 7),
         packed.f2(sf, si, 8), packed.f2(sf, si, 9), packed.i2(sf, si, 10), packed.i2(sf, si, 11),
         packed.i1(sf, si, 12), packed.i2(sf, si, 13), packed.f1(sf, si, 14), packed.f1(sf, si, 15),
         packed.f1(sf, si, 16), packed.f1(sf, si, 17), packed.f1(sf, si, 18), packed.f1(sf, si, 19))
    w[7][:] = 0.0
    w[6][:boxes.shape[0]] = boxes
    return w


@numba.njit(cache=True)
def _place(q, jparent, jorigin, jaxis, lparent, loffset, lbound, coarse, deep, centroid, boxes, hinged,
           rot, pos, bc, wc, wd, wcent, allb, tick):
    """Pose the links and the hinged boxes at ``q``, and the balls every test starts from."""
    _poses(q, jparent, jorigin, jaxis, lparent, loffset, rot, pos)
    for link in range(lparent.shape[0]):
        _world(rot, pos, link, lbound[link], bc[link])
        _world(rot, pos, link, centroid[link], wcent[link])
        for c in range(coarse.shape[1]):
            _world(rot, pos, link, coarse[link, c], wc[link, c])
            _world(rot, pos, link, deep[link, c], wd[link, c])
    for h in range(hinged.shape[0]):
        _hinged_box(hinged, h, rot, pos, allb[boxes.shape[0] + h])
    tick[0] += 1


@numba.njit(cache=True)
def _run(link, c, sph, run, stamp, world, rot, pos, tick):
    """The range of run ``c`` of the link's spheres, placed in the world once per state."""
    s0, s1 = run[link, c, 0], run[link, c, 1]
    if stamp[link, c] != tick:
        for s in range(s0, s1):
            _world(rot, pos, link, sph[s], world[s])
        stamp[link, c] = tick
    return s0, s1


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
def _box_fine(link, box, limit, room, coarse, osph, orun, rot, pos, wc, wo, ostamp, tick):
    """A lower bound on the distance from the link's surface to the box from the outer spheres of
    its runs whose coarse ball is within ``limit`` + ``room`` of it (the coarse balls' for the
    others); it stops, with a bound ≤ ``limit`` + ``room``, at the first sphere that near (called
    for a pair whose coarse balls did not clear it, so its many arguments cost little)."""
    bound = 1e300
    for c in range(coarse.shape[1]):
        d = _box_sd(wc[link, c], box) - coarse[link, c, 3]
        if d - room > limit:
            bound = min(bound, d)
            continue
        s0, s1 = _run(link, c, osph, orun, ostamp, wo, rot, pos, tick)
        for s in range(s0, s1):
            d = _box_sd(wo[s], box) - osph[s, 3]
            bound = min(bound, d)
            if d - room <= limit:
                return bound
    return bound


@numba.njit(cache=True)
def _box_deep(link, box, deep, isph, irun, ibound, rot, pos, wd, wi, istamp, tick, centre):
    """Whether an inner sphere of the link is ``DEPTH`` inside the box: the largest of each run
    first, then the runs whose ball is deep enough in it."""
    for c in range(deep.shape[1]):
        if _box_sd(wd[link, c], box) - deep[link, c, 3] < -DEPTH:
            return True
    for c in range(ibound.shape[1]):
        _world(rot, pos, link, ibound[link, c], centre)
        if _box_sd(centre, box) - ibound[link, c, 3] >= -DEPTH:
            continue
        s0, s1 = _run(link, c, isph, irun, istamp, wi, rot, pos, tick)
        for s in range(s0, s1):
            if _box_sd(wi[s], box) - isph[s, 3] < -DEPTH:
                return True
    return False


@numba.njit(cache=True)
def _pair_deep(wd, deep, a, b):
    """Whether the two links' largest inner spheres overlap by more than ``DEPTH`` somewhere."""
    for c in range(deep.shape[1]):
        for e in range(deep.shape[1]):
            if _gap(wd[a, c], deep[a, c, 3], wd[b, e], deep[b, e, 3]) < -DEPTH:
                return True
    return False


@numba.njit(cache=True)
def _classify(q, m, w):
    """FREE, COLLIDING or BAND at ``q`` (the model ``m``, scratch ``w``)."""
    (jparent, jorigin, jaxis, lparent, loffset, lbound, coarse, deep, centroid, boxes, box_mask, hinged, hinged_mask,
     pairs, hverts, hstart, nstart, nbr, seeds, cube, lbox, dirs, hsup, hout, osph, orun, isph, irun, ibound, lslot,
     margin, n_slots) = m
    rot, pos, bc, wc, wd, wcent, allb, gs, wo, wi, ostamp, istamp, tick, cand, bs, be, bx, bl, near, centre = w
    _place(q, jparent, jorigin, jaxis, lparent, loffset, lbound, coarse, deep, centroid, boxes, hinged,
           rot, pos, bc, wc, wd, wcent, allb, tick)
    t, n_b, n_h = tick[0], boxes.shape[0], hinged.shape[0]
    n = 0
    for link in range(hstart.shape[0] - 1):
        if hstart[link] == hstart[link + 1]:
            continue
        for b in range(n_b + n_h):
            if (b < n_b and not box_mask[link, b]) or (b >= n_b and not hinged_mask[link, b - n_b]):
                continue
            box = allb[b]
            if _box_sd(bc[link], box) - lbound[link, 3] > 0.0:       # the ball holds the whole hull
                continue
            if _near_box(wc, coarse, link, box) > 0.0 and _outside_hull(box, rot, pos, link, dirs, hsup, hout):
                continue                     # the balls hold the surface, and the box is not inside the link
            if _box_deep(link, box, deep, isph, irun, ibound, rot, pos, wd, wi, istamp, t, centre):
                return COLLIDING
            if not (_box_fine(link, box, 0.0, 0.0, coarse, osph, orun, rot, pos, wc, wo, ostamp, t) > 0.0
                    and _outside_hull(box, rot, pos, link, dirs, hsup, hout)):
                cand[n, 0], cand[n, 1] = link, b
                n += 1
    n_box = n
    for k in range(pairs.shape[0]):
        a, b = pairs[k, 0], pairs[k, 1]
        if _gap(bc[a], lbound[a, 3], bc[b], lbound[b, 3]) > 0.0:
            continue
        if _near_pair(wc, coarse, a, b) > 0.0 and _outside_hull(wcent[a], rot, pos, b, dirs, hsup, hout) \
                and _outside_hull(wcent[b], rot, pos, a, dirs, hsup, hout):   # neither link holds the other
            continue
        if _pair_deep(wd, deep, a, b):
            return COLLIDING
        cand[n, 0], cand[n, 1] = a, b
        n += 1
    contact = 2.0 * margin                   # core distance at which the grown shapes touch
    code = FREE
    for k in range(n):                       # the exact test of the pairs the spheres left undecided
        a, b = cand[k, 0], cand[k, 1]
        lo, hi = gjk(rot, pos, a, -1 if k < n_box else b, allb[b] if k < n_box else allb[0], hverts, nstart, nbr, seeds,
                     cube, False, margin, contact - EPS, contact + EPS, 0.5 * EPS, gs)
        if hi < contact - EPS:
            return COLLIDING
        if lo <= contact + EPS:
            code = BAND
        elif k < n_box and lbox[a]:          # two boxes: Bullet's contacts take the sharp boxes
            lo, _ = gjk(rot, pos, a, -1, allb[b], hverts, nstart, nbr, seeds, cube, True, margin, -1.0, EPS, 0.5 * EPS, gs)
            if lo <= EPS:
                code = BAND
    return code


@numba.njit(cache=True)
def _distances(q, cap, cap_hinged, m, w, out, estimate, boxes_estimate, below):
    """``out[0]`` = a lower bound on the exact checker's distance to the static boxes and between
    the pairs (capped at ``cap``), ``out[1]`` = to the hinged boxes (capped at ``cap_hinged``) and,
    with several slots, ``out[2:]`` the bound of each slot: the static boxes' distance to the links
    of slot ``lslot[link]``, then, last, the pairs'. With one slot the pairs and the boxes share
    it.

    The exact checker *reports* each pair's distance as this model computes it, within its
    rounding: the bound itself, but between a box link and a box the rounded boxes' distance,
    though its contact test (and so this bound) takes them sharp. ``estimate[k]``: the least such
    distance over the pairs other than box against box whose bound set ``out[k]`` on the way, and
    ``boxes_estimate[k]`` over the box-against-box pairs (the exact checker's minimum is at most
    either, give or take its rounding, which differs for the two). ``below[k]``: a lower bound on
    every pair's reported distance (those computed, and each pair left out by its sphere bound
    less ``SLACK``).

    The pairs within reach are tested nearest first by their coarse balls, each against the least
    distance found so far in its slot, so that the first exact tests set the limit that spares the
    rest."""
    (jparent, jorigin, jaxis, lparent, loffset, lbound, coarse, deep, centroid, boxes, box_mask, hinged, hinged_mask,
     pairs, hverts, hstart, nstart, nbr, seeds, cube, lbox, dirs, hsup, hout, osph, orun, isph, irun, ibound, lslot,
     margin, n_slots) = m
    rot, pos, bc, wc, wd, wcent, allb, gs, wo, wi, ostamp, istamp, tick, cand, bs, be, bx, bl, near, centre = w
    _place(q, jparent, jorigin, jaxis, lparent, loffset, lbound, coarse, deep, centroid, boxes, hinged,
           rot, pos, bc, wc, wd, wcent, allb, tick)
    t, n_b, n_h = tick[0], boxes.shape[0], hinged.shape[0]
    room = SLACK + DISTANCE_TOL              # how far below a sphere bound the exact bound can lie
    for k in range(bs.shape[0]):
        bs[k], be[k], bx[k], bl[k] = cap, np.inf, np.inf, cap - room
    pair_slot = bs.shape[0] - 1
    best1, est1, box1, low1 = cap_hinged, np.inf, np.inf, cap_hinged - room
    contact = 2.0 * margin
    n = 0
    for link in range(hstart.shape[0] - 1):    # the pairs within reach, and their coarse bound
        if hstart[link] == hstart[link + 1]:
            continue
        for b in range(n_b + n_h):
            if (b < n_b and not box_mask[link, b]) or (b >= n_b and not hinged_mask[link, b - n_b]):
                continue
            if _box_sd(bc[link], allb[b]) - lbound[link, 3] > (cap if b < n_b else cap_hinged):
                continue
            cand[n, 0], cand[n, 1], near[n] = link, b, _near_box(wc, coarse, link, allb[b])
            n += 1
    n_box = n
    for k in range(pairs.shape[0]):
        a, b = pairs[k, 0], pairs[k, 1]
        if _gap(bc[a], lbound[a, 3], bc[b], lbound[b, 3]) > cap:
            continue
        cand[n, 0], cand[n, 1], near[n] = a, b, _near_pair(wc, coarse, a, b)
        n += 1
    for i in np.argsort(near[:n]):
        if i < n_box:
            link, b = cand[i, 0], cand[i, 1]
            box = allb[b]
            slot = lslot[link]
            limit = bs[slot] if b < n_b else best1
            low = _box_sd(bc[link], box) - lbound[link, 3]       # a lower bound on what is left out
            if low <= limit:
                low = near[i]
                if low <= limit or not _outside_hull(box, rot, pos, link, dirs, hsup, hout):
                    low = _box_fine(link, box, limit, room, coarse, osph, orun, rot, pos, wc, wo, ostamp, t)
                    if low - room <= limit or not _outside_hull(box, rot, pos, link, dirs, hsup, hout):
                        low = np.inf
            if low < np.inf:
                if b < n_b:
                    bl[slot] = min(bl[slot], low - room)
                else:
                    low1 = min(low1, low - room)
                continue
            if lbox[link]:               # two boxes: the sharp boxes' distance is the smaller
                lo, _ = gjk(rot, pos, link, -1, box, hverts, nstart, nbr, seeds, cube, True, margin, -1.0,
                            limit + SLACK, DISTANCE_TOL, gs)
                lo += contact
            else:
                lo, _ = gjk(rot, pos, link, -1, box, hverts, nstart, nbr, seeds, cube, False, margin, -1.0,
                            limit + contact + SLACK, DISTANCE_TOL, gs)
            value = est = lo - contact - SLACK
            if value < limit and lbox[link]:   # what the exact checker reports: the rounded boxes' distance
                lo, _ = gjk(rot, pos, link, -1, box, hverts, nstart, nbr, seeds, cube, False, margin, -1.0, np.inf,
                            DISTANCE_TOL, gs)
                est = lo - contact - SLACK
            if b < n_b:
                bl[slot] = min(bl[slot], est)
                if value < limit:
                    bs[slot] = value
                    if lbox[link]:
                        bx[slot] = min(bx[slot], est)
                    else:
                        be[slot] = min(be[slot], est)
            else:
                low1 = min(low1, est)
                if value < limit:
                    best1 = value
                    if lbox[link]:
                        box1 = min(box1, est)
                    else:
                        est1 = min(est1, est)
        else:
            a, b = cand[i, 0], cand[i, 1]
            limit = bs[pair_slot]
            low = _gap(bc[a], lbound[a, 3], bc[b], lbound[b, 3])
            if low <= limit:
                low = near[i]
                if low <= limit or not (_outside_hull(wcent[a], rot, pos, b, dirs, hsup, hout)
                                        and _outside_hull(wcent[b], rot, pos, a, dirs, hsup, hout)):
                    low = np.inf
            if low < np.inf:
                bl[pair_slot] = min(bl[pair_slot], low - room)
                continue
            lo, _ = gjk(rot, pos, a, b, allb[0], hverts, nstart, nbr, seeds, cube, False, margin, -1.0,
                        limit + contact + SLACK, DISTANCE_TOL, gs)
            value = lo - contact - SLACK
            bl[pair_slot] = min(bl[pair_slot], value)
            if value < limit:
                bs[pair_slot] = value
                be[pair_slot] = min(be[pair_slot], value)
    out[0], out[1], estimate[0], estimate[1], below[0], below[1] = bs.min(), best1, be.min(), est1, bl.min(), low1
    boxes_estimate[0], boxes_estimate[1] = bx.min(), box1
    if out.shape[0] > 2:
        out[2:] = bs
        estimate[2:] = be
        boxes_estimate[2:] = bx
        below[2:] = bl


@numba.njit(cache=True)
def classify_batch(qs, lo, hi, fb, ib, sf, si):
    """``[N] int8``: FREE, COLLIDING, BAND or OUT_OF_BOUNDS per state of ``qs [N, J]`` (the model's
    buffers ``fb, ib``, its scratch ``sf, si``), and how many are BAND."""
    m = unpack(fb, ib)
    w = scratch(sf, si, m[9])
    codes = np.empty(qs.shape[0], np.int8)
    n_band = 0
    for i in range(qs.shape[0]):
        inside = True
        for j in range(qs.shape[1]):
            if not (lo[j] <= qs[i, j] <= hi[j]):
                inside = False
        codes[i] = _classify(qs[i], m, w) if inside else OUT_OF_BOUNDS
        n_band += codes[i] == BAND
    return codes, n_band


@numba.njit(cache=True)
def classify_one(q, lo, hi, fb, ib, sf, si):
    """:func:`classify_batch` of one state ``q [J]`` (an OMPL validity callback: no arrays made)."""
    for j in range(q.shape[0]):
        if not (lo[j] <= q[j] <= hi[j]):
            return OUT_OF_BOUNDS
    m = unpack(fb, ib)
    return _classify(q, m, scratch(sf, si, m[9]))


@numba.njit(cache=True)
def distances_batch(qs, cap, cap_hinged, fb, ib, sf, si):
    """``[N, 2]`` (one slot) or ``[N, 2 + n_slots]``: lower bounds on the exact checker's distance
    to the static boxes and link pairs, capped at ``cap``, to the hinged boxes, capped at
    ``cap_hinged``, and per slot (:func:`_distances`); and ``[N, 3, ·]``: the estimates of and a lower
    bound on the exact checker's reported distances (:func:`_distances`' ``estimate``,
    ``boxes_estimate``, ``below``)."""
    m = unpack(fb, ib)
    w = scratch(sf, si, m[9])
    n_slots = m[-1]
    width = 2 + (n_slots if n_slots > 1 else 0)
    res, estimate = np.empty((qs.shape[0], width)), np.empty((qs.shape[0], 3, width))
    for i in range(qs.shape[0]):
        _distances(qs[i], cap, cap_hinged, m, w, res[i], estimate[i, 0], estimate[i, 1], estimate[i, 2])
    return res, estimate
