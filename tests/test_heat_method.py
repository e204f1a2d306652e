"""heat-method: exact geodesic length on a sphere mesh, paths on the surface, bunny queries."""
from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest
import torch
import trimesh

from cmpbench.registry import make_planner, make_scenario
from cmpbench.scenario import Scenario
from cmpbench.testing import check_planner
from cmpbench.types import Budget, CmpbenchError, Query
from cmpbench.validator import validate


class MeshSphere(Scenario):
    """The unit sphere as an icosphere mesh (subdivisions 5, 20 480 faces)."""

    id = "mesh-sphere-test"
    capabilities = frozenset({"implicit_constraint", "mesh_surface"})
    manifold_lipschitz = 1.0     # |‖q‖ − 1| is 1-Lipschitz: the validator certifies its segments

    def __init__(self) -> None:
        mesh = trimesh.creation.icosphere(subdivisions=5)
        self.vertices, self.faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
        self.mesh = mesh
        self.dim, self.constraint_dim = 3, 1
        self.bounds = np.array([[-1.5, 1.5]] * 3)
        self.tolerance, self.resolution, self.goal_radius = 0.01, 0.01, 1e-9

    def manifold_distance_torch(self, q):
        return (q.norm(dim=-1) - 1.0).abs()

    def constraint(self, q):
        return np.linalg.norm(q, axis=-1, keepdims=True) - 1.0

    def constraint_jacobian(self, q):
        return (q / np.linalg.norm(q, axis=-1, keepdims=True))[..., None, :]

    def sample_on_manifold(self, n, rng):
        x = rng.normal(size=(n, 3))
        return x / np.linalg.norm(x, axis=1, keepdims=True)

    def queries(self, split="test"):
        rng = np.random.default_rng(3)
        pts = self.sample_on_manifold(8, rng)
        return [Query("pole-to-pole", np.array([0.0, 0, 1]), np.array([0.0, 0, -1]))] + [
            Query(f"q{i}", pts[2 * i], pts[2 * i + 1]) for i in range(4)]


@pytest.fixture(scope="module")
def sphere_planner():
    sc = MeshSphere()
    planner = make_planner("heat-method")
    planner.setup(sc, seed=0)
    return sc, planner


def test_pole_to_pole_length_is_pi(sphere_planner):
    sc, planner = sphere_planner
    query = sc.queries()[0]
    result = planner.solve(query, Budget(5.0))
    v = validate(sc, query, result.waypoints, result.claimed_solved)
    assert v.status == "success", v.reason
    assert abs(v.length - np.pi) < 0.01 * np.pi
    assert not result.extras["fallback"]


def test_random_pairs_follow_great_circles(sphere_planner):
    sc, planner = sphere_planner
    for query in sc.queries()[1:]:
        result = planner.solve(query, Budget(5.0))
        v = validate(sc, query, result.waypoints, result.claimed_solved)
        assert v.status == "success", v.reason
        wp = result.waypoints
        vs, vg = sc.vertices[result.extras["v_start"]], sc.vertices[result.extras["v_goal"]]
        on_mesh = np.linalg.norm(np.diff(wp[1:-1], axis=0), axis=1).sum()
        assert abs(on_mesh - np.arccos(vs @ vg)) < 0.01 * np.arccos(vs @ vg)   # geodesic between the vertices
        snap = np.linalg.norm(query.start - vs) + np.linalg.norm(query.goal - vg)
        exact = np.arccos(np.clip(query.start @ query.goal, -1, 1))
        assert v.length <= 1.01 * exact + 2 * snap          # the snap to vertices costs at most a detour


def test_path_lies_on_the_mesh_surface(sphere_planner):
    sc, planner = sphere_planner
    query = sc.queries()[1]
    wp = planner.solve(query, Budget(5.0)).waypoints
    t = np.linspace(0, 1, 5)[:, None]
    chords = wp[1:-2, None] + t * (wp[2:-1, None] - wp[1:-2, None])  # segments between mesh-edge points
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(sc.vertices.astype(np.float32)), o3d.core.Tensor(sc.faces.astype(np.uint32)))
    dist = scene.compute_distance(o3d.core.Tensor(chords.reshape(-1, 3).astype(np.float32))).numpy()
    assert dist.max() < 1e-6    # on the mesh to float32 rounding (its d_M to the sphere is ~1e-4)


def test_fixed_seed_gives_same_path(sphere_planner):
    sc, planner = sphere_planner
    query = sc.queries()[2]
    a = planner.solve(query.with_seed(7), Budget(5.0)).waypoints
    b = planner.solve(query.with_seed(7), Budget(5.0)).waypoints
    assert np.array_equal(a, b)


def test_non_mesh_scenario_is_skipped_with_reason():
    ok, reason = make_planner("heat-method").supports(make_scenario("sphere-v1"))
    assert not ok and "mesh_surface" in reason and "sphere-v1" in reason


def test_conformance_on_mesh_sphere():
    check_planner("heat-method", MeshSphere())


@pytest.fixture(scope="module")
def bunny():
    try:
        sc = make_scenario("bunny-v1")
        sc.queries("test")
    except (ImportError, CmpbenchError) as err:  # not landed yet: its module or query file is missing
        pytest.skip(f"bunny-v1 not available: {err}")
    return sc


def test_solves_every_bunny_test_query(bunny):
    torch.set_num_threads(1)
    planner = make_planner("heat-method")
    planner.setup(bunny, seed=0)
    statuses = [validate(bunny, q, *(lambda r: (r.waypoints, r.claimed_solved))(planner.solve(q, Budget(10.0))))
                for q in bunny.queries("test")]
    failed = [(q.id, v.reason) for q, v in zip(bunny.queries("test"), statuses) if v.status != "success"]
    assert not failed, failed


def test_conformance_on_bunny(bunny):
    check_planner("heat-method", bunny)
