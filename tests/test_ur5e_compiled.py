"""The compiled task-constraint kernels of the arm scenarios agree with an independent reference:
``F`` written out in numpy on the torch kinematics (a separate implementation of the chain),
one state at a time and batched, and a projection that lands on true roots only."""
import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from cmpbench import make_scenario

N = 500


@pytest.fixture(scope="module", params=["cup-v1", "door-v1"])
def arm(request):
    return make_scenario(request.param)


def _configurations(sc, n, seed=0):
    return np.random.default_rng(seed).uniform(sc.bounds[:, 0], sc.bounds[:, 1], (n, sc.dim))


def reference_rows(sc, q):
    """``F`` from the torch tip frames: the cup axis' horizontal part, or the handle arc's
    radius, height and rotation error."""
    t = sc.tcp_torch(torch.tensor(q)).numpy()
    if sc.id == "cup-v1":
        return t[:, :2, 0]
    arc = sc.task
    d = t[:, :2, 3] - arc.hinge
    theta = np.arctan2(d[:, 1], d[:, 0]) - arc.phi0
    err = Rotation.from_matrix(np.swapaxes(arc.frames(theta)[:, :3, :3], 1, 2) @ t[:, :3, :3]).as_rotvec()
    return np.column_stack([np.linalg.norm(d, axis=1) - arc.radius, t[:, 2, 3] - arc.z, err])


def test_rows_agree_with_the_reference_one_state_at_a_time_and_batched(arm):
    qs = _configurations(arm, N)
    ref = reference_rows(arm, qs)
    assert np.abs(arm.constraint(qs) - ref).max() < 1e-9
    assert np.abs(np.array([arm.constraint(q) for q in qs]) - arm.constraint(qs)).max() == 0.0
    assert np.abs(np.array([arm.constraint_jacobian(q) for q in qs[:50]]) - arm.constraint_jacobian(qs[:50])).max() == 0.0
    frozen = qs[0].copy()
    frozen.flags.writeable = False                       # OMPL's read-only states
    assert np.array_equal(arm.constraint(frozen), arm.constraint(qs[0]))


def test_projection_lands_on_true_roots_within_limits(arm):
    rng = np.random.default_rng(2)
    on = arm.sample_on_manifold(10, rng)
    starts = np.clip(on[rng.integers(len(on), size=50)] + rng.normal(0, 0.05, (50, 6)),
                     arm.bounds[:, 0], arm.bounds[:, 1])
    landed = 0
    for q in starts:
        p, ok = arm.project(q, tol=1e-6)
        if ok:
            landed += 1
            assert np.linalg.norm(arm.constraint(p)) < 1e-6 and arm.in_bounds(p[None])[0]
            assert arm.manifold_distance(p[None])[0] < 1e-5
    assert landed >= 45


def test_projection_rejects_upside_down_cups():
    """Half of the roots of F = (a_x, a_y) hold the cup upside down; project refuses them."""
    cup = make_scenario("cup-v1")
    spurious = 0
    for q in _configurations(cup, 100, seed=4):
        a, ok = cup.project(q)
        converged = np.linalg.norm(cup.constraint(a)) < 1e-9
        spurious += converged and not ok
        assert ok == (converged and cup.tcp(a)[0, 2, 0] > 0)
        if ok:
            assert cup.manifold_distance(a)[0] < 1e-8
    assert spurious > 0
