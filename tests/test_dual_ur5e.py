"""dual-ur5e-box-v1: two UR5e arms holding one box (a closed chain), its kinematics against the
UR5e's published DH parameters, the relative-pose constraint, the frozen queries and their
reference paths, and the certified segment check between the two arms."""
import numpy as np
import pytest
import trimesh

from cmpbench import Query, validate
from cmpbench.queries import regenerated_bytes
from cmpbench.scenarios.arm import spheres as sp
from cmpbench.scenarios.arm.kinematics import Kinematics
from cmpbench.scenarios.arm.urdf import link_hulls
from cmpbench.scenarios.dual_ur5e import DualBoxScenario
from cmpbench.scenarios.dual_ur5e import robot
from cmpbench.testing import dense_segments_free, finite_difference_jacobian
from cmpbench.validator import check_query


@pytest.fixture(scope="module")
def dual():
    return DualBoxScenario()


#: The UR5e's DH parameters as Universal Robots publishes them ("DH parameters for calculations
#: of kinematics and dynamics", UR support site): d, a, α per joint (m, rad).
DH = [(0.1625, 0.0, np.pi / 2), (0.0, -0.425, 0.0), (0.0, -0.3922, 0.0), (0.1333, 0.0, np.pi / 2),
      (0.0997, 0.0, -np.pi / 2), (0.0996, 0.0, 0.0)]


def dh_flange(q: np.ndarray) -> np.ndarray:
    """The flange frame in the DH base frame: ∏ Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)."""
    t = np.eye(4)
    for theta, (d, a, alpha) in zip(q, DH):
        ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
        t = t @ np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]])
    return t


def base_pose(x, y, yaw) -> np.ndarray:
    """World frame of an arm's DH base: its ``base_link`` at (x, y, yaw) turned by π about z (the
    ROS-Industrial convention: ``base_link`` is the DH base turned by π)."""
    c, s = np.cos(yaw + np.pi), np.sin(yaw + np.pi)
    return np.array([[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def test_forward_kinematics_of_both_arms_match_the_published_dh_parameters(dual):
    kin = Kinematics(dual.chain, ("a_tool0", "b_tool0"))
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, (250, 12))
    tips = kin.frames(q)[2]
    for arm, pose in enumerate(robot.BASES):
        dh = np.array([base_pose(*pose) @ dh_flange(x[6 * arm:6 * arm + 6]) for x in q])
        assert np.abs(tips[:, arm] - dh).max() < 1e-9
    assert not np.allclose(tips[:, 0], tips[:, 1])


def test_every_query_endpoint_is_valid_and_closed(dual):
    counts = {"test": 30, "train": 100, "warmup": 5, "hard": 25}
    for split, n in counts.items():
        qs = dual.queries(split)
        assert len(qs) == n
        assert all(check_query(dual, q) is None for q in qs)
        ends = np.array([x for q in qs for x in (q.start, q.goal)])
        assert dual.manifold_distance(ends).max() <= 1e-9
        assert np.abs(dual.constraint(ends)).max() <= 1e-9
    for q in dual.queries("test"):        # every query carries the box over the wall
        assert q.meta["start_station"] == -q.meta["goal_station"]
        (c0, _), (c1, _) = dual.box_pose(q.start[None]), dual.box_pose(q.goal[None])
        assert np.sign(c0[1]) == q.meta["start_station"] and np.sign(c1[1]) == q.meta["goal_station"]


def test_queries_regenerate_bit_for_bit(dual):
    assert regenerated_bytes(dual) == dual.query_file.read_bytes()


def test_relative_pose_jacobian_matches_finite_differences_off_the_manifold(dual):
    q = np.random.default_rng(4).uniform(dual.bounds[:, 0], dual.bounds[:, 1], (6, 12))
    assert np.abs(dual.constraint(q)).max() > 0.1                     # far from closed
    assert np.abs(dual.constraint_jacobian(q) - finite_difference_jacobian(dual, q)).max() < 1e-7


def test_d_m_is_the_residual_norm_and_its_motion_bound_holds(dual):
    """``d_M = ‖(F_pos, ℓ F_rot)‖``, and along random joint steps it changes by no more than the
    constraint's motion bound of how far and how much the two tips move and turn."""
    rng = np.random.default_rng(6)
    q = dual.sample_on_manifold(20, rng)
    f = dual.constraint(q)
    d = dual.manifold_distance(q)
    assert np.allclose(d, np.hypot(np.linalg.norm(f[:, :3], axis=1), dual.task.lever * np.linalg.norm(f[:, 3:], axis=1)))
    cert = dual.motion_certifier
    for x in q:
        step = rng.normal(size=(50, 12)) * 0.02
        moved = np.abs(dual.manifold_distance(x + step) - dual.manifold_distance(x[None]))
        turn, move, _ = cert.tip_motion(np.repeat(x[None], 50, 0), x + step)
        assert (moved <= dual.task.motion_bound(turn, move) + 1e-12).all()


def test_projection_closes_the_chain_within_the_limits(dual):
    rng = np.random.default_rng(7)
    for q in dual.sample_on_manifold(5, rng):
        p, ok = dual.project(q + 0.02 * rng.normal(size=12))
        assert ok and dual.manifold_distance(p[None])[0] < 1e-9 and dual.in_bounds(p[None])[0]


def test_box_spheres_hold_the_box_and_inner_spheres_lie_inside():
    hull = link_hulls(robot.urdf_text())["a_box"]
    outer, inner = robot.spheres()["a_box"]
    points = np.concatenate([hull.vertices, trimesh.sample.sample_surface(hull, 3000, seed=1)[0]])
    assert sp.contained(outer, points).all()
    assert (inner[:, 3] <= sp.inscribed_radius(sp.hull_planes(hull.vertices), inner[:, :3]) + 1e-9).all()


def test_the_box_is_checked_against_arm_b_but_not_the_gripper_holding_it(dual):
    pairs = set(dual.scene.self_pairs)
    assert ("a_box", "b_gripper") not in pairs and ("a_box", "a_gripper") not in pairs
    for link in ("b_upper_arm_link", "b_forearm_link", "b_wrist_1_link", "b_wrist_2_link"):
        assert ("a_box", link) in pairs or (link, "a_box") in pairs
    assert ("a_forearm_link", "b_forearm_link") in pairs


def test_each_links_motion_bound_sums_only_its_own_arms_joints(dual):
    cert = dual.motion_certifier
    assert cert.groups.tolist() == [[1.0] * 6 + [0.0] * 6, [0.0] * 6 + [1.0] * 6]
    moving = [n for n in dual.arm.links if dual.chain.frame(n)[0] >= 0]
    arm_b = np.array([n.startswith("b_") for n in moving])
    assert (cert.link_group == arm_b).all()
    assert not cert.distal[:6][:, arm_b].any() and not cert.distal[6:][:, ~arm_b].any()
    assert (cert.tip_radius[0, 6:] == 0).all() and (cert.tip_radius[1, :6] == 0).all()


def test_the_sphere_models_bound_per_arm_is_below_pybullets_per_arm(dual):
    """The compiled model's columns per arm (each arm to the table and the wall) and of the link
    pairs lie below pybullet's same split distances, so the motion check may pay each arm's
    motion against its own clearance on them as it does on pybullet's."""
    rng = np.random.default_rng(5)
    ends = np.array([x for q in dual.queries("train")[:20] for x in (q.start, q.goal)])
    q = ends[rng.integers(len(ends), size=120)] + rng.normal(scale=0.1, size=(120, 12))
    q = np.clip(q, dual.bounds[:, 0], dual.bounds[:, 1])
    cap = 0.05
    sph = dual.spheres.distances(q, cap)
    assert sph.shape == (120, 2 + 3)                         # all, hinged (none), arm a, arm b, pairs
    assert np.array_equal(sph[:, 0], sph[:, 2:].min(axis=1))
    exact = np.array([dual.motion_certifier._distances(x, probe=cap) for x in q])[:, -3:]
    measured = (exact > 0) & (exact < cap - 2e-5)
    assert measured[:, :2].sum() > 50 and measured[:, 2].sum() > 20
    assert np.all(sph[:, 2:][measured] <= exact[measured] + 1e-9)
    assert np.all(sph[:, 2:][exact <= 0] <= 1e-9)
    assert (np.abs(sph[:, 2] - sph[:, 3]) > 0.005).mean() > 0.2, "the arms' clearances should differ"


def test_reference_paths_certify_queries_and_stay_closed(dual):
    for q in dual.queries("test")[:4]:
        path = dual.reference_path(q)
        assert dual.manifold_distance(path).max() < 1e-9
        v = validate(dual, q, path)
        assert v.status == "success", v.reason
        assert v.max_margin < dual.tolerance / 100


#: Two segments shorter than the resolution whose ends are valid and within the tolerance while
#: the box, at their midpoint, is pushed into arm b (its upper arm by 0.11 mm, its forearm by
#: 0.03 mm): found by walking from a contact along the manifold to a shallow one and stepping along
#: the direction in which the pair's distance curves up most, both ways.
PLANTED = [([0.1880246201, -0.3189560848, 0.4271098639, -1.0217860868, 2.4061222822, 0.2974192657,
             -1.3231467874, -2.8740624539, 1.2726346487, 2.2075439078, 1.2076146261, 1.8392432494],
            [0.1729194993, -0.3169844678, 0.4278587436, -1.0239670535, 2.4097375782, 0.2954748295,
             -1.3150873723, -2.8805296979, 1.2726346487, 2.2075439078, 1.2076146261, 1.8392432494]),
           ([-0.2603938676, -0.6807341499, 0.1262515946, 0.9321848756, 1.782008542, 1.5269788795,
             1.3786764408, -0.8350795145, 1.5826409345, -2.9742598691, 2.6625187452, -0.5783178555],
            [-0.272838632, -0.6713172693, 0.1308736977, 0.9324509047, 1.7876789801, 1.5254676714,
             1.3783722542, -0.8299467599, 1.5885688578, -2.9742598691, 2.6625187452, -0.5783178555])]


@pytest.mark.parametrize("a, b", PLANTED)
def test_pushing_the_box_into_arm_b_between_samples_is_rejected(dual, a, b):
    a, b = np.array(a), np.array(b)
    path = np.stack([a, b])
    assert np.linalg.norm(b - a) < dual.resolution
    assert dual.is_valid(path).all() and dual.manifold_distance(path).max() < dual.tolerance
    mid = (a + b)[None] / 2
    assert not dual.is_valid(mid)[0]
    contacts = dual.scene.contacts(mid[0])
    names = {i: n for n, i in dual.scene.link_index.items()}
    assert {(names[c[3]][:2], names[c[4]][:2]) for c in contacts} == {("a_", "b_")}   # arm a's box in arm b
    v = validate(dual, Query("plant", a, b), path)
    assert v.sampled_status == "success"            # the sampled check sees only the two ends
    assert v.status == "invalid_path" and "collision" in v.reason


def short_segments(dual, n, rng, max_length):
    """Segments from states near the table, the wall and arm b (train endpoints, reference-path
    states, the planted contacts) in random joint directions, up to ``max_length`` long."""
    ends = [x for q in dual.queries("train")[:20] for x in (q.start, q.goal)]
    ends += list(dual.reference_path(dual.queries("train")[0])[::10]) + [np.array(x) for ab in PLANTED for x in ab]
    ends = np.array(ends)
    starts = ends[rng.integers(len(ends), size=n)]
    direction = rng.normal(size=starts.shape)
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    return starts, starts + direction * rng.uniform(0, max_length, (n, 1))


def test_certified_never_accepts_what_a_dense_check_rejects(dual):
    # benchmarks/arm_judge_checks.py --scenario dual-ur5e-box-v1 runs this on more and longer segments
    a, b = short_segments(dual, 300, np.random.default_rng(5), 0.005)
    certified = np.array([not r for r in dual.certify_segments(a, b)])
    dense = np.zeros(len(a), dtype=bool)
    dense[certified] = dense_segments_free(dual, a[certified], b[certified])
    assert not np.any(certified & ~dense)
    assert 0.5 * len(a) <= certified.sum() < len(a)
