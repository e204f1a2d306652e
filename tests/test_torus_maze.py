"""torus-maze-*: the maze generator, the torus geometry (exact where it has a closed form) and
the certified segment check (planted sub-resolution violations, certified vs dense)."""
import numpy as np
import pytest

from cmpbench import make_scenario
from cmpbench.scenario import file_sha256
from cmpbench.scenarios.torus_maze import R_MAJOR, R_MINOR, TWO_PI, generate_maze, torus_angles, torus_point
from cmpbench.testing import check_scenario, finite_difference_jacobian

IDS = ["torus-maze-n4-v1", "torus-maze-n8-v1", "torus-maze-n16-v1"]


@pytest.fixture(scope="module", params=IDS)
def maze(request):
    return make_scenario(request.param)


@pytest.fixture(scope="module")
def n8():
    return make_scenario("torus-maze-n8-v1")


def pixel_point(sc, theta_pix, phi_pix):
    """Torus points at fractional pixel coordinates (pixel i spans [i, i + 1))."""
    scale = TWO_PI / sc.pixels
    return torus_point(np.asarray(theta_pix, float) * scale, np.asarray(phi_pix, float) * scale)


def test_maze_generator_is_seeded_and_perfect():
    a, b = generate_maze(8, 3), generate_maze(8, 3)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, generate_maze(8, 4))
    for n in (5, 8, 16):
        free = ~generate_maze(n, n)
        # n² cells and n² − 1 passages: a spanning tree of the periodic cell grid ...
        assert free.sum() == 2 * n * n - 1
        assert free[1::2, 1::2].all() and not free[::2, ::2].any()
        # ... and a tree of pixels: connected with one edge fewer than pixels (no loops)
        edges = (free & np.roll(free, -1, 0)).sum() + (free & np.roll(free, -1, 1)).sum()
        assert edges == free.sum() - 1


def test_maze_wraps_round_the_torus(maze):
    """The maze is periodic: some passages cross the seam θ = 0 or φ = 0 (pixel row/column 0)."""
    assert (~maze.walls[0, 1::2]).any() or (~maze.walls[1::2, 0]).any()
    assert np.isfinite(maze.maze_steps[np.ix_((~maze.walls).ravel(), (~maze.walls).ravel())]).all()


def test_every_query_is_solvable_and_far_through_the_maze(maze):
    for split in ("test", "train", "warmup", "hard"):
        for q in maze.queries(split):
            ends = np.stack([q.start, q.goal])
            assert maze.collision_free(ends).all() and maze.manifold_distance(ends).max() < 1e-9
            steps = maze.steps_between(q.start, q.goal)
            assert np.isfinite(steps) and steps >= maze.min_maze_steps and steps == q.meta["maze_steps"]
    diameter = maze.queries("test")[0]
    assert diameter.id == "diameter"
    n = maze.pixels
    cells = [(2 * a + 1) * n + 2 * b + 1 for a in range(maze.n_cells) for b in range(maze.n_cells)]
    assert diameter.meta["maze_steps"] == maze.maze_steps[np.ix_(cells, cells)].max()


def test_distance_constraint_and_projection_are_exact(n8):
    q = np.array([[R_MAJOR + R_MINOR + 0.3, 0, 0], [0, 0, 0], [R_MAJOR, 0, 0], [0, -R_MAJOR, 0.5],
                  [0, R_MAJOR - R_MINOR, 0], [1.0, 1.0, 2.0]])
    expect = [0.3, R_MAJOR - R_MINOR, R_MINOR, R_MINOR - 0.5, 0.0, abs(np.hypot(np.sqrt(2) - R_MAJOR, 2.0) - R_MINOR)]
    assert np.allclose(n8.manifold_distance(q), expect, atol=1e-15)
    assert np.allclose(n8.constraint(q)[:, 0], [0.3, 1.0, -1.0, -0.5, 0.0, expect[-1]], atol=1e-15)
    rng = np.random.default_rng(0)
    p = torus_point(rng.uniform(0, TWO_PI, 500), rng.uniform(0, TWO_PI, 500))
    assert n8.manifold_distance(p).max() < 1e-15
    normal = np.column_stack([p[:, :2] - R_MAJOR * p[:, :2] / np.hypot(p[:, 0], p[:, 1])[:, None], p[:, 2]]) / R_MINOR
    off = p + rng.uniform(-0.4, 0.4, (500, 1)) * normal
    assert np.allclose(n8.project(off)[0], p, atol=1e-12)
    assert np.allclose(n8.manifold_distance(off), np.linalg.norm(off - p, axis=1), atol=1e-12)
    assert not n8.project(np.array([0.0, 0.0, 1.0]))[1] and not n8.project(np.array([0.0, R_MAJOR, 0.0]))[1]


def test_jacobian_matches_finite_differences(n8):
    rng = np.random.default_rng(1)
    q = torus_point(rng.uniform(0, TWO_PI, 50), rng.uniform(0, TWO_PI, 50)) + rng.normal(0, 0.3, (50, 3))
    assert np.abs(n8.constraint_jacobian(q) - finite_difference_jacobian(n8, q)).max() < 1e-7


def test_angles_map_onto_the_demo_parameter_square(n8):
    theta, phi = torus_angles(torus_point(np.array([0.0, np.pi / 2, np.pi, 1.5 * np.pi]), np.array([0.0, 1.0, 2.0, 4.0])))
    assert np.allclose(theta, [0, np.pi / 2, np.pi, 1.5 * np.pi]) and np.allclose(phi, [0, 1, 2, 4])


def test_clearance_is_a_lower_bound_on_the_distance_to_the_walls(n8):
    rng = np.random.default_rng(2)
    q = n8.sample_on_manifold(300, rng) + rng.normal(0, 0.02, (300, 3))
    c = n8.clearance_numpy(q)
    # points of the walls' 3-D regions (tube radii 0.5 … 1.5): their nearest is an upper bound
    i, j = np.nonzero(n8.walls)
    k = rng.integers(len(i), size=40000)
    wall = torus_point((i[k] + rng.random(40000)) * TWO_PI / n8.pixels, (j[k] + rng.random(40000)) * TWO_PI / n8.pixels)
    core = np.column_stack([wall[:, :2] * R_MAJOR / np.hypot(wall[:, 0], wall[:, 1])[:, None], np.zeros(40000)])
    wall = core + (wall - core) * rng.uniform(0.5, 1.5, (40000, 1))
    assert n8.collision_free(wall).sum() == 0
    nearest = np.sqrt(((q[:, None] - wall[None]) ** 2).sum(-1)).min(axis=1)
    free = n8.collision_free(q)
    assert (c[free] <= nearest[free]).all() and (c[~free] <= 0).all()
    assert np.median(c[free] / nearest[free]) > 0.5         # and not a useless one


def corner_cuts(sc, eps=5e-4):
    """Segments shorter than the resolution between two free pixels that meet at a corner,
    cutting through the blocked pixel diagonal to them (the corner of a wall post)."""
    n, walls, out = sc.pixels, sc.walls, []
    for i in range(n):
        for j in range(n):
            for si in (1, -1):
                for sj in (1, -1):
                    p1, p2, pb = ((i + si) % n, j), (i, (j + sj) % n), ((i + si) % n, (j + sj) % n)
                    if walls[pb] and not walls[p1] and not walls[p2]:
                        corner = np.array([i + (si > 0), j + (sj > 0)], float)
                        a = corner + eps * np.array([3 * si, -sj]) * n / TWO_PI
                        b = corner + eps * np.array([-si, 3 * sj]) * n / TWO_PI
                        out.append((pixel_point(sc, [a[0]], [a[1]])[0], pixel_point(sc, [b[0]], [b[1]])[0]))
    return np.array([x for x, _ in out]), np.array([y for _, y in out])


def test_planted_sub_resolution_violations_are_all_rejected(maze):
    a, b = corner_cuts(maze)
    assert len(a) >= 10
    assert np.linalg.norm(b - a, axis=1).max() < maze.resolution
    assert maze.collision_free(a).all() and maze.collision_free(b).all()
    assert not maze.collision_free((a + b) / 2).any()            # each one truly crosses a wall
    reasons = maze.certify_segments(a, b)
    assert all("in collision" in r for r in reasons)
    # residual: both ends inside the tube just within tolerance, the chord sags past it
    rng = np.random.default_rng(3)
    free = maze.sample_on_manifold(200, rng)
    theta, phi = torus_angles(free)
    h = 0.9 * maze.resolution / R_MINOR                           # θ-step of the chord (rad)
    s = R_MINOR - (maze.tolerance - 4e-6)

    def inner(t):
        rho = R_MAJOR + s * np.cos(t)
        return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), s * np.sin(t)])

    a, b = inner(theta - h / 2), inner(theta + h / 2)
    keep = maze.collision_free(a) & maze.collision_free(b) & maze.collision_free((a + b) / 2)
    a, b = a[keep], b[keep]
    assert len(a) >= 50 and np.linalg.norm(b - a, axis=1).max() < maze.resolution
    assert maze.manifold_distance(np.concatenate([a, b])).max() <= maze.tolerance
    assert (maze.manifold_distance((a + b) / 2) > maze.tolerance).all()
    assert all("leaves the manifold" in r for r in maze.certify_segments(a, b))


def test_certified_never_accepts_what_a_dense_check_rejects(maze):
    rng = np.random.default_rng(4)
    n = 1000
    a = maze.sample_on_manifold(n, rng)
    tangent = maze.tangent_projection(a, rng.normal(size=(n, 3)))
    direction = tangent / np.linalg.norm(tangent, axis=1, keepdims=True)
    b = a + direction * rng.uniform(0.01, 0.4, (n, 1))
    b = np.where(rng.random((n, 1)) < 0.5, maze.project(b)[0], b)    # half end on the torus
    certified = np.array([not r for r in maze.certify_segments(a, b)])
    dense_ok = np.empty(n, bool)
    for k in range(n):
        step = max(2, int(np.ceil(np.linalg.norm(b[k] - a[k]) / 1e-4)) + 1)
        line = a[k] + np.linspace(0, 1, step)[:, None] * (b[k] - a[k])
        dense_ok[k] = maze.is_valid(line).all() and maze.manifold_distance(line).max() <= maze.tolerance
    assert not (certified & ~dense_ok).any()                      # zero false accepts
    assert certified.sum() > 0.2 * n and (~dense_ok).sum() > 0.2 * n   # both outcomes are exercised


def test_scenario_kit_passes(maze):
    check_scenario(maze)


def test_query_files_are_pinned(maze):
    """(Regenerating them byte for byte from their seeds: tests/test_conformance.py.)"""
    assert file_sha256(maze.query_file) == maze.query_sha256


def test_one_state_fast_paths_agree_with_the_batched_ones(maze):
    rng = np.random.default_rng(5)
    q = maze.sample_on_manifold(300, rng) + rng.normal(0, 0.3, (300, 3))
    assert np.array_equal([maze.collision_free(x[None])[0] for x in q], maze.collision_free(q))
    assert np.allclose([maze.project(x)[0] for x in q], maze.project(q)[0], atol=1e-14)


def test_render_draws_the_maze_and_paths(tmp_path):
    sc = make_scenario("torus-maze-n4-v1")
    q = sc.queries("test")[1]
    sc.render([np.stack([q.start, q.goal])], tmp_path / "a.png", labels=["chord"])
    sc.render([], tmp_path / "b.png")
    assert (tmp_path / "a.png").stat().st_size > 10_000 and (tmp_path / "b.png").exists()
