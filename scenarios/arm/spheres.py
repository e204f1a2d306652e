"""Sphere models of convex collision hulls: an *outer* set whose union provably contains the
hull's surface, and an *inner* set inside the hull (Thomason, Kingston & Kavraki, "Motions in
microseconds via vectorized sampling-based planning", ICRA 2024, and cuRobo's sphere robots
check arms this way).

**Outer spheres cover the surface.** The hull's boundary ``∂P`` is a union of triangles (split
at their longest edge where no ball would hold them tightly). Every triangle is assigned to
one centre ``c_j`` and ``r_j`` is made at least the distance from ``c_j`` to each of the
triangle's three corners. A ball is convex, so it then holds the whole triangle (the convex
hull of its corners); together the balls hold every triangle, hence all of ``∂P``. No sampling
density and no covering error enter: tightness only depends on where the centres are. ``pad``
is added to every radius: pybullet collides a mesh as its hull grown by its collision margin
(1 mm), plus float slack. Two convex sets that do not nest meet (or come closest) on their
boundaries, so the balls bound the hull's distance to anything the hull does not contain and
that does not contain it; :mod:`cmpbench.scenarios.arm.collision` rules nesting out per test.

**Inner spheres lie inside the hull.** ``ρ(c) = min_f −(n_f · c + d_f)`` over the hull's face
planes ``n_f · x + d_f ≤ 0`` is the distance from an interior ``c`` to the boundary, so the ball
``(c, ρ(c))`` is inside ``P``; an inner ball meeting an obstacle proves the hull does.

**Centres.** Candidates are interior grid points with their ``ρ``; a greedy set cover picks the
candidate whose ball, grown by ``slack``, covers the most not yet covered surface samples, until
all are: the centres follow the hull's medial axis, so the outer balls protrude little beyond
it and the inner balls fill much of it. (The samples only steer the choice; containment is the
triangle argument above.)
"""
from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import ConvexHull


def hull_planes(vertices: np.ndarray) -> np.ndarray:
    """``[F, 4]`` face planes ``(n, d)`` of the convex hull, ``n · x + d ≤ 0`` inside, ``‖n‖ = 1``."""
    return ConvexHull(vertices).equations


def inscribed_radius(planes: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Distance from each point to the hull's boundary (negative outside)."""
    return -(points @ planes[:, :3].T + planes[:, 3]).max(axis=1)


def _grid(lo, hi, spacing):
    axes = [np.arange(a + spacing / 2, b, spacing) for a, b in zip(lo, hi)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def fit(vertices: np.ndarray, *, slack: float = 0.005, pad: float = 0.0015, edge: float = 0.004, max_points: int = 8000,
        seed: int = 7) -> tuple[np.ndarray, np.ndarray]:
    """``(outer [K, 4], inner [K, 4])`` spheres (centre, radius) for the convex hull of ``vertices``
    (the module docstring proves the outer union contains the hull's surface grown by ``pad``)."""
    vertices = np.asarray(vertices, float)
    hull = trimesh.Trimesh(vertices, ConvexHull(vertices).simplices).convex_hull
    planes = hull_planes(vertices)
    lo, hi = vertices.min(0), vertices.max(0)
    spacing = (hull.volume / max_points) ** (1 / 3)
    cand = _grid(lo, hi, spacing)
    rho = inscribed_radius(planes, cand)
    cand, rho = cand[rho > 0], rho[rho > 0]
    if not len(cand):                               # a very thin part: its centroid
        cand = vertices.mean(0, keepdims=True)
        rho = np.maximum(inscribed_radius(planes, cand), 0.0)
    surface = np.concatenate([trimesh.sample.sample_surface_even(hull, 3000, seed=seed)[0], vertices])
    dist = np.linalg.norm(surface[None] - cand[:, None], axis=2)      # [C, S]
    covers = dist <= (rho + slack)[:, None]
    gain = covers.sum(1)
    chosen, open_ = [], np.ones(len(surface), bool)
    while open_.any():
        best = int(np.argmax(gain))
        if gain[best] == 0:        # samples no ball covers within slack: the nearest ball takes the first
            first = np.flatnonzero(open_)[0]
            best = int(np.argmin(dist[:, first] - rho))
            new = np.zeros_like(open_)
            new[first] = True
        else:
            new = covers[best] & open_
        chosen.append(best)
        open_ &= ~new
        gain -= covers[:, new].sum(1)
    centres, radii = cand[chosen], rho[chosen]
    # the boundary as triangles, each held by the ball that needs to grow least; a triangle no
    # ball holds within 2·slack is split at its longest edge (down to edges of `edge`)
    tri = hull.vertices[hull.faces]                                                # [T, 3, 3]
    need = radii.copy()
    while len(tri):
        d = np.linalg.norm(tri[:, :, None, :] - centres[None, None], axis=3).max(1)    # [T, K]
        owner = np.argmin(d - radii, axis=1)
        growth = d[np.arange(len(tri)), owner] - radii[owner]
        lengths = np.linalg.norm(tri - np.roll(tri, -1, axis=1), axis=2)           # edge k: corner k → k+1
        done = (growth <= 2 * slack) | (lengths.max(1) <= edge)
        np.maximum.at(need, owner[done], d[np.flatnonzero(done), owner[done]])
        tri, lengths = tri[~done], lengths[~done]
        k = lengths.argmax(1)
        a, b, c = (tri[np.arange(len(tri)), (k + m) % 3] for m in range(3))
        mid = (a + b) / 2
        tri = np.concatenate([np.stack([a, mid, c], 1), np.stack([mid, b, c], 1)])
    outer = np.concatenate([centres, (need + pad)[:, None]], axis=1)
    inner = np.concatenate([centres, radii[:, None]], axis=1)
    return outer, inner


def contained(outer: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Whether each point lies in the union of the balls ``outer [K, 4]``."""
    return (np.linalg.norm(points[:, None] - outer[None, :, :3], axis=2) <= outer[None, :, 3]).any(1)


def micrometres(spheres: np.ndarray, grow: int) -> list:
    """Spheres rounded to µm for the file; moving a centre by ≤ 0.9 µm is paid for by growing
    (outer, ``grow`` +1) or shrinking (inner, −1) the radius by 1 µm, rounded the same way."""
    centre = np.round(spheres[:, :3], 6)
    radius = spheres[:, 3] + grow * 1e-6
    radius = np.ceil(radius * 1e6) / 1e6 if grow > 0 else np.maximum(np.floor(radius * 1e6) / 1e6, 0.0)
    return np.round(np.column_stack([centre, radius]), 6).tolist()
