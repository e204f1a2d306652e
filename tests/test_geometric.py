"""geometric-v1 / geometric-obstacles-v1: exact distances against dense sampling, gradients,
the stage API, obstacles, frozen queries."""
import numpy as np
import pytest
import torch

from cmpbench.validator import check_query
from cmpbench.scenarios.geometric import BOXES, GOAL, START, GeometricObstaclesScenario, GeometricScenario


@pytest.fixture(scope="module")
def plain():
    return GeometricScenario()


@pytest.fixture(scope="module")
def boxes():
    return GeometricObstaclesScenario()


def _piece_points(i, t, phi):
    """Points of piece i at parameters t (ρ for the paraboloids, z for the cylinder) and φ."""
    if i == 1:
        return np.stack([2 * np.cos(phi), 2 * np.sin(phi), t], axis=-1)
    sheet = 1.0 if i == 0 else -1.0
    return np.stack([t * np.cos(phi), t * np.sin(phi), sheet * (0.1 * t**2 + 2)], axis=-1)


def _sampled_distance(q, i):
    """Distance from q to piece i by a dense (t, φ) grid, then four rounds of zooming local grids
    (bounded to the piece): no use of the meridian reduction or of the cubic."""
    lo, hi = (-2.4, 2.4) if i == 1 else (2.0, 14.0)
    t, phi = np.meshgrid(np.linspace(lo, hi, 481), np.linspace(-np.pi, np.pi, 361), indexing="ij")
    span_t, span_p = (hi - lo) / 480, 2 * np.pi / 360
    for _ in range(5):
        d = np.linalg.norm(_piece_points(i, t, phi) - q, axis=-1)
        k = np.unravel_index(np.argmin(d), d.shape)
        t0, p0 = t[k], phi[k]
        t, phi = np.meshgrid(np.clip(np.linspace(t0 - 2 * span_t, t0 + 2 * span_t, 41), lo, hi),
                             np.linspace(p0 - 2 * span_p, p0 + 2 * span_p, 41), indexing="ij")
        span_t, span_p = span_t / 10, span_p / 10
    return float(d.min())


def test_distance_matches_dense_sampling(plain):
    rng = np.random.default_rng(3)
    near_edges = np.column_stack([2 + 0.3 * rng.normal(size=(12, 2)), 0.3 * rng.normal(size=12)])
    near_edges = np.column_stack([near_edges[:, 0] * np.cos(near_edges[:, 1]),
                                  near_edges[:, 0] * np.sin(near_edges[:, 1]),
                                  np.where(rng.random(12) < 0.5, 2.4, -2.4) + near_edges[:, 2]])
    q = np.concatenate([rng.uniform(-6, 6, (40, 3)), near_edges,
                        [[0, 0, 0], [0, 0, 5.0], [0.01, 0, -3.0], [1.0, 1.0, 2.6], [6, 6, 6], [6, -6, -6]]])
    ours = plain.manifold_distance(q)
    per_stage = np.array([[_sampled_distance(x, i) for i in range(3)] for x in q])
    brute = per_stage.min(axis=1)
    assert np.all(ours <= brute + 1e-9), "our distance exceeds a sampled surface point's"
    np.testing.assert_allclose(ours, brute, atol=1e-4, rtol=0)
    for i, stage in enumerate(plain.stages):
        np.testing.assert_allclose(stage.distance(q), per_stage[:, i], atol=1e-4, rtol=0)
    gap = np.diff(np.sort(per_stage, axis=1)[:, :2], axis=1)[:, 0]
    clear = gap > 1e-3  # points equidistant from two pieces (e.g. nearest a transition circle) may go either way
    np.testing.assert_array_equal(plain.stage_index(q)[clear], per_stage.argmin(axis=1)[clear])


def test_known_distances(plain):
    q = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [2.0, 0.0, 2.4], [0.0, 0.0, 2.4]])
    np.testing.assert_allclose(plain.manifold_distance(q), [2.0, 1.0, 0.0, 2.0], atol=1e-12)
    np.testing.assert_allclose(plain.manifold_distance(np.array([START, GOAL])), 0.0, atol=1e-12)


def test_torch_gradient_matches_finite_differences(plain):
    rng = np.random.default_rng(4)
    q = torch.tensor(rng.uniform(-5, 5, (12, 3)), dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(plain.manifold_distance_torch, (q,), eps=1e-6, atol=1e-6)
    d = plain.manifold_distance(q)
    np.testing.assert_allclose(d.detach().numpy(), plain.manifold_distance(q.detach().numpy()), atol=1e-12)


def test_signed_constraint_and_projection(plain):
    rng = np.random.default_rng(5)
    on = plain.sample_on_manifold(50, rng)
    normal = plain.constraint_jacobian(on)[:, 0]
    np.testing.assert_allclose(np.linalg.norm(normal, axis=1), 1.0, atol=1e-12)
    for sign in (1.0, -1.0):  # stepping along the normal makes F = ±step exactly (away from creases)
        f = plain.constraint(on + sign * 1e-3 * normal)[:, 0]
        np.testing.assert_allclose(f, sign * 1e-3, atol=1e-9)
    q = rng.uniform(-6, 6, (100, 3))
    f, jac = plain.constraint(q)[:, 0], plain.constraint_jacobian(q)[:, 0]
    p, ok = plain.project(q)
    assert ok
    np.testing.assert_allclose(q - f[:, None] * jac, p, atol=1e-9)  # one Gauss-Newton step lands on p
    np.testing.assert_allclose(plain.manifold_distance(p), 0.0, atol=1e-9)
    assert np.all(f[np.abs(q[:, 2]) < 1] * np.sign(np.hypot(q[:, 0], q[:, 1]) - 2)[np.abs(q[:, 2]) < 1] >= 0)


def test_stage_api(plain):
    rng = np.random.default_rng(6)
    assert [s.name for s in plain.stages] == ["upper", "cylinder", "lower"]
    for i, stage in enumerate(plain.stages):
        x = plain.sample_on_stage(i, 20, rng)
        np.testing.assert_allclose(stage.constraint(x), 0.0, atol=1e-12)
        assert stage.constraint(x[0]).shape == (1,) and stage.constraint_jacobian(x[0]).shape == (1, 3)
        np.testing.assert_array_equal(plain.stage_index(x), i)
        p, ok = stage.project(x + 0.05)
        assert ok and np.allclose(stage.distance(p), 0.0, atol=1e-9)
    for i, z in ((0, 2.4), (1, -2.4)):
        c = plain.sample_transition(i, 30, rng)
        np.testing.assert_allclose(np.hypot(c[:, 0], c[:, 1]), 2.0, atol=1e-12)
        np.testing.assert_allclose(c[:, 2], z)
        np.testing.assert_allclose(plain.stages[i].distance(c), 0.0, atol=1e-12)
        np.testing.assert_allclose(plain.stages[i + 1].distance(c), 0.0, atol=1e-12)
    with pytest.raises(Exception, match="transition index"):
        plain.sample_transition(2, 1, rng)


def test_inner_caps_are_not_part_of_the_union(plain):
    # On the paraboloid's equation but inside the cylinder's radius: not on the manifold.
    q = np.array([[1.0, 0.0, 2.1], [0.0, 0.5, -2.025]])
    assert np.all(plain.manifold_distance(q) > 0.2)


def test_obstacles_exact(boxes):
    rng = np.random.default_rng(7)
    q = rng.uniform(-6, 6, (20000, 3))
    inside = np.zeros(len(q), dtype=bool)
    for zc, hx, hy, hz in BOXES:
        inside |= (np.abs(q[:, 0]) <= hx) & (np.abs(q[:, 1]) <= hy) & (np.abs(q[:, 2] - zc) <= hz)
    np.testing.assert_array_equal(boxes.collision_free(q), ~inside)
    assert not boxes.collision_free(np.array([[0.5, 0.0, 2.0]]))[0]        # closed boxes
    assert boxes.collision_free(np.array([[0.5 + 1e-9, 2.0, 2.0]]))[0]
    c = boxes.clearance(torch.tensor(q)).numpy()
    np.testing.assert_array_equal(c > 0, ~inside)
    # Exact outside: compare with densely sampled box surfaces (grid step h gives error ≤ h·√2/2).
    h = 0.02
    surface = []
    for zc, hx, hy, hz in BOXES:
        lo, hi = np.array([-hx, -hy, zc - hz]), np.array([hx, hy, zc + hz])
        for axis in range(3):
            others = [a for a in range(3) if a != axis]
            g = np.meshgrid(*(np.arange(lo[a], hi[a] + h / 2, h) for a in others), indexing="ij")
            for side in (lo[axis], hi[axis]):
                pts = np.empty(g[0].shape + (3,))
                pts[..., axis], pts[..., others[0]], pts[..., others[1]] = side, g[0], g[1]
                surface.append(pts.reshape(-1, 3))
    surface = np.concatenate(surface)
    free = q[~inside][:60]
    brute = np.array([np.linalg.norm(surface - x, axis=1).min() for x in free])
    c_free = boxes.clearance(torch.tensor(free)).numpy()
    assert np.all(c_free <= brute + 1e-12) and np.all(brute - c_free <= h)
    np.testing.assert_allclose(boxes.clearance(torch.tensor([[0.0, 0.0, 4.0], [3.5, 3.5, 2.0]])).numpy(),
                               [0.5, np.sqrt(9.25)], atol=1e-12)


@pytest.mark.parametrize("cls", [GeometricScenario, GeometricObstaclesScenario])
def test_queries_frozen_and_valid(cls):
    sc = cls()
    test = sc.queries("test")
    assert test[0].id == "paper-0"
    np.testing.assert_array_equal(test[0].start, START)
    np.testing.assert_array_equal(test[0].goal, GOAL)
    assert len(test) >= 21
    stages = {tuple(q.meta["stages"]) for q in test[1:]}
    assert any(a == b for a, b in stages) and any(a != b for a, b in stages)
    for split in ("test", "train", "warmup"):
        qs = sc.queries(split)
        assert qs
        ends = np.concatenate([[q.start for q in qs], [q.goal for q in qs]])
        assert np.all(sc.manifold_distance(ends) <= 1e-6)
        assert sc.is_valid(ends).all()
        assert all(check_query(sc, q) is None for q in qs)
    labelled = np.array([q.meta["stages"] for q in test])
    np.testing.assert_array_equal(sc.stage_index(np.array([q.start for q in test])), labelled[:, 0])
    np.testing.assert_array_equal(sc.stage_index(np.array([q.goal for q in test])), labelled[:, 1])


def test_render(boxes, tmp_path):
    path = np.array([START, [2.0, 0.5, 2.4], [1.9, -0.6, 0.0], [-1.9, 0.6, 0.0], [-1.0, -1.7, -2.4], GOAL])
    boxes.render([path], tmp_path / "geometric.png", title="test")
    assert (tmp_path / "geometric.png").stat().st_size > 10_000


def test_single_state_path_matches_batched(plain):
    """constraint/jacobian/project on one state (what OMPL calls) take a plain-float path."""
    rng = np.random.default_rng(9)
    q = np.concatenate([rng.uniform(-6, 6, (400, 3)), plain.sample_on_manifold(200, rng),
                        plain.sample_on_manifold(200, rng) + 1e-3 * rng.normal(size=(200, 3)),
                        [[0.0, 0.0, 0.0], [0.0, 0.0, 5.0], [2.0, 0.0, 2.4], [1.0, 1.0, -2.6]]])
    for source in [plain, *plain.stages]:
        np.testing.assert_allclose(np.array([source.constraint(x) for x in q]), source.constraint(q), atol=1e-13)
        np.testing.assert_allclose(np.array([source.constraint_jacobian(x) for x in q]),
                                   source.constraint_jacobian(q), atol=1e-7)
        np.testing.assert_allclose(np.array([source.project(x)[0] for x in q]), source.project(q)[0], atol=1e-12)
