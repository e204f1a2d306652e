"""The compiled collision model of one robot and scene (:mod:`cmpbench.scenarios.arm.collision`'s
kernels): its arrays, built once from the chain, the fitted spheres, the cores pybullet collides
and the boxes, packed into the two buffers the kernels take (:mod:`cmpbench.scenarios.arm.packed`).
"""
from __future__ import annotations

import math

import numpy as np

from cmpbench.scenarios.arm import collision, packed
from cmpbench.scenarios.arm.collision import COARSE, DIRECTIONS, MARGIN


def _runs(spheres: np.ndarray) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """The spheres ordered along their principal axis, and the ``COARSE`` runs ``(start, stop)``
    of that order that the coarse balls hold (a link with fewer spheres repeats its last run)."""
    if len(spheres) > 1:
        spheres = spheres[np.argsort(spheres[:, :3] @ np.linalg.svd(spheres[:, :3] - spheres[:, :3].mean(0))[2][0])]
    bounds = np.cumsum([0] + [len(r) for r in np.array_split(np.arange(len(spheres)), COARSE)])
    runs = [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
    return spheres, [runs[min(c, len(runs) - 1)] for c in range(COARSE)] if runs else [(0, 0)] * COARSE


def _covering_cosine(directions: np.ndarray) -> float:
    """``cos θ`` for the covering angle ``θ`` of unit ``directions`` (every unit vector lies within
    ``θ`` of one of them): the farthest points of the sphere from a point set are the normals of
    its convex hull's facets, each as far from the facet's corners as from its nearest direction."""
    from scipy.spatial import ConvexHull

    hull = ConvexHull(directions)
    normals = hull.equations[:, :3] / np.linalg.norm(hull.equations[:, :3], axis=1, keepdims=True)
    return float(np.einsum("fk,fk->f", normals, directions[hull.simplices[:, 0]]).min())


def _ball(spheres: np.ndarray) -> np.ndarray:
    """A ball holding the spheres ``[K, 4]`` (centre, radius)."""
    c = (spheres[:, :3].min(0) + spheres[:, :3].max(0)) / 2
    return np.array([*c, (np.linalg.norm(spheres[:, :3] - c, axis=1) + spheres[:, 3]).max() + 1e-9])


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
    own clearance (links not named join group 0).

    :attr:`buffers` are the packed arrays (:data:`cmpbench.scenarios.arm.collision.FIELDS`) and
    the scratch the kernels write (:func:`cmpbench.scenarios.arm.collision.scratch_arrays`), what
    every kernel over this model takes."""

    def __init__(self, chain, links: dict, boxes, static_links, hinged, pairs, hulls: dict,
                 margin: float = MARGIN, box_links: dict | None = None, groups: dict | None = None) -> None:
        self.margin = float(margin)
        self.names = list(links)
        index = {n: i for i, n in enumerate(self.names)}
        n_l = len(self.names)
        frames = [chain.frame(n) for n in self.names]
        lparent = np.array([k for k, _ in frames], dtype=np.int64)
        loffset = np.stack([off for _, off in frames])
        coarse, deep, ibound = np.zeros((n_l, COARSE, 4)), np.zeros((n_l, COARSE, 4)), np.zeros((n_l, COARSE, 4))
        lbound = np.zeros((n_l, 4))
        outer, inner, orun, irun = [], [], np.zeros((n_l, COARSE, 2), np.int64), np.zeros((n_l, COARSE, 2), np.int64)
        n_o = n_i = 0
        for i, n in enumerate(self.names):
            o, runs = _runs(np.asarray(links[n][0], float).reshape(-1, 4))
            for c, (a, b) in enumerate(runs):
                orun[i, c] = (n_o + a, n_o + b)
                if b > a:
                    coarse[i, c] = _ball(o[a:b])
            if len(o):                              # a ball around each link's outer spheres
                lbound[i] = _ball(o)
            inn, runs = _runs(np.asarray(links[n][1], float).reshape(-1, 4))
            for c, (a, b) in enumerate(runs):
                irun[i, c] = (n_i + a, n_i + b)
                if b > a:
                    deep[i, c] = inn[a + np.argmax(inn[a:b, 3])]      # the largest inner sphere of each run
                    ibound[i, c] = _ball(inn[a:b])
            outer.append(o)
            inner.append(inn)
            n_o, n_i = n_o + len(o), n_i + len(inn)
        boxes = np.array([np.concatenate([c, np.asarray(r, float).reshape(9), h]) for c, r, h in boxes]).reshape(-1, 15)
        box_mask = np.zeros((n_l, len(boxes)), dtype=np.int64)
        for n in static_links:
            box_mask[index[n]] = 1
        hinged = np.array([[*h[0], h[1], h[2], *h[3], h[4], *h[5], index[h[6]]] for h in hinged],
                          dtype=np.float64).reshape(-1, 11)
        pairs = np.array([[index[a], index[b]] for a, b in pairs], dtype=np.int64).reshape(-1, 2)
        verts, graphs = [], []
        for n in self.names:
            v, nbrs = _hull_graph(np.asarray(hulls[n], float).reshape(-1, 3) if n in hulls else np.zeros((0, 3)))
            graphs.append([np.asarray(x, np.int64) + sum(len(w) for w in verts) for x in nbrs])
            verts.append(v)
        hverts = np.concatenate(verts)
        hstart = np.concatenate([[0], np.cumsum([len(v) for v in verts])]).astype(np.int64)
        flat = [x for g in graphs for x in g]
        nstart = np.concatenate([[0], np.cumsum([len(x) for x in flat])]).astype(np.int64)
        nbr = np.concatenate(flat + [np.zeros(0, np.int64)]).astype(np.int64)
        seeds = np.zeros((n_l, 8, 3), np.int64)   # hill-climbing starts
        for i in range(n_l):
            v = hverts[hstart[i]:hstart[i + 1]]
            for o in range(8) if len(v) else ():
                signs = np.array([-1.0 if o & 4 else 1.0, -1.0 if o & 2 else 1.0, -1.0 if o & 1 else 1.0])
                for axis in range(3):
                    seeds[i, o, axis] = hstart[i] + np.argmax(v @ (signs * (1.0 + np.eye(3)[axis])))
        lbox = np.array([n in (box_links or {}) for n in self.names], dtype=np.int64)
        cube = np.zeros((n_l, 3, 3))         # rows: a box link's axes times the margin
        for i, n in enumerate(self.names):
            if lbox[i]:
                cube[i] = self.margin * np.asarray(box_links[n], float).T
        hsup = np.stack([(v @ DIRECTIONS.T).max(0) if len(v) else np.full(len(DIRECTIONS), -np.inf) for v in verts])
        # beyond this radius every point is outside a link's outer polytope (1e-9: rounding)
        hout = np.where(hsup[:, 0] > -np.inf, (hsup.max(axis=1) + collision.HULL_PAD) / _covering_cosine(DIRECTIONS)
                        * (1 + 1e-9), 0.0)
        centroid = np.stack([v.mean(0) if len(v) else np.zeros(3) for v in verts])   # inside each core
        n_groups = max(groups.values()) + 1 if groups else 1
        #: slots of :meth:`distances`' per-group columns: each group's, then the pairs' (one slot
        #: for everything when there is one group)
        self.n_slots = n_groups + 1 if n_groups > 1 else 1
        lslot = np.array([(groups or {}).get(n, 0) for n in self.names], dtype=np.int64)
        fields = dict(jparent=chain.parent, jorigin=chain.origin, jaxis=chain.axis, lparent=lparent, loffset=loffset,
                      lbound=lbound, coarse=coarse, deep=deep, centroid=centroid, boxes=boxes, box_mask=box_mask,
                      hinged=hinged, hinged_mask=np.ones((n_l, len(hinged)), np.int64), pairs=pairs, hverts=hverts,
                      hstart=hstart, nstart=nstart, nbr=nbr, seeds=seeds, cube=cube, lbox=lbox, dirs=DIRECTIONS, hsup=hsup, hout=hout,
                      osph=np.concatenate(outer).reshape(-1, 4), orun=orun, isph=np.concatenate(inner).reshape(-1, 4),
                      irun=irun, ibound=ibound, lslot=lslot, margin=self.margin, n_slots=self.n_slots)
        self.buffers = packed.pack([fields[k] for k in collision.FIELDS])
        self.buffers += packed.pack(collision.scratch_arrays(n_l, len(boxes), len(hinged), len(pairs), n_o, n_i,
                                                             self.n_slots))
        #: how far the shapes whose distance :meth:`distances` bounds reach beyond the cores' vertices
        #: (a sharp box's corner lies √3 margins out; 10 µm for the cores' float rounding)
        self.reach = math.sqrt(3.0) * self.margin + 1e-5
        self._free_lo, self._free_hi = np.full(chain.parent.shape[0], -np.inf), np.full(chain.parent.shape[0], np.inf)
        q = np.zeros((2, chain.parent.shape[0]))
        self.classify(q)                            # compile now (cached on disk)
        self.distances(q, 1.0)
        collision.classify_one(q[0], self._free_lo, self._free_hi, *self.buffers)

    def classify(self, q: np.ndarray, lo: np.ndarray | None = None, hi: np.ndarray | None = None) -> np.ndarray:
        """``[N] int8`` codes (FREE, COLLIDING, BAND, OUT_OF_BOUNDS) for ``q [N, J]``."""
        return self.classify_counted(q, lo, hi)[0]

    def classify_counted(self, q: np.ndarray, lo: np.ndarray | None = None,
                         hi: np.ndarray | None = None) -> tuple[np.ndarray, int]:
        """:meth:`classify`'s codes and how many are BAND (so a caller skips looking for them)."""
        lo = self._free_lo if lo is None else np.ascontiguousarray(lo, dtype=np.float64)
        hi = self._free_hi if hi is None else np.ascontiguousarray(hi, dtype=np.float64)
        return collision.classify_batch(writable(q), lo, hi, *self.buffers)

    def distances(self, q: np.ndarray, cap: float, cap_hinged: float | None = None) -> np.ndarray:
        """``[N, 2]``: lower bounds on the exact checker's distance to the static boxes and link
        pairs, capped at ``cap``, and to the hinged boxes, capped at ``cap_hinged`` (default
        ``cap``); ≤ 0 where the shapes touch. With ``groups``, ``[N, 2 + G + 1]``: then each
        group's distance to the static boxes and the pairs', each capped at ``cap``."""
        return collision.distances_batch(writable(q), float(cap), float(cap if cap_hinged is None else cap_hinged),
                                         *self.buffers)[0]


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


def writable(q: np.ndarray) -> np.ndarray:
    """``q`` as a C-contiguous float array numba has compiled for (OMPL hands states over
    read-only, which would be a second specialisation and its compile time)."""
    q = np.ascontiguousarray(q, dtype=np.float64)
    return q if q.flags.writeable else q.copy()
