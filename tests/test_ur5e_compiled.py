"""The compiled constraint kernels of the arm scenarios agree with the numpy reference."""
import numpy as np
import pytest

from cmpbench import make_scenario

N = 1000


@pytest.fixture(scope="module", params=["cup-v1", "door-v1"])
def arm(request):
    return make_scenario(request.param)


def _configurations(sc, n, seed=0):
    return np.random.default_rng(seed).uniform(sc.bounds[:, 0], sc.bounds[:, 1], (n, sc.dim))


def _close(a, b):
    """Agreement to 1e-12, relative to the magnitude (entries of the door's Jacobian reach ~10)."""
    return np.abs(a - b).max() <= 1e-12 * (1.0 + np.abs(b).max())


def test_rows_and_jacobian_agree_with_numpy_one_state_at_a_time(arm):
    qs = _configurations(arm, N)
    assert _close(np.array([arm.constraint(q) for q in qs]), np.array([arm.constraint_numpy(q) for q in qs]))
    assert _close(np.array([arm.constraint_jacobian(q) for q in qs]),
                  np.array([arm.constraint_jacobian_numpy(q) for q in qs]))


def test_rows_and_jacobian_agree_with_numpy_batched(arm):
    qs = _configurations(arm, N, seed=1)
    assert arm.constraint(qs).shape == (N, arm.constraint_dim)
    assert _close(arm.constraint(qs), arm.constraint_numpy(qs))
    assert _close(arm.constraint_jacobian(qs), arm.constraint_jacobian_numpy(qs))


def test_projection_agrees_with_numpy_near_the_manifold(arm):
    """From states 0.05 rad off the manifold Newton converges to the same root both ways (far
    from it the iteration is chaotic and rounding alone may pick another root)."""
    rng = np.random.default_rng(2)
    on = arm.sample_on_manifold(10, rng)
    starts = np.clip(on[rng.integers(len(on), size=100)] + rng.normal(0, 0.05, (100, 6)),
                     arm.bounds[:, 0], arm.bounds[:, 1])
    for q in starts:
        (a, ok_a), (b, ok_b) = arm.project(q, tol=1e-6), arm.project_numpy(q, tol=1e-6)
        assert ok_a == ok_b
        assert np.abs(a - b).max() < 1e-9
        if ok_a:
            assert np.linalg.norm(arm.constraint(a)) < 1e-6


def test_projection_rejects_upside_down_cups_as_the_reference_does():
    """Half of the roots of F = (a_x, a_y) hold the cup upside down; both versions refuse them."""
    cup = make_scenario("cup-v1")
    spurious = 0
    for q in _configurations(cup, 100, seed=4):
        (a, ok), (_, ok_ref) = cup.project(q), cup.project_numpy(q)
        converged = np.linalg.norm(cup.constraint(a)) < 1e-9
        spurious += converged and not ok
        assert ok == ok_ref or not converged
        if ok:
            assert cup.manifold_distance(a)[0] < 1e-8
    assert spurious > 0
