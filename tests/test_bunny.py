"""bunny-v1: exact point-to-mesh distance against a brute force, signs, gradients, sampler,
frozen queries, conformance."""

import fast_simplification
import numpy as np
import open3d as o3d
import pytest
import torch

from cmpbench.validator import check_query
from cmpbench.scenarios.bunny import MIN_SEPARATION, BunnyScenario, TriangleMeshDistance


@pytest.fixture(scope="module")
def bunny():
    return BunnyScenario()


@pytest.fixture(scope="module")
def small(bunny):
    """The bunny decimated to ~400 faces: small enough for the brute force, still non-convex."""
    v, f = fast_simplification.simplify(bunny.vertices, bunny.faces.astype(np.int32), target_count=400)
    return TriangleMeshDistance(v, f)


def _segment_closest(q, a, b):
    t = np.clip(((q - a) * (b - a)).sum(-1) / ((b - a) ** 2).sum(-1), 0.0, 1.0)
    return a + t[..., None] * (b - a)


def brute_force_distance(q, vertices, faces):
    """Exact float64 distance from each q to the mesh, over every triangle: the closest point is
    the plane foot when its barycentric coordinates are all ≥ 0 (face region), otherwise the
    nearest of the three edge-segment closest points (edge and vertex regions)."""
    tri = np.asarray(vertices, np.float64)[faces]                       # [F, 3, 3]
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    out = np.empty(len(q))
    for k, x in enumerate(q):
        foot = x - ((x - a) * n).sum(1)[:, None] * n
        bary = np.stack([(np.cross(c - b, foot - b) * n).sum(1), (np.cross(a - c, foot - c) * n).sum(1),
                         (np.cross(b - a, foot - a) * n).sum(1)], axis=1)
        edge = np.stack([_segment_closest(x, a, b), _segment_closest(x, b, c), _segment_closest(x, c, a)])
        edge_d = np.linalg.norm(edge - x, axis=2).min(axis=0)
        d = np.where(np.all(bary >= 0, axis=1), np.linalg.norm(foot - x, axis=1), edge_d)
        out[k] = d.min()
    return out


def _test_points(mesh, rng, n):
    """Uniform points in the box, points near the surface, and exactly at vertices/edge midpoints."""
    verts = mesh.vertices
    edge_mid = (verts[mesh.faces[:, 0]] + verts[mesh.faces[:, 1]]) / 2
    return np.concatenate([rng.uniform(-0.6, 0.6, (n, 3)), mesh.sample(n, rng) + 0.01 * rng.normal(size=(n, 3)),
                           verts[rng.choice(len(verts), 10)], edge_mid[rng.choice(len(edge_mid), 10)],
                           verts[rng.choice(len(verts), 10)] + 1e-3 * rng.normal(size=(10, 3))])


def _assert_exact(ours, brute):
    np.testing.assert_allclose(ours, brute, atol=1e-6, rtol=0)
    # The float64 refinement makes almost all distances exact to rounding; only float32 near-ties
    # between triangles may pick a neighbour (error ~1e-7). A float32-only path fails this.
    assert np.mean(np.abs(ours - brute) <= 1e-12) >= 0.95


def test_distance_matches_brute_force_on_small_mesh(small):
    q = _test_points(small, np.random.default_rng(0), 200)
    _assert_exact(small.distance(q), brute_force_distance(q, small.vertices, small.faces))


def test_distance_matches_brute_force_on_bunny(bunny):
    q = _test_points(bunny.mesh, np.random.default_rng(1), 30)
    _assert_exact(bunny.manifold_distance(q), brute_force_distance(q, bunny.vertices, bunny.faces))


def test_sign_and_constraint(bunny, small):
    rng = np.random.default_rng(2)
    for mesh in (small, bunny.mesh):
        q = _test_points(mesh, rng, 200)
        f, grad = mesh.signed_distance(q)
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)),
                            o3d.core.Tensor(mesh.faces.astype(np.uint32)))
        inside = scene.compute_occupancy(o3d.core.Tensor(q.astype(np.float32)), nsamples=3).numpy() > 0.5
        away = np.abs(f) > 1e-4
        np.testing.assert_array_equal((f < 0)[away], inside[away])
        np.testing.assert_allclose(np.linalg.norm(grad, axis=1), 1.0, atol=1e-12)
    # One Gauss-Newton step on the signed distance lands on the closest point.
    q = bunny.sample_on_manifold(50, rng) + 0.02 * rng.normal(size=(50, 3))
    f, jac = bunny.constraint(q)[:, 0], bunny.constraint_jacobian(q)[:, 0]
    p, ok = bunny.project(q)
    assert ok
    np.testing.assert_allclose(q - f[:, None] * jac, p, atol=1e-12)
    np.testing.assert_allclose(bunny.manifold_distance(p), 0.0, atol=1e-7)


def test_jacobian_on_surface_is_face_normal(bunny):
    rng = np.random.default_rng(3)
    q = bunny.sample_on_manifold(100, rng)
    _, face, _ = bunny.mesh.closest(q)
    jac = bunny.constraint_jacobian(q)
    assert jac.shape == (100, 1, 3) and bunny.constraint_jacobian(q[0]).shape == (1, 3)
    interior = bunny.manifold_distance(q) <= 1e-12
    assert interior.mean() > 0.5
    np.testing.assert_allclose(jac[interior, 0], bunny.mesh.face_normals[face[interior]], atol=1e-12)
    np.testing.assert_allclose(bunny.normals(q)[interior], bunny.mesh.face_normals[face[interior]], atol=1e-12)


def test_torch_gradient_matches_finite_differences(bunny):
    rng = np.random.default_rng(4)
    q = bunny.sample_on_manifold(10, rng) + 0.03 * rng.normal(size=(10, 3))
    qt = torch.tensor(q, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(bunny.manifold_distance_torch, (qt,), eps=1e-6, atol=1e-5)
    d = bunny.manifold_distance(qt)
    d.sum().backward()
    p = bunny.mesh.closest_points(q)
    np.testing.assert_allclose(qt.grad.numpy(), (q - p) / np.linalg.norm(q - p, axis=1, keepdims=True), atol=1e-12)
    on = torch.tensor(bunny.sample_on_manifold(5, rng), requires_grad=True)
    bunny.manifold_distance(on).sum().backward()
    assert torch.all(on.grad == 0)  # the kink's subgradient 0, never NaN
    f32 = bunny.manifold_distance(torch.tensor(q, dtype=torch.float32))
    assert f32.dtype == torch.float32


def test_sampler_is_area_uniform(bunny):
    rng = np.random.default_rng(5)
    x = bunny.sample_on_manifold(20000, rng)
    np.testing.assert_allclose(bunny.manifold_distance(x), 0.0, atol=1e-7)
    _, face, _ = bunny.mesh.closest(x)
    upper = bunny.mesh.vertices[bunny.faces].mean(axis=1)[:, 1] > 0  # faces above y = 0
    share = bunny.mesh.face_areas[upper].sum() / bunny.mesh.face_areas.sum()
    observed = upper[face].mean()
    assert abs(observed - share) < 4 * np.sqrt(share * (1 - share) / len(x))


def test_queries_frozen_and_valid(bunny):
    sizes = {split: len(bunny.queries(split)) for split in ("test", "train", "warmup")}
    assert sizes["test"] == 100 and sizes["train"] > 0 and sizes["warmup"] > 0
    for split in sizes:
        qs = bunny.queries(split)
        starts, goals = np.array([q.start for q in qs]), np.array([q.goal for q in qs])
        assert np.all(bunny.manifold_distance(np.concatenate([starts, goals])) <= 1e-6)
        assert bunny.is_valid(np.concatenate([starts, goals])).all()
        assert np.all(np.linalg.norm(starts - goals, axis=1) >= MIN_SEPARATION)
        assert all(check_query(bunny, q) is None for q in qs)
    test_ends = {tuple(q.start) for q in bunny.queries("test")}
    assert not test_ends & {tuple(q.start) for q in bunny.queries("train")}


def test_fits_the_unit_box():
    sc = BunnyScenario()
    assert np.abs(sc.vertices).max() == pytest.approx(0.5)
    assert np.all(sc.in_bounds(sc.vertices))


def test_render(bunny, tmp_path):
    q = bunny.queries("test")[0]
    path = bunny.project(q.start + np.linspace(0, 1, 30)[:, None] * (q.goal - q.start))[0]
    bunny.render([path], tmp_path / "bunny.png", title="test")
    assert (tmp_path / "bunny.png").stat().st_size > 10_000


def test_single_state_path_matches_batched(bunny):
    """constraint/jacobian/project on one state (what OMPL calls) take a plain-float path."""
    rng = np.random.default_rng(8)
    mesh = bunny.mesh
    q = np.concatenate([rng.uniform(-0.6, 0.6, (300, 3)), mesh.sample(200, rng),
                        mesh.sample(200, rng) + 1e-3 * rng.normal(size=(200, 3)), mesh.vertices[:50],
                        (mesh.vertices[mesh.faces[:50, 0]] + mesh.vertices[mesh.faces[:50, 1]]) / 2])
    np.testing.assert_allclose(np.array([bunny.constraint(x) for x in q]), bunny.constraint(q), atol=1e-14)
    np.testing.assert_allclose(np.array([bunny.constraint_jacobian(x) for x in q]), bunny.constraint_jacobian(q),
                               atol=1e-9)
    np.testing.assert_allclose(np.array([bunny.project(x)[0] for x in q]), bunny.project(q)[0], atol=1e-14)


def test_bad_input_is_a_clear_error(bunny):
    from cmpbench.types import CmpbenchError

    with pytest.raises(CmpbenchError, match=r"shape \[N, 3\]"):
        bunny.manifold_distance(torch.zeros(4, 2))
    with pytest.raises(CmpbenchError, match=r"shape \[N, 3\]"):
        bunny.constraint(np.zeros((4, 2)))
    open_mesh = bunny.faces[1:]  # one face removed: three edges lose their second face
    with pytest.raises(CmpbenchError, match="not closed"):
        TriangleMeshDistance(bunny.vertices, open_mesh)
