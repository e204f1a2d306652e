"""Reference shortest path lengths: what the shortest on-manifold path between a query's
endpoints measures, where an exact or certified value exists.

* triangle meshes (``bunny-v1``): the exact polyhedral geodesic (:class:`MeshGeodesic`);
* the sphere: the great-circle arc, ``arccos(a · b)`` on the unit sphere (exact);
* the sequenced surfaces (``geometric-*``): a dense graph search on the surfaces, see
  :mod:`cmpbench.references_graph`;
* the arm scenarios: none (no certified shortest path in joint space is known).

Each scenario says which (:meth:`cmpbench.Scenario.reference_length` and
:meth:`~cmpbench.Scenario.reference_method`, None by default); this module holds the machinery.
"""
from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

import cmpbench.scenarios


#: A surface point this close to a mesh vertex (relative to the longest edge) is that vertex.
SNAP = 1e-9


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
        verts, split, ends = [self.vertices[used]], [], []
        for point, face in ((a, fa), (b, fb)):
            corners = self.faces[face]
            gap = np.linalg.norm(self.vertices[corners] - point, axis=1)
            if gap.min() <= SNAP * self.max_edge:        # on a vertex: use it (a split would be degenerate)
                ends.append(int(np.searchsorted(used, corners[int(gap.argmin())])))
                continue
            new = len(used) + len(verts) - 1          # index of the vertex inserted now
            ends.append(new)
            verts.append(point[None])
            row = int(np.flatnonzero(keep == face)[0])
            v0, v1, v2 = sub[row]
            sub[row] = (new, v1, v2)
            split += [(v0, new, v2), (v0, v1, new)]
        verts = np.concatenate(verts)
        ia, ib = ends
        sub = np.concatenate([sub, np.array(split, dtype=sub.dtype).reshape(-1, 3)]).astype(np.int32)
        algorithm = pygeodesic.PyGeodesicAlgorithmExact(verts, sub)
        if stop is None:
            return float(algorithm.geodesicDistance(ia, ib)[0])
        dist = float(algorithm.geodesicDistances(np.array([ia]), np.array([ib]), stop * (1 + 1e-9))[0][0])
        return dist if np.isfinite(dist) and dist < 1e30 else float("inf")


# ------------------------------------------------------------------ surfaces of revolution
def great_circle_length(a: np.ndarray, b: np.ndarray) -> float:
    """Length of the shorter great-circle arc between points of the unit sphere (exact)."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    return float(2 * np.arctan2(np.linalg.norm(a - b), np.linalg.norm(a + b)))


class RevolutionGraph:
    """Shortest on-manifold paths on a surface of revolution about the z-axis (with obstacles),
    by a dense graph search refined by path shortening.

    The surface is given by its profile ``(ρ(s), z(s))`` (``s`` arc length, sampled densely in
    ``profile``). Nodes are a grid in azimuth × profile arc length; each node links to its
    neighbours in a 5 × 5 stencil (16 directions, so the graph's metrication error before
    refinement is at most ~2.6 %), weighted by the Euclidean chord. Edges whose end points or
    midpoint (projected) are invalid are dropped, so obstacles are walked round. Dijkstra picks
    the route; :func:`shorten_path` then pulls that route taut on the manifold, which removes the
    grid's zig-zag: the result is a locally shortest path in the route's homotopy class.
    """

    def __init__(self, scenario, profile: np.ndarray, n_azimuth: int, spacing: float, project) -> None:
        self.scenario, self.project = scenario, project
        seg = np.linalg.norm(np.diff(profile, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        grid_s = np.linspace(0.0, s[-1], max(2, int(np.ceil(s[-1] / spacing)) + 1))
        rho, z = np.interp(grid_s, s, profile[:, 0]), np.interp(grid_s, s, profile[:, 1])
        phi = np.arange(n_azimuth) * 2 * np.pi / n_azimuth
        pp, jj = np.meshgrid(phi, np.arange(len(grid_s)), indexing="ij")
        points = np.column_stack([rho[jj].ravel() * np.cos(pp.ravel()), rho[jj].ravel() * np.sin(pp.ravel()), z[jj].ravel()])
        n_s = len(grid_s)
        index = np.arange(n_azimuth * n_s).reshape(n_azimuth, n_s)
        ii, jj = np.meshgrid(np.arange(n_azimuth), np.arange(n_s), indexing="ij")
        rows, cols = [], []
        for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2)):
            inside = (jj + dj >= 0) & (jj + dj < n_s)
            rows.append(index[ii[inside], jj[inside]])
            cols.append(index[(ii[inside] + di) % n_azimuth, jj[inside] + dj])
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        valid = scenario.is_valid(points)
        keep = valid[rows] & valid[cols]
        rows, cols = rows[keep], cols[keep]
        mid_ok = scenario.is_valid(project(0.5 * (points[rows] + points[cols])))
        rows, cols = rows[mid_ok], cols[mid_ok]
        self.points = points
        self.rows, self.cols = rows, cols
        self.weights = np.linalg.norm(points[rows] - points[cols], axis=1)
        self.link_radius = 2.5 * max(spacing, float(rho.max()) * 2 * np.pi / n_azimuth)

    def route(self, a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
        """The graph's shortest polyline ``a → … → b`` (grid nodes between), or None."""
        n = len(self.points)
        rows, cols, weights = [self.rows], [self.cols], [self.weights]
        for k, end in enumerate((a, b)):
            d = np.linalg.norm(self.points - end, axis=1)
            near = np.flatnonzero(d <= self.link_radius)
            ok = self.scenario.is_valid(self.project(0.5 * (self.points[near] + end)))
            near = near[ok & self.scenario.is_valid(self.points[near])]
            rows.append(np.full(len(near), n + k))
            cols.append(near)
            weights.append(d[near])
        graph = coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                           shape=(n + 2, n + 2)).tocsr()
        dist, pred = dijkstra(graph, directed=False, indices=n, return_predecessors=True)
        if not np.isfinite(dist[n + 1]):
            return None
        chain, v = [], n + 1
        while v != n:
            chain.append(v)
            v = pred[v]
        chain.append(n)
        nodes = np.concatenate([self.points, a[None], b[None]])
        return nodes[chain[::-1]]


def resample(path: np.ndarray, spacing: float) -> np.ndarray:
    """Points at (about) equal arc length ``≤ spacing`` along a polyline, ends kept."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], max(2, int(np.ceil(s[-1] / spacing)) + 1))
    return np.column_stack([np.interp(t, s, path[:, k]) for k in range(path.shape[1])])


def shorten_path(scenario, path: np.ndarray, project, spacings: tuple[float, ...], *, sweeps: int = 3000,
                 rtol: float = 1e-10) -> np.ndarray:
    """Pull ``path`` taut on the manifold: at each spacing (coarse to fine), resample it and
    move every interior point to the projected midpoint of its neighbours (Jacobi sweeps; where
    that would enter an obstacle, half or a quarter of the way, else not at all) until the length changes by less than ``rtol``. The fixed
    point is a discrete geodesic: equal spacing, and each point's neighbours symmetric about it."""
    for spacing in spacings:
        path = resample(path, spacing)
        path[1:-1] = project(path[1:-1])
        ok = np.concatenate([[True], scenario.is_valid(path[1:-1]), [True]])
        path = path[ok]
        length = np.inf
        for _ in range(sweeps):
            target = 0.5 * (path[:-2] + path[2:])
            for step in (1.0, 0.5, 0.25):      # next to an obstacle, move part of the way
                inner = path[1:-1]
                moved = project(inner + step * (target - inner))
                free = scenario.is_valid(moved)
                inner[free] = moved[free]
                if free.all():
                    break
                target = np.where(free[:, None], inner, target)
            new = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
            if abs(length - new) <= rtol * new:
                break
            length = new
    return path


# ---------------------------------------------------------------------- per scenario
REFERENCE_DIR = Path(cmpbench.scenarios.__file__).resolve().parent / "references"   # package data
#: The splits that get references: the ones the report shows.
REFERENCE_SPLITS = ("test", "hard")
#: Refinement spacings (C-space units) of the revolution-surface references, coarse to fine.
SPHERE_SPACINGS = (0.1, 0.05, 0.02, 0.01)
GEOMETRIC_SPACINGS = (0.4, 0.2, 0.1, 0.05)


def sphere_graph(scenario) -> RevolutionGraph:
    """The reference graph of ``sphere-v1``: 256 azimuths × a π/128 polar spacing."""
    theta = np.linspace(0.0, np.pi, 4001)
    return RevolutionGraph(scenario, np.column_stack([np.sin(theta), np.cos(theta)]), 256, np.pi / 128, _unit)


def _unit(q: np.ndarray) -> np.ndarray:
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def geometric_graph(scenario) -> RevolutionGraph:
    """The reference graph of the sequenced surfaces: 320 azimuths × 0.08 arc length."""
    from cmpbench.scenarios.geometric import A, C, R, Z_EDGE

    rho = np.linspace(np.sqrt((scenario.bounds[2, 1] - C) / A), R, 2001)
    lower = np.column_stack([rho, -(A * rho**2 + C)])
    tube = np.column_stack([np.full(401, R), np.linspace(-Z_EDGE, Z_EDGE, 401)])
    upper = np.column_stack([rho[::-1], A * rho[::-1] ** 2 + C])
    return RevolutionGraph(scenario, np.concatenate([lower, tube[1:], upper[1:]]), 320, 0.08, scenario.closest_points)


def graph_route_length(scenario, graph: RevolutionGraph, a: np.ndarray, b: np.ndarray,
                       spacings: tuple[float, ...]) -> float:
    """Length of ``graph``'s route ``a → b`` pulled taut (:func:`shorten_path`); nan if none."""
    route = graph.route(a, b)
    if route is None:
        return float("nan")
    path = shorten_path(scenario, route, graph.project, spacings)
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def reference_method(scenario) -> dict | None:
    """How ``scenario``'s (a scenario or its id) references are computed and how accurate they
    are (:meth:`Scenario.reference_method`; None: none exist)."""
    if isinstance(scenario, str):
        from cmpbench.registry import make_scenario

        scenario = make_scenario(scenario)
    return scenario.reference_method()


def reference_lengths(scenario, splits=REFERENCE_SPLITS) -> dict:
    """``{split: {query_id: length}}`` for ``scenario`` by its :meth:`Scenario.reference_length`
    (empty where no reference exists)."""
    from tqdm import tqdm

    if scenario.reference_method() is None:
        return {}
    out = {}
    for split in splits:
        queries = scenario.queries(split)
        out[split] = {q.id: round(scenario.reference_length(q.start, q.goal), 9)
                      for q in tqdm(queries, desc=f"{scenario.id} {split} references", leave=False, disable=None)}
    return out


def write_references(scenario) -> Path:
    """Compute and write ``scenarios/references/<id>.json`` (canonical JSON)."""
    body = {"scenario": scenario.id, **scenario.reference_method(), "splits": reference_lengths(scenario)}
    path = REFERENCE_DIR / f"{scenario.id}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(body, indent=1, sort_keys=True) + "\n")
    return path


def load_references() -> dict[tuple[str, str, str], float]:
    """``{(scenario, split, query_id): reference length}`` from every committed file."""
    out = {}
    for path in sorted(REFERENCE_DIR.glob("*.json")):
        body = json.loads(path.read_text())
        for split, rows in body["splits"].items():
            out.update({(body["scenario"], split, qid): float(v) for qid, v in rows.items()})
    return out
