"""The validator on hand-made paths, where the right verdict is known exactly."""
import numpy as np
import pytest

from cmpbench import Query, validate
from cmpbench.validator import densify, path_length


def meridian(azimuth, t0=0.0, t1=np.pi, n=200):
    t = np.linspace(t0, t1, n)
    return np.stack([np.sin(t) * np.cos(azimuth), np.sin(t) * np.sin(azimuth), np.cos(t)], axis=1)


POLES = Query("poles", np.array([0.0, 0, 1]), np.array([0.0, 0, -1]))


def test_densified_great_circle_pole_to_pole_has_length_pi(sphere):
    v = validate(sphere, POLES, meridian(0.0))  # azimuth 0 passes through the gap
    assert v.status == "success", v.reason
    assert abs(path_length(densify(meridian(0.0), sphere.resolution)) - np.pi) < 1e-3
    assert abs(v.length - np.pi) < 1e-3
    assert v.max_margin < 1e-4


def test_path_through_the_band_is_in_collision(sphere):
    v = validate(sphere, POLES, meridian(np.pi))  # azimuth π hits the band
    assert v.status == "invalid_path" and "collision" in v.reason


def test_path_leaving_the_manifold_beyond_tolerance_fails(sphere):
    path = meridian(0.0)
    path[100] *= 1.0 + 2 * sphere.tolerance      # one waypoint lifted off the sphere
    v = validate(sphere, POLES, path)
    assert v.status == "invalid_path" and "leaves the manifold" in v.reason
    path = meridian(0.0)
    path[100] *= 1.0 + 0.5 * sphere.tolerance    # within tolerance: accepted
    assert validate(sphere, POLES, path).status == "success"


def test_two_waypoint_chord_is_caught_by_densification(sphere):
    # Endpoints are on the sphere, but the straight chord between them dips far inside it.
    q = Query("chord", np.array([1.0, 0, 0]), np.array([0.0, 1, 0]))
    v = validate(sphere, q, np.stack([q.start, q.goal]))
    assert v.status == "invalid_path" and v.max_margin > 0.25


def test_wrong_endpoints_shapes_and_nan(sphere):
    assert "goal_radius" in validate(sphere, POLES, meridian(0.0, t1=np.pi / 2)).reason
    assert validate(sphere, POLES, np.zeros((5, 2))).status == "invalid_path"
    bad = meridian(0.0)
    bad[3, 1] = np.nan
    assert "NaN" in validate(sphere, POLES, bad).reason
    assert validate(sphere, POLES, None).status == "no_solution"
    assert validate(sphere, POLES, meridian(0.0), claimed_solved=False).status == "no_solution"


@pytest.mark.parametrize("resolution", [0.1, 0.01, 0.003])
def test_densify_respects_resolution_and_keeps_waypoints(resolution):
    wp = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [1, 1, 0]])
    dense = densify(wp, resolution)
    assert np.linalg.norm(np.diff(dense, axis=0), axis=1).max() <= resolution + 1e-12
    assert all(any(np.allclose(w, d) for d in dense) for w in wp)
    assert np.isclose(path_length(dense), 2.0)
