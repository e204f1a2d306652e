"""door-v1: the handle-on-arc constraint, the kept IK branch, the moving door panel and the
conservative clearance."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cmpbench.testing import finite_difference_jacobian
from cmpbench.scenarios.ur5e import DoorScenario
from cmpbench.scenarios.arm.kinematics import solve_ik
from test_cup import _conservative, check_obstacle_distance


@pytest.fixture(scope="module")
def door():
    return DoorScenario()




def test_every_query_endpoint_valid_on_the_arc_and_on_the_kept_branch(door):
    for split, n in {"test": 30, "train": 100, "warmup": 5}.items():
        qs = door.queries(split)
        assert len(qs) == n
        for q in qs:
            for x, theta in ((q.start, q.meta["start_theta"]), (q.goal, q.meta["goal_theta"])):
                assert door.manifold_distance(x[None])[0] <= 1e-6 and door.is_valid(x[None])[0]
                assert door.door_angle(x[None])[0] == pytest.approx(theta, abs=1e-6)
                assert np.abs(x - door.at_angle(theta)).max() < 1e-4   # the branch's configuration (θ stored to 1e-6)
            assert q.meta["start_theta"] <= 0.5 and q.meta["goal_theta"] >= 1.2


def test_kept_branch_is_connected_and_collision_free(door):
    arc = door.arc
    assert np.abs(np.diff(arc, axis=0)).max() < 0.1         # 0.01 rad of door angle moves no joint by more
    assert door.is_valid(arc).all()
    assert door.manifold_distance(arc).max() < 1e-9


def test_distance_is_the_radial_offset_off_the_arc(door):
    for theta, delta in ((0.3, 0.004), (1.0, 0.02), (1.4, -0.01)):
        target = door.task.frames(theta)
        radial = np.append(target[:2, 3] - door.door.hinge, 0.0)
        target[:3, 3] += delta * radial / np.linalg.norm(radial)
        q, ok = solve_ik(door.kin, target, door.at_angle(theta), door.bounds)
        assert ok
        assert door.manifold_distance(q[None])[0] == pytest.approx(abs(delta), abs=1e-9)
        assert door.constraint(q)[0] == pytest.approx(delta, abs=1e-9)


def test_orientation_error_enters_with_the_lever(door):
    theta, angle = 0.8, 0.05
    target = door.task.frames(theta)
    target[:3, :3] = target[:3, :3] @ Rotation.from_rotvec([angle, 0, 0]).as_matrix()   # about the bar axis
    q, ok = solve_ik(door.kin, target, door.at_angle(theta), door.bounds)
    assert ok
    d = door.manifold_distance(q[None])[0]
    assert 0 < d <= 0.1 * angle + 1e-9                       # the nearest pose on the arc is at most this far
    assert np.linalg.norm(door.constraint(q)[2:]) == pytest.approx(angle, abs=1e-9)


def test_jacobian_matches_finite_differences_off_manifold(door):
    q = door.arc[::40] + np.random.default_rng(4).normal(scale=0.1, size=(4, 6))
    assert np.abs(door.constraint_jacobian(q) - finite_difference_jacobian(door, q)).max() < 1e-6


def test_projection_returns_to_the_arc(door):
    rng = np.random.default_rng(5)
    for q in door.queries("train")[:10]:
        p, ok = door.project(q.start + rng.normal(scale=0.03, size=6))
        assert ok and door.manifold_distance(p[None])[0] < 1e-9


def test_door_panel_follows_the_handle(door):
    q = door.queries("test")[0]
    door.collision_free_exact(q.goal[None])       # the exact check poses the panel (is_valid may not need it)
    import pybullet as p
    pos, _ = p.getBasePositionAndOrientation(door.panel.body, physicsClientId=door.scene.client)
    assert np.allclose(pos, door.panel.box(q.meta["goal_theta"])[0], atol=1e-6)
    # the closed door's panel is in the way of the open-door arm pose seen through a closed door
    centre, rot, _ = door.panel.box(0.0)
    door.scene.move(door.panel.body, centre, Rotation.from_matrix(rot).as_quat())
    assert door.scene.colliding(door.at_angle(0.05)) is False


def test_torch_clearance_is_conservative(door):
    q, c, free = _conservative(door, 7000, np.random.default_rng(8))
    assert (~free).sum() > 2000 and free.sum() > 2000
    assert not np.any((c > 0) & ~free), f"{int(((c > 0) & ~free).sum())} colliding configurations reported free"
    assert (c > 0).sum() > 0.3 * free.sum()


def test_obstacle_distance_has_the_judges_sign_and_beats_the_bound(door):
    check_obstacle_distance(door, 12)


def test_reference_paths_certify_queries(door):
    from cmpbench.validator import validate
    for q in door.queries("test")[:3]:
        assert validate(door, q, door.reference_path(q)).status == "success"


def test_single_state_rows_equal_batched_rows(door):
    q = door.arc[::30] + np.random.default_rng(9).normal(scale=0.1, size=(6, 6))
    batch_f, batch_j = door.constraint(q), door.constraint_jacobian(q)
    for x, f, j in zip(q, batch_f, batch_j):      # OMPL's per-state calls take a separate scalar path
        assert np.abs(door.constraint(x) - f).max() < 1e-12 and np.abs(door.constraint_jacobian(x) - j).max() < 1e-12


def test_compiled_certified_distance_is_d_m_or_a_bound_that_proves_the_tolerance(door):
    """The motion check's compiled d_M: the closed-form bound where it proves the tolerance (then
    ≥ d_M and ≤ tolerance), the exact minimisation over the arc elsewhere (then = d_M)."""
    from cmpbench.scenarios.arm import task_kernels

    rng = np.random.default_rng(10)
    q = np.concatenate([door.arc[::8] + rng.normal(scale=s, size=(20, 6)) for s in (1e-3, 1e-2, 0.1)])
    tips = door.kin.frames(q)[2]
    exact = door.task.distance(tips)
    task = door.task
    got = np.array([task_kernels.distance(task.kind, task.params, door.kin.packed, x, t, door.tolerance)
                    for x, t in zip(q, tips)])
    same = np.abs(got - exact) <= 1e-12
    assert (same | ((got >= exact) & (got <= door.tolerance))).all()
    assert (got - exact > 1e-9).sum() >= 10 and same.sum() >= 10          # both branches are exercised


def test_the_compiled_pose_error_is_the_frame_distance_to_the_arc(door):
    """``_pose_error`` (written out entry by entry, for speed) against the frames ``H(θ)`` of
    :meth:`PoseOnArc.frames` and the angle of the relative rotation, on random tip frames."""
    from cmpbench.scenarios.arm import arc, so3

    task, rng = door.task, np.random.default_rng(3)
    for theta in rng.uniform(0.0, task.theta_max, 20):
        tip = np.eye(4)
        tip[:3, :3] = Rotation.random(random_state=rng).as_matrix()
        tip[:3, 3] = rng.normal(size=3)
        h = task.frames(np.array(theta))
        pos, ang = arc._pose_error(task.params, tip, theta)
        assert pos == pytest.approx(np.linalg.norm(tip[:3, 3] - h[:3, 3]), rel=1e-12)
        assert ang == pytest.approx(float(so3.angle(h[:3, :3].T @ tip[:3, :3])), rel=1e-9, abs=1e-12)
