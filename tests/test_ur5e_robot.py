"""The UR5e model: URDF resolution, FK agreement (compiled, torch, pybullet),
Jacobians, independent pybullet worlds, and the self-collision pairs left out."""
import os

import numpy as np
import pybullet as p
import pytest
import torch

from cmpbench.scenarios.arm.kinematics import solve_ik
from cmpbench.scenarios.ur5e import robot as rb
from cmpbench.scenarios.ur5e.cup import BOUNDS as CUP_BOUNDS, CupScenario
from cmpbench.scenarios.ur5e.door import BOUNDS as DOOR_BOUNDS, DoorScenario


@pytest.fixture(scope="module")
def cup():
    return CupScenario()


def test_resolved_urdf_points_at_existing_meshes():
    text = rb.urdf_text(CupScenario.tool)
    assert "package://" not in text
    import xml.etree.ElementTree as ET
    meshes = [m.get("filename") for m in ET.fromstring(text).iter("mesh")]
    assert len(meshes) == 14 and all(os.path.exists(m) and m.endswith(".stl") for m in meshes)


def test_tool_frame_torch_matches_pybullet_and_compiled(cup):
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, (100, 6))
    t_pk = cup.tcp_torch(torch.tensor(q)).numpy()
    t_np = cup.tcp(q)
    for x, t in zip(q, t_pk):
        cup.scene.set_joints(x)
        pos, rot = cup.scene.link_pose("tcp")
        assert np.abs(t[:3, 3] - pos).max() < 1e-6 and np.abs(t[:3, :3] - rot).max() < 1e-6
    assert np.abs(t_pk - t_np).max() < 1e-6
    single = np.stack([cup.tcp(x[None])[0] for x in q])         # one state at a time
    assert np.abs(single - t_np).max() < 1e-12


def test_geometric_jacobian_matches_finite_differences(cup):
    q = np.random.default_rng(1).uniform(-np.pi, np.pi, (5, 6))
    t, jac = cup.kin.tip_and_jacobian(q)
    h = 1e-6
    for i in range(6):
        e = np.zeros(6)
        e[i] = h
        tp, tm = cup.tcp(q + e), cup.tcp(q - e)
        lin = (tp[:, :3, 3] - tm[:, :3, 3]) / (2 * h)
        drot = (tp[:, :3, :3] - tm[:, :3, :3]) / (2 * h) @ np.swapaxes(t[:, :3, :3], 1, 2)   # [ω]×
        ang = np.stack([drot[:, 2, 1], drot[:, 0, 2], drot[:, 1, 0]], axis=1)
        assert np.abs(jac[:, :3, i] - lin).max() < 1e-6 and np.abs(jac[:, 3:, i] - ang).max() < 1e-6


def test_two_instances_have_independent_worlds(cup):
    other = CupScenario()
    assert other.scene.client != cup.scene.client
    q = cup.queries("test")[0].start
    other.scene.set_joints(np.zeros(6))
    assert cup.is_valid(q[None])[0]
    assert other.scene.link_pose("tcp")[0] == pytest.approx(other.tcp(np.zeros((1, 6)))[0, :3, 3], abs=1e-6)


def test_ik_reaches_a_pose(cup):
    q0 = cup.queries("test")[0].start
    target = cup.tcp(q0 + 0.05)[0]
    q, ok = solve_ik(cup.kin, target, q0, CUP_BOUNDS)
    assert ok and np.abs(cup.tcp(q)[0] - target).max() < 1e-9


@pytest.mark.parametrize("cls, bounds", [(CupScenario, CUP_BOUNDS), (DoorScenario, DOOR_BOUNDS)])
def test_pairs_left_out_of_self_collision_never_touch_within_limits(cls, bounds):
    sc = cls().scene
    q = np.random.default_rng(2).uniform(bounds[:, 0], bounds[:, 1], (500, 6))
    pairs = [(a, b) for a, b in rb.NEVER_COLLIDING
             if a in sc.link_index and b in sc.link_index and (a, b) != ("gripper", "cup")]   # the held cup touches the gripper
    for x in q:
        sc.set_joints(x)
        for a, b in pairs:
            assert not p.getClosestPoints(sc.robot, sc.robot, 0.0, sc.link_index[a], sc.link_index[b],
                                          physicsClientId=sc.client), (a, b, x)
