"""panda-tray-v1: the Panda's kinematics against Franka's DH table, the level-tray constraint,
the frozen queries, the certified segment check among the shelf boards and the sphere model."""
import os
import xml.etree.ElementTree as ET

import numpy as np
import pybullet as p
import pytest
import trimesh

from cmpbench.scenarios.arm import spheres as sp
from cmpbench.scenarios.arm.kinematics import Kinematics
from cmpbench.scenarios.arm.urdf import link_hulls
from cmpbench.scenarios.panda import TrayScenario, robot
from cmpbench.scenarios.panda import spheres as panda_spheres
from cmpbench.scenarios.panda.tray import BOUNDS, TOOL
from cmpbench.testing import dense_segments_free, finite_difference_jacobian
from cmpbench.types import Query
from cmpbench.validator import validate

#: Franka's published kinematics (modified DH, Craig's convention; Franka Control Interface
#: documentation, "Robot and interface specifications", frankaemika.github.io/docs/control_parameters.html):
#: a, d, α per joint, flange d = 0.107.
DH_A = (0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088)
DH_D = (0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0)
DH_ALPHA = (0.0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2)
FLANGE_D = 0.107


@pytest.fixture(scope="module")
def tray():
    return TrayScenario()


def dh_flange(q):
    t = np.eye(4)
    for a, d, alpha, theta in zip(DH_A, DH_D, DH_ALPHA, q):
        ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
        t = t @ np.array([[ct, -st, 0, a], [st * ca, ct * ca, -sa, -d * sa], [st * sa, ct * sa, ca, d * ca], [0, 0, 0, 1]])
    flange = np.eye(4)
    flange[2, 3] = FLANGE_D
    return t @ flange


def test_forward_kinematics_match_frankas_dh_table(tray):
    q = np.random.default_rng(0).uniform(BOUNDS[:, 0], BOUNDS[:, 1], (250, 7))
    flange = Kinematics(tray.chain, ("panda_link8",)).tip(q)
    assert max(np.abs(f - dh_flange(x)).max() for f, x in zip(flange, q)) < 1e-9
    for x, t in zip(q[:20], tray.tcp(q[:20])):                 # and pybullet reads the same URDF
        tray.scene.set_joints(x)
        pos, rot = tray.scene.link_pose("tcp")
        assert np.abs(t[:3, 3] - pos).max() < 1e-6 and np.abs(t[:3, :3] - rot).max() < 1e-6


def test_urdf_uses_the_shipped_meshes_and_has_no_finger_joints():
    text = robot.urdf_text(TOOL)
    root = ET.fromstring(text)
    meshes = [m.get("filename") for m in root.iter("mesh")]
    assert "package://" not in text and meshes and all(os.path.exists(m) for m in meshes)
    assert all(j.get("type") in ("revolute", "fixed") for j in root.findall("joint"))
    assert [j.get("name") for j in root.findall("joint") if j.get("type") == "revolute"] == list(robot.JOINTS)


def test_every_query_endpoint_is_valid_level_and_the_shelves_differ(tray):
    for split, n in {"test": 30, "train": 100, "warmup": 5, "hard": tray.hard_count}.items():
        qs = tray.queries(split)
        assert len(qs) == n
        ends = np.array([x for q in qs for x in (q.start, q.goal)])
        assert np.abs(tray.constraint(ends)).max() < 1e-9 and tray.manifold_distance(ends).max() < 1e-9
        assert tray.is_valid(ends).all()
        assert all(q.meta["start_slot"][0] != q.meta["goal_slot"][0] for q in qs)


def test_tilt_is_the_angle_of_the_pybullet_tray_normal(tray):
    q = np.random.default_rng(3).uniform(BOUNDS[:, 0], BOUNDS[:, 1], (30, 7))
    for x, dm in zip(q, tray.manifold_distance(q)):
        tray.scene.set_joints(x)
        up = -tray.scene.link_pose("tray")[1][:, 2]             # the tray box's thin axis, against the hand's z
        assert dm == pytest.approx(np.arccos(np.clip(up[2], -1, 1)), abs=1e-6)
    upside_down = tray.queries("test")[0].start.copy()
    upside_down[5] -= np.pi                                     # joint 6 half a turn: the hand points up
    assert tray.manifold_distance(upside_down[None])[0] == pytest.approx(np.pi, abs=1e-3)


def test_jacobian_matches_finite_differences_and_projection_lands_level(tray):
    rng = np.random.default_rng(4)
    q = rng.uniform(BOUNDS[:, 0], BOUNDS[:, 1], (6, 7))
    assert np.abs(tray.constraint_jacobian(q) - finite_difference_jacobian(tray, q)).max() < 1e-7
    for query in tray.queries("train")[:10]:
        x, ok = tray.project(query.start + rng.normal(scale=0.05, size=7))
        assert ok and tray.manifold_distance(x[None])[0] < 1e-9 and tray.in_bounds(x[None])[0]


#: The tray's front corner swept by joint 1 across board 1's front face, 14 µm deep at the middle
#: of a segment shorter than the resolution whose ends are 15 µm clear (the corner, yawed 45°,
#: is the tray's frontmost point; a pan by ±0.0099 rad draws it back by R(1 − cos) ≈ 29 µm).
PLANTED_A = [-0.0466451059, -0.5860916994, -0.2943664398, -2.6847341337, -0.1882115091, 2.1108346725, -0.1865275358]
PLANTED_B = [-0.0268451059, -0.5860916994, -0.2943664398, -2.6847341337, -0.1882115091, 2.1108346725, -0.1865275358]


def test_tray_corner_pushed_into_a_board_between_samples_is_rejected(tray):
    a, b = np.array(PLANTED_A), np.array(PLANTED_B)
    path = np.stack([a, b])
    assert np.linalg.norm(b - a) < tray.resolution
    assert tray.is_valid(path).all() and tray.manifold_distance(path).max() < 1e-9
    mid = (a + b) / 2
    names = {i: n for n, i in tray.scene.link_index.items()}
    assert {(names[c[3]], tray.scene.obstacles.get(c[2])) for c in tray.scene.contacts(mid)} == {("tray", "board_1")}
    v = validate(tray, Query("plant", a, b), path)
    assert v.sampled_status == "success"                # the sampled check sees only the two ends
    assert v.status == "invalid_path" and "collision" in v.reason


def short_segments(tray, n, rng, max_length):
    """Segments from states among the boards (train endpoints, reference-path states, the planted
    ends) in random joint directions, up to ``max_length`` long."""
    ends = [x for q in tray.queries("train")[:30] for x in (q.start, q.goal)]
    ends += list(tray.reference_path(tray.queries("train")[0])[::8]) + [np.array(PLANTED_A), np.array(PLANTED_B)]
    ends = np.array(ends)
    starts = ends[rng.integers(len(ends), size=n)]
    direction = rng.normal(size=starts.shape)
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    return starts, starts + direction * rng.uniform(0, max_length, (n, 1))


def test_certified_never_accepts_what_a_dense_check_rejects(tray):
    # benchmarks/arm_judge_checks.py --scenario panda-tray-v1 runs this on 1000+ segments
    a, b = short_segments(tray, 400, np.random.default_rng(5), 0.005)
    certified = np.array([not r for r in tray.certify_segments(a, b)])
    dense = np.zeros(len(a), dtype=bool)
    dense[certified] = dense_segments_free(tray, a[certified], b[certified])
    assert not np.any(certified & ~dense)
    assert 0.5 * len(a) <= certified.sum() < len(a)


def test_reference_paths_certify_test_queries(tray):
    # benchmarks/arm_reference_paths.py --scenario panda-tray-v1 checks every test query
    for q in tray.queries("test")[:3]:
        v = validate(tray, q, tray.reference_path(q))
        assert v.status == "success", v.reason


def test_pairs_left_out_of_self_collision_never_touch_within_limits(tray):
    sc = tray.scene
    q = np.random.default_rng(2).uniform(BOUNDS[:, 0], BOUNDS[:, 1], (300, 7))
    for x in q:
        sc.set_joints(x)
        for a, b in robot.NEVER_COLLIDING:
            assert not p.getClosestPoints(sc.robot, sc.robot, 0.0, sc.link_index[a], sc.link_index[b],
                                          physicsClientId=sc.client), (a, b, x)


def test_outer_spheres_hold_the_hulls_and_inner_spheres_lie_inside():
    fitted = panda_spheres.load()
    for name, hull in link_hulls(robot.urdf_text(TOOL)).items():
        outer, inner = fitted[name]
        points = np.concatenate([hull.vertices, trimesh.sample.sample_surface(hull, 2000, seed=1)[0]])
        assert sp.contained(outer, points).all(), f"{name}: a hull point outside the outer spheres"
        planes = sp.hull_planes(hull.vertices)
        assert (inner[:, 3] <= sp.inscribed_radius(planes, inner[:, :3]) + 1e-9).all(), f"{name}: inner sphere pokes out"
