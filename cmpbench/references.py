"""Reference shortest path lengths: what the shortest on-manifold path between a query's
endpoints measures, where an exact or certified value exists.

* triangle meshes (``bunny-v1``): the exact polyhedral geodesic (:class:`MeshGeodesic`);
* the sphere: the great-circle arc, ``arccos(a · b)`` on the unit sphere (exact);
* the sequenced surfaces (``geometric-*``): a dense graph search on the surfaces, see
  :mod:`cmpbench.references_graph`;
* the arm scenarios: none (no certified shortest path in joint space is known).
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra


class MeshGeodesic:
    """Exact geodesic distances between arbitrary surface points of a closed triangle mesh.

    The exact algorithm (Mitchell, Mount & Papadimitriou 1987, in Kirsanov's implementation,
    Surazhsky et al. 2005) runs from vertex to vertex, so both points are inserted as vertices
    by splitting their faces into three (the split faces are coplanar with the original, so the
    surface and its geodesics are unchanged). To keep one query fast it runs on a submesh: an
    on-surface path of length ``U`` (mesh edges, straight in the end faces) bounds the geodesic,
    every point ``x`` of the geodesic has ``|x − a| + |x − b| ≤ U``, so the faces that meet that
    ellipsoid — all faces with a vertex within ``U + 2 ℓ_max`` in that sum — contain it, and the
    geodesic on the submesh is the geodesic on the mesh.

    ``face_of(points [N, 3]) -> [N]`` gives the face each surface point lies on.
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, face_of: Callable[[np.ndarray], np.ndarray]) -> None:
        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int64)
        self.face_of = face_of
        edges = np.concatenate([self.faces[:, [0, 1]], self.faces[:, [1, 2]], self.faces[:, [2, 0]]])
        length = np.linalg.norm(self.vertices[edges[:, 0]] - self.vertices[edges[:, 1]], axis=1)
        n = len(self.vertices)
        self.graph = coo_matrix((length, (edges[:, 0], edges[:, 1])), shape=(n, n)).tocsr()
        self.max_edge = float(length.max())

    def upper_bound(self, a: np.ndarray, b: np.ndarray) -> float:
        """Length of an on-surface path ``a → corner → mesh edges → corner → b`` (≥ geodesic)."""
        fa, fb = (int(f) for f in self.face_of(np.stack([a, b])))
        if fa == fb:
            return float(np.linalg.norm(a - b))
        ca, cb = self.faces[fa], self.faces[fb]
        graph = dijkstra(self.graph, directed=False, indices=ca)[:, cb]          # [3, 3]
        to_a = np.linalg.norm(self.vertices[ca] - a, axis=1)
        to_b = np.linalg.norm(self.vertices[cb] - b, axis=1)
        return float((to_a[:, None] + graph + to_b[None, :]).min())

    def distance(self, a: np.ndarray, b: np.ndarray) -> float:
        """The exact geodesic distance between surface points ``a`` and ``b``."""
        return self._exact(a, b, self.upper_bound(a, b), None)

    def at_least(self, a: np.ndarray, b: np.ndarray, threshold: float) -> bool:
        """Whether the geodesic distance is ``≥ threshold``, exactly, but cheaper than
        :meth:`distance`: the submesh is the ellipsoid of ``threshold`` (a geodesic shorter than
        that lies inside it, a longer one can only get longer on a submesh) and the propagation
        stops at ``threshold``."""
        if self.upper_bound(a, b) < threshold:
            return False
        return self._exact(a, b, threshold, threshold) >= threshold

    def _exact(self, a: np.ndarray, b: np.ndarray, reach: float, stop: float | None) -> float:
        """Exact distance on the submesh of faces meeting ``{x : |x − a| + |x − b| ≤ reach}``;
        with ``stop``, propagation ends there and longer distances come back as ``inf``."""
        import pygeodesic.geodesic as pygeodesic

        a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
        fa, fb = (int(f) for f in self.face_of(np.stack([a, b])))
        if fa == fb:
            return float(np.linalg.norm(a - b))   # a flat triangle: the chord lies on the surface
        bound = reach + 2 * self.max_edge
        inside = np.linalg.norm(self.vertices - a, axis=1) + np.linalg.norm(self.vertices - b, axis=1) <= bound
        keep = np.flatnonzero(inside[self.faces].any(axis=1))
        used, sub = np.unique(self.faces[keep], return_inverse=True)
        sub = sub.reshape(-1, 3)
        verts = np.concatenate([self.vertices[used], a[None], b[None]])
        ia, ib = len(used), len(used) + 1
        split = []
        for face, new in ((fa, ia), (fb, ib)):
            row = int(np.flatnonzero(keep == face)[0])
            v0, v1, v2 = sub[row]
            sub[row] = (new, v1, v2)
            split += [(v0, new, v2), (v0, v1, new)]
        sub = np.concatenate([sub, np.array(split)]).astype(np.int32)
        algorithm = pygeodesic.PyGeodesicAlgorithmExact(verts, sub)
        if stop is None:
            return float(algorithm.geodesicDistance(ia, ib)[0])
        dist = float(algorithm.geodesicDistances(np.array([ia]), np.array([ib]), stop * (1 + 1e-9))[0][0])
        return dist if np.isfinite(dist) and dist < 1e30 else float("inf")
