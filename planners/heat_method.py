"""``heat-method``: discrete geodesic paths on a triangle mesh (Crane, Weischedel & Wardetzky 2013; the paper's *HM*).

Crane et al.'s heat method (2013) through potpourri3d (geometry-central). ``setup`` builds and
factorises the mesh's heat and Poisson systems (``MeshHeatMethodDistanceSolver``) and the
edge-flip geodesic solver once; the harness times it separately. Each ``solve``:

1. snaps start and goal to their nearest mesh vertices;
2. solves for the heat-method distance ``φ`` from the goal vertex (two back-substitutions);
3. descends ``φ`` from the start vertex along mesh edges, always to the neighbour with the
   smallest ``φ`` — the paper's use of the distance field as a planner's value function. This
   chain of vertices picks the route (which side of an ear, say); it zig-zags along edges;
4. straightens that chain into a locally shortest geodesic with potpourri3d's
   ``EdgeFlipGeodesicSolver.find_geodesic_path_poly`` (Sharp & Crane 2020), keeping its route.
   The result is a polyline whose vertices lie on mesh edges and whose segments cross mesh
   faces, so the path lies on the surface exactly, not just at its vertices;
5. prepends and appends the exact query start and goal.

The heat method's distance is approximate: if the descent reaches a vertex with no lower
neighbour before the goal (a spurious local minimum of ``φ``), the chain falls back to
geometry-central's Dijkstra path, and ``extras["fallback"]`` says so.

The planner needs a scenario with capability ``"mesh_surface"``, which declares the mesh as
``vertices`` ``[V, 3]`` and ``faces`` ``[F, 3]`` (``bunny-v1``); any other scenario is
reported ``skipped``.
"""
from __future__ import annotations

import numpy as np
import potpourri3d as pp3d
from scipy.sparse import coo_matrix
from scipy.spatial import cKDTree

from cmpbench.planner import Planner
from cmpbench.scenario import Scenario
from cmpbench.types import Budget, CmpbenchError, PlanResult, Query


class HeatMethodPlanner(Planner):
    id = "heat-method"
    capabilities = frozenset({"mesh_surface"})

    def __init__(self, *, t_coef: float = 1.0) -> None:
        self.t_coef = t_coef  # heat-flow time as a multiple of the squared mean edge length

    def supports(self, scenario: Scenario) -> tuple[bool, str | None]:
        ok, _ = super().supports(scenario)
        if not ok:
            return False, (f"heat-method plans on a triangle mesh; {scenario.id} is not a mesh surface "
                           "(it lacks capability 'mesh_surface' with `vertices` and `faces`)")
        return True, None

    def setup(self, scenario: Scenario, *, seed: int, device: str = "cpu") -> None:
        super().setup(scenario, seed=seed, device=device)
        vertices = np.ascontiguousarray(scenario.vertices, dtype=np.float64)   # what "mesh_surface" declares
        faces = np.ascontiguousarray(scenario.faces, dtype=np.int64)
        if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
            raise CmpbenchError(f"{scenario.id}: mesh must be vertices [V, 3] and faces [F, 3], got "
                                f"{list(vertices.shape)} and {list(faces.shape)}")
        self._vertices = vertices
        self._heat = pp3d.MeshHeatMethodDistanceSolver(vertices, faces, t_coef=self.t_coef)
        self._flip = pp3d.EdgeFlipGeodesicSolver(vertices, faces)
        self._tree = cKDTree(vertices)
        edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
        n = len(vertices)
        adj = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
        adj = (adj + adj.T).tocsr()
        self._nbr_ptr, self._nbr_idx = adj.indptr, adj.indices

    def solve(self, query: Query, budget: Budget) -> PlanResult:
        v_start, v_goal = (int(i) for i in self._tree.query(np.stack([query.start, query.goal]))[1])
        phi = self._heat.compute_distance(v_goal)
        chain = self._descend(phi, v_start, v_goal)
        if v_start == v_goal:
            surface = self._vertices[[v_start]]
        elif chain is None:
            surface = self._flip.find_geodesic_path(v_start, v_goal)
        else:
            surface = self._flip.find_geodesic_path_poly(chain)
        waypoints = np.concatenate([query.start[None], surface, query.goal[None]])
        return PlanResult(waypoints, True, {"v_start": v_start, "v_goal": v_goal, "fallback": chain is None,
                                            "descent_vertices": 0 if chain is None else len(chain),
                                            "heat_distance": float(phi[v_start])})

    def _descend(self, phi: np.ndarray, v: int, goal: int) -> list[int] | None:
        """Steepest descent of ``φ`` along edges from ``v``; None at a spurious local minimum."""
        chain = [v]
        ptr, idx = self._nbr_ptr, self._nbr_idx
        while v != goal:
            nbrs = idx[ptr[v]:ptr[v + 1]]
            best = nbrs[np.argmin(phi[nbrs])]
            if phi[best] >= phi[v]:
                return None
            v = int(best)
            chain.append(v)
        return chain
