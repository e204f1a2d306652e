"""``bunny-v1``: the surface of the Stanford bunny as a 2-D constraint manifold in R³.

The paper's Bunny ablation: a point robot must stay on a closed, non-convex triangle mesh (no
obstacles). The mesh is CGAL's CC0 ``bunny00.off`` decimated to 25 000 faces and scaled
isotropically into ``[-0.5, 0.5]³`` (``scenarios/assets/bunny/prepare.py``; origin and licence in
``ORIGIN.md`` there; units, tolerance and query generation in ``scenarios/docs/bunny-v1.md``).

``d_M`` is the exact unsigned point-to-mesh distance. Open3D's ``RaycastingScene`` (float32, a
BVH) finds the closest triangle; the closest point on that triangle is then recomputed in
float64 by the region cases of Ericson (*Real-Time Collision Detection*, §5.1.5), so distances
are exact to float64 rounding except where two triangles tie within float32 resolution (the
error is then of the order 1e-7 of the mesh size). The torch path reuses that closest point and
differentiates through the envelope theorem (:mod:`cmpbench.scenarios._closest`).

The constraint is the *signed* distance (one row, positive outside): smooth across the surface,
so its Jacobian — the unit vector ``(q − p)/‖q − p‖`` oriented outward — is continuous where
``d_M`` has a kink, and one Gauss-Newton step lands exactly on the closest point. The sign comes
from the angle-weighted pseudo-normal of the closest feature (face, edge or vertex), which is
exact for a closed, consistently oriented mesh (Bærentzen & Aanæs 2005). On the surface itself
(``d_M ≤ ON_SET`` = 1e-12) the Jacobian is the outward normal of the closest face.
"""
from __future__ import annotations

import math
from functools import cached_property
from pathlib import Path

import numpy as np
import open3d as o3d
import torch

from cmpbench.queries import random_pairs
from cmpbench.scenario import Scenario, as_batch
from cmpbench.types import CmpbenchError
from cmpbench.scenarios._closest import ON_SET, closest_point_distance
from cmpbench.scenarios.hard_splits import bunny_detour, hard_queries

MESH_FILE = Path(__file__).resolve().parent / "assets" / "bunny" / "bunny.npz"
QUERY_SEED = 20261215
#: test pairs are at least this far apart (C-space norm), 1/4 of the bunny's longest extent.
MIN_SEPARATION = 0.25


# Region codes of the closest point on a triangle (a, b, c): where the pseudo-normal comes from.
FACE, EDGE_AB, EDGE_BC, EDGE_CA, VERT_A, VERT_B, VERT_C = range(7)


def closest_on_triangles(q: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest point on triangle ``(a[i], b[i], c[i])`` to ``q[i]``, all ``[N, 3]`` float64, and
    the region code (FACE, EDGE_*, VERT_*) of that point. Vectorised region cases of Ericson."""
    ab, ac, ap = b - a, c - a, q - a
    d1, d2 = _dot(ab, ap), _dot(ac, ap)
    bp, cp = q - b, q - c
    d3, d4 = _dot(ab, bp), _dot(ac, bp)
    d5, d6 = _dot(ab, cp), _dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v, w = vb / denom, vc / denom
        t_ab, t_ac = d1 / (d1 - d3), d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    # Tested in Ericson's order; the first region that matches wins.
    cases = [
        (VERT_A, (d1 <= 0) & (d2 <= 0), a),
        (VERT_B, (d3 >= 0) & (d4 <= d3), b),
        (EDGE_AB, (vc <= 0) & (d1 >= 0) & (d3 <= 0), a + t_ab[:, None] * ab),
        (VERT_C, (d6 >= 0) & (d5 <= d6), c),
        (EDGE_CA, (vb <= 0) & (d2 >= 0) & (d6 <= 0), a + t_ac[:, None] * ac),
        (EDGE_BC, (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), b + t_bc[:, None] * (c - b)),
    ]
    p = a + v[:, None] * ab + w[:, None] * ac
    region = np.full(len(q), FACE)
    taken = np.zeros(len(q), dtype=bool)
    for code, mask, point in cases:
        mask = mask & ~taken
        p[mask], region[mask] = point[mask], code
        taken |= mask
    return p, region


def closest_on_triangle_one(q, a, b, c) -> tuple[list[float], int]:
    """:func:`closest_on_triangles` for one point in plain floats: OMPL calls the constraint one
    state at a time, where numpy's per-call overhead would cost ~10x more than the arithmetic."""
    ab, ac, ap = [b[i] - a[i] for i in range(3)], [c[i] - a[i] for i in range(3)], [q[i] - a[i] for i in range(3)]
    d1, d2 = _dot3(ab, ap), _dot3(ac, ap)
    if d1 <= 0 and d2 <= 0:
        return list(a), VERT_A
    bp = [q[i] - b[i] for i in range(3)]
    d3, d4 = _dot3(ab, bp), _dot3(ac, bp)
    if d3 >= 0 and d4 <= d3:
        return list(b), VERT_B
    vc = d1 * d4 - d3 * d2
    if vc <= 0 and d1 >= 0 and d3 <= 0:
        t = d1 / (d1 - d3)
        return [a[i] + t * ab[i] for i in range(3)], EDGE_AB
    cp = [q[i] - c[i] for i in range(3)]
    d5, d6 = _dot3(ab, cp), _dot3(ac, cp)
    if d6 >= 0 and d5 <= d6:
        return list(c), VERT_C
    vb = d5 * d2 - d1 * d6
    if vb <= 0 and d2 >= 0 and d6 <= 0:
        t = d2 / (d2 - d6)
        return [a[i] + t * ac[i] for i in range(3)], EDGE_CA
    va = d3 * d6 - d5 * d4
    if va <= 0 and d4 - d3 >= 0 and d5 - d6 >= 0:
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return [b[i] + t * (c[i] - b[i]) for i in range(3)], EDGE_BC
    denom = va + vb + vc
    v, w = vb / denom, vc / denom
    return [a[i] + v * ab[i] + w * ac[i] for i in range(3)], FACE


def _dot3(x, y) -> float:
    return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", x, y)


class TriangleMeshDistance:
    """Exact closest points, distances and pseudo-normal signs for a closed triangle mesh.

    ``vertices`` ``[V, 3]``, ``faces`` ``[F, 3]`` (counter-clockwise seen from outside); the
    mesh must be closed (every edge shared by exactly two faces) for the sign to be exact.
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int64)
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(o3d.core.Tensor(self.vertices.astype(np.float32)),
                                  o3d.core.Tensor(self.faces.astype(np.uint32)))
        tri = self.vertices[self.faces]                              # [F, 3 corners, 3]
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        self.face_areas = 0.5 * np.linalg.norm(cross, axis=1)
        self.face_normals = cross / (2 * self.face_areas[:, None])
        self._pseudo_normals = self._build_pseudo_normals(tri)

    def _build_pseudo_normals(self, tri: np.ndarray) -> np.ndarray:
        """``[F, 7, 3]``: per face, the pseudo-normal of each region code."""
        n_f, faces = self.face_normals, self.faces
        # Edges in region order AB, BC, CA; each closed-mesh edge has two faces: sum their normals.
        edges = np.sort(np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=1), axis=2)
        _, edge_id, count = np.unique(edges.reshape(-1, 2), axis=0, return_inverse=True, return_counts=True)
        if np.any(count != 2):
            raise CmpbenchError(f"the mesh is not closed: {int(np.sum(count != 2))} edges are not shared by "
                                "exactly two faces; repair it (fill holes, merge duplicate vertices) first")
        edge_sum = np.zeros((edge_id.max() + 1, 3))
        np.add.at(edge_sum, edge_id, np.repeat(n_f, 3, axis=0))
        # Vertices: normals weighted by the incident angle.
        vert_sum = np.zeros_like(self.vertices)
        for k in range(3):
            u, w = tri[:, (k + 1) % 3] - tri[:, k], tri[:, (k + 2) % 3] - tri[:, k]
            cos = _dot(u, w) / (np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1))
            np.add.at(vert_sum, faces[:, k], np.arccos(np.clip(cos, -1, 1))[:, None] * n_f)
        return np.concatenate([n_f[:, None], edge_sum[edge_id].reshape(-1, 3, 3), vert_sum[faces]], axis=1)

    def closest(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closest points ``[N, 3]``, their face ids ``[N]`` and region codes ``[N]`` for ``q [N, 3]``."""
        q = np.asarray(q, dtype=np.float64)
        hit = self._scene.compute_closest_points(o3d.core.Tensor(q.astype(np.float32)))
        face = hit["primitive_ids"].numpy().astype(np.int64)
        tri = self.vertices[self.faces[face]]
        p, region = closest_on_triangles(q, tri[:, 0], tri[:, 1], tri[:, 2])
        return p, face, region

    def closest_points(self, q: np.ndarray) -> np.ndarray:
        return self.closest(q)[0]

    def distance(self, q: np.ndarray) -> np.ndarray:
        return np.linalg.norm(np.asarray(q, dtype=np.float64) - self.closest_points(q), axis=1)

    def signed_distance(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance ``[N]`` (positive outside) and its gradient ``[N, 3]``: the outward
        unit vector ``±(q − p)/‖q − p‖``, or the closest face's normal on the surface."""
        q = np.asarray(q, dtype=np.float64)
        p, face, region = self.closest(q)
        diff = q - p
        dist = np.linalg.norm(diff, axis=1)
        sign = np.where(_dot(diff, self._pseudo_normals[face, region]) < 0, -1.0, 1.0)
        on = dist <= ON_SET
        grad = np.where(on[:, None], self.face_normals[face],
                        sign[:, None] * diff / np.where(on, 1.0, dist)[:, None])
        return sign * dist, grad

    def signed_distance_one(self, q: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """:meth:`signed_distance` for one state ``[3]``, plus its closest point ``[3]``."""
        q = [float(v) for v in q]
        hit = self._scene.compute_closest_points(o3d.core.Tensor(np.array([q], dtype=np.float32)))
        face = int(hit["primitive_ids"].numpy()[0])
        a, b, c = self.vertices[self.faces[face]].tolist()
        p, region = closest_on_triangle_one(q, a, b, c)
        diff = [q[i] - p[i] for i in range(3)]
        dist = math.sqrt(_dot3(diff, diff))
        sign = -1.0 if _dot3(diff, self._pseudo_normals[face, region].tolist()) < 0 else 1.0
        grad = self.face_normals[face] if dist <= ON_SET else np.array([sign * d / dist for d in diff])
        return sign * dist, grad, np.array(p)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` points distributed uniformly by area on the surface."""
        cdf = np.cumsum(self.face_areas)
        face = np.minimum(np.searchsorted(cdf, rng.random(n) * cdf[-1], side="right"), len(cdf) - 1)
        r1, r2 = rng.random(n), rng.random(n)
        s = np.sqrt(r1)
        tri = self.vertices[self.faces[face]]
        return ((1 - s)[:, None] * tri[:, 0] + (s * (1 - r2))[:, None] * tri[:, 1]
                + (s * r2)[:, None] * tri[:, 2])


class BunnyScenario(Scenario):
    """Point robot on the Stanford bunny's surface, ``Q = [-0.6, 0.6]³``, no obstacles.

    Exposes the mesh (``vertices``, ``faces``, float64) for mesh planners (``mesh_surface``)
    and ``normals(q)``, the outward unit normal at the closest surface point.
    """

    id = "bunny-v1"
    capabilities = frozenset({"implicit_constraint", "mesh_surface", "own_projection"})
    #: d_M is a distance to a set, so 1-Lipschitz (certified segments, cmpbench.certify); the
    #: computed d_M is the distance to a point of the mesh, never below the true distance.
    manifold_lipschitz = 1.0
    query_sha256 = "5c6eb48f9b86add2c7a113f8629eebfc3b5b7e1ae9d8797d917ba7a107b54641"

    def __init__(self) -> None:
        with np.load(MESH_FILE) as data:
            self.mesh = TriangleMeshDistance(data["vertices"], data["faces"])
        self.vertices, self.faces = self.mesh.vertices, self.mesh.faces
        self.dim, self.constraint_dim = 3, 1
        self.bounds = np.array([[-0.6, 0.6]] * 3)
        self.tolerance = 0.02      # see scenarios/docs/bunny-v1.md
        self.resolution = 0.005
        self.goal_radius = 0.02

    def manifold_distance_torch(self, q: torch.Tensor) -> torch.Tensor:
        return closest_point_distance(q, self.mesh.closest_points, 3)

    def manifold_distance_numpy(self, q: np.ndarray) -> np.ndarray:
        return self.mesh.distance(q)

    def constraint(self, q: np.ndarray) -> np.ndarray:
        if np.ndim(q) == 1:
            return np.array([self.mesh.signed_distance_one(as_batch(q, 3)[0])[0]])
        return self.mesh.signed_distance(as_batch(q, 3))[0][:, None]

    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        if np.ndim(q) == 1:
            return self.mesh.signed_distance_one(as_batch(q, 3)[0])[1][None]
        return self.mesh.signed_distance(as_batch(q, 3))[1][:, None, :]

    def normals(self, q: np.ndarray) -> np.ndarray:
        """Outward unit surface normal ``[N, 3]`` at the closest point of each ``q``."""
        return self.mesh.signed_distance(as_batch(q, 3))[1]

    def project(self, q, *, tol=None, max_iter=50):
        """The exact closest surface point (``[m]`` → ``[m]``, or batched ``[N, m]``)."""
        if np.ndim(q) == 1:
            return self.mesh.signed_distance_one(as_batch(q, 3)[0])[2], True
        return self.mesh.closest_points(as_batch(q, 3)), True

    def sample_on_manifold(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return self.mesh.sample(n, rng)

    # ----------------------------------------------------------- hard split and references
    hard_min_separation = MIN_SEPARATION

    @cached_property
    def geodesic(self):
        """Exact polyhedral geodesic distances on the mesh (:class:`cmpbench.references.MeshGeodesic`)."""
        from cmpbench.references import MeshGeodesic

        return MeshGeodesic(self.vertices, self.faces, lambda q: self.mesh.closest(q)[1])

    def is_hard_query(self, start: np.ndarray, goal: np.ndarray) -> bool:
        """*Geodesic detour*: the exact geodesic is ``BUNNY_RATIO`` × the chord or longer."""
        return bunny_detour(self.geodesic, start, goal)

    def reference_method(self) -> dict:
        return {"method": "exact polyhedral geodesic (MMP, Kirsanov's implementation via pygeodesic 0.1.11), "
                          "endpoints inserted as mesh vertices", "accuracy": "exact (float64)"}

    def reference_length(self, start: np.ndarray, goal: np.ndarray) -> float:
        return self.geodesic.distance(start, goal)

    def generate_queries(self) -> dict:
        rng = np.random.default_rng(QUERY_SEED)
        splits = {name: random_pairs(self, rng, count, name, min_separation=MIN_SEPARATION)
                  for name, count in (("test", 100), ("train", 200), ("warmup", 5))}
        splits["hard"] = hard_queries(self, QUERY_SEED)
        return {"scenario": self.id, "seed": QUERY_SEED, "generator": "scenarios.bunny:BunnyScenario.generate_queries",
                "splits": splits}

    def render(self, paths: list[np.ndarray], file, *, title: str | None = None, labels: list[str] | None = None,
               max_faces: int = 4000) -> None:
        """The mesh (decimated to ``max_faces`` for drawing only) under each path, one panel per
        path, drawn with the bunny's up axis (+y) vertical."""
        import fast_simplification

        from cmpbench.report.figures import path_panels

        verts, faces = self.vertices, self.faces
        if len(faces) > max_faces:
            verts, faces = fast_simplification.simplify(verts, faces.astype(np.int32), target_count=max_faces)
        up = [0, 2, 1]  # draw (x, z, y): matplotlib's vertical axis is its third
        v = verts[:, up]

        def background(ax):
            ax.plot_trisurf(v[:, 0], v[:, 1], v[:, 2], triangles=faces, color="0.85", alpha=0.35, linewidth=0.05,
                            edgecolor="0.6", shade=True)

        path_panels(paths, file, background, labels=labels, title=title, axes=up, view=(15, -60),
                    limits=[(-0.5, 0.5)] * 3, axis_labels=("x", "z", "y"))
