"""The field along a certified path (the diagnostic of the planning rule): its gradient is the
derivative of its value, the eq. 14 loop on it plans a query whose path passes an obstacle, and
the clearance band raises the clearance of a path that grazes one, on the manifold."""
import numpy as np
import pytest

from cmpbench import Query, make_scenario, validate
from cmpbench.planners.cntfields.config import config_for
from cmpbench.planners.cntfields.data import speed_labels
from cmpbench.planners.cntfields.loop import bidirectional_descent, euclidean_field
from cmpbench.planners.cntfields.path_field import PathField, clearance_band

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def arc(a: np.ndarray, b: np.ndarray, n: int = 200) -> np.ndarray:
    """The great-circle arc from ``a`` to ``b`` on the unit sphere."""
    omega = np.arccos(np.clip(a @ b, -1, 1))
    t = np.linspace(0, 1, n)[:, None]
    return (np.sin((1 - t) * omega) * a + np.sin(t * omega) * b) / np.sin(omega)


@pytest.fixture(scope="module")
def sphere():
    return make_scenario("sphere-v1")


def through_the_gap():
    """North pole → equator in the gap (azimuth 0) → south pole: the only way past the band."""
    north, gap, south = np.array([0.0, 0, 1]), np.array([1.0, 0, 0]), np.array([0.0, 0, -1])
    return np.concatenate([arc(north, gap), arc(gap, south)[1:]])


def test_the_gradient_is_the_derivative_of_the_value(sphere):
    cfg = config_for("sphere-v1", "cntfields")
    path = through_the_gap()
    field = PathField(sphere, path, lambda q: np.ones(len(q)), spacing=cfg.alpha / 5, sigma=cfg.alpha)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q0 = path[rng.integers(20, 180)] + rng.normal(scale=0.02, size=3)
        q_t = path[rng.integers(220, 380)] + rng.normal(scale=0.02, size=3)
        _, _, g0, g_t = field(q0[None], q_t[None])
        h = 1e-6
        for j in range(3):
            e = np.eye(3)[j] * h
            d0 = (field.value(q0 + e, q_t) - field.value(q0 - e, q_t)) / (2 * h)
            d_t = (field.value(q0, q_t + e) - field.value(q0, q_t - e)) / (2 * h)
            assert abs(d0 - g0[0, j]) < 1e-5 and abs(d_t - g_t[0, j]) < 1e-5


def test_the_loop_on_the_field_of_a_path_through_the_gap_plans_pole_to_pole(sphere):
    """The field of a path through the band's gap, the labels' speed, cntfields' settings: the
    loop plans the query the straight-line field cannot (the null baseline stalls at the poles)."""
    cfg = config_for("sphere-v1", "cntfields")
    query = Query("poles", np.array([0.0, 0, 1]), np.array([0.0, 0, -1]))
    speed = lambda q: speed_labels(sphere, q, cfg)     # noqa: E731
    field = PathField(sphere, through_the_gap(), speed, spacing=cfg.alpha / 5, sigma=cfg.alpha)
    kwargs = dict(alpha=cfg.alpha, goal_radius=cfg.goal_radius, max_iterations=cfg.max_iterations)
    result = bidirectional_descent(sphere, query.start[None], query.goal[None], field, **kwargs)[0]
    verdict = validate(sphere, query, result.waypoints, result.claimed_solved)
    assert verdict.status == "success", verdict.reason
    assert np.pi <= verdict.length < 1.05 * np.pi
    null = bidirectional_descent(sphere, query.start[None], query.goal[None], euclidean_field, **kwargs)[0]
    assert not null.claimed_solved


def test_the_band_moves_a_grazing_path_away_from_the_obstacle_on_the_manifold(sphere):
    """A path through the gap 0.02 rad inside its edge (clearance ~0.02) is pushed toward 0.1:
    every interior point gains clearance, stays on the sphere, and the band is still valid."""
    north, south = np.array([0.0, 0, 1]), np.array([0.0, 0, -1])
    edge = 0.35 - 0.02                       # GAP_HALF_ANGLE - 0.02
    side = np.array([np.cos(edge), np.sin(edge), 0.0])
    path = np.concatenate([arc(north, side, 60), arc(side, south, 60)[1:]])
    before = sphere.obstacle_distance(path[1:-1], 1.0).min()
    for tangent in (False, True):
        band = clearance_band(sphere, path, target=0.1, tangent_differences=tangent)
        after = sphere.obstacle_distance(band[1:-1], 1.0).min()
        assert after > before + 0.05, (tangent, before, after)
        assert np.abs(np.linalg.norm(band, axis=1) - 1).max() < 1e-9
        assert sphere.is_valid(band).all() and np.array_equal(band[0], north) and np.array_equal(band[-1], south)
