"""The exact collision scene of an arm, in pybullet: the judge's geometry.

A pybullet ``DIRECT`` world of its own per scenario instance, with the robot (link meshes collide
as their convex hulls, primitives exactly), static boxes and moving obstacles
(:mod:`cmpbench.scenarios.arm.obstacles`). Self-collision covers every pair of geometry links
except those joined by at most one joint (rigidly attached, or neighbours through geometry-free
links such as a flange) and the pairs a robot declares never in contact.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pybullet as p

from cmpbench.scenarios.arm.chain import Chain
from cmpbench.scenarios.arm.urdf import temporary_file
from cmpbench.types import CmpbenchError


@dataclasses.dataclass(frozen=True)
class Arm:
    """An arm as configuration: its URDF text (tool attached), the actuated ``joints`` in
    configuration order, the ``links`` carrying collision geometry (the static base first, if
    any) and the link pairs ``never_colliding`` left out of self-collision."""

    urdf: str
    joints: tuple[str, ...]
    links: tuple[str, ...]
    never_colliding: tuple[tuple[str, str], ...] = ()

    @property
    def chain(self) -> Chain:
        return Chain(self.urdf, self.joints)


def self_pairs(arm: Arm, chain: Chain) -> list[tuple[str, str]]:
    """The checked self-collision pairs: not joined by at most one joint, not declared never colliding."""
    joint = {n: chain.frame(n)[0] for n in arm.links}

    def near(a, b):
        ja, jb = joint[a], joint[b]
        return ja == jb or (jb >= 0 and chain.parent[jb] == ja) or (ja >= 0 and chain.parent[ja] == jb)

    ignore = set(arm.never_colliding) | {(b, a) for a, b in arm.never_colliding}
    return [(a, b) for i, a in enumerate(arm.links) for b in arm.links[i + 1:]
            if not near(a, b) and (a, b) not in ignore]


class BulletScene:
    """The pybullet world of ``arm``. ``colliding(q)`` is the judge's test."""

    def __init__(self, arm: Arm, chain: Chain) -> None:
        self.client = p.connect(p.DIRECT)
        self.robot = p.loadURDF(temporary_file(arm.urdf), useFixedBase=True, flags=p.URDF_USE_SELF_COLLISION,
                                physicsClientId=self.client)
        self.link_index, joint_index = {}, {}
        base = p.getBodyInfo(self.robot, physicsClientId=self.client)[0].decode()
        self.link_index[base] = -1
        for i in range(p.getNumJoints(self.robot, physicsClientId=self.client)):
            info = p.getJointInfo(self.robot, i, physicsClientId=self.client)
            self.link_index[info[12].decode()] = i
            joint_index[info[1].decode()] = i
        self.joints = [joint_index[j] for j in arm.joints]
        self.self_pairs = self_pairs(arm, chain)
        checked = set(self.self_pairs)
        for i, a in enumerate(arm.links):
            for b in arm.links[i + 1:]:
                if (a, b) not in checked:
                    p.setCollisionFilterPair(self.robot, self.robot, self.link_index[a], self.link_index[b], 0,
                                             physicsClientId=self.client)
        self.obstacles: dict[int, str] = {}

    def add_box(self, name: str, half_extents, position, orientation=(0, 0, 0, 1), rgba=(0.75, 0.6, 0.45, 1)) -> int:
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=list(half_extents), physicsClientId=self.client)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=list(half_extents), rgbaColor=list(rgba),
                                  physicsClientId=self.client)
        body = p.createMultiBody(0, col, vis, basePosition=list(position), baseOrientation=list(orientation),
                                 physicsClientId=self.client)
        self.obstacles[body] = name
        return body

    def add_visual(self, shape: int, kind_kwargs: dict, position, orientation=(0, 0, 0, 1)) -> int:
        """A body that is drawn but never collides (no collision shape)."""
        vis = p.createVisualShape(shape, physicsClientId=self.client, **kind_kwargs)
        return p.createMultiBody(0, -1, vis, basePosition=list(position), baseOrientation=list(orientation),
                                 physicsClientId=self.client)

    def move(self, body: int, position, orientation) -> None:
        p.resetBasePositionAndOrientation(body, list(position), list(orientation), physicsClientId=self.client)

    def set_joints(self, q) -> None:
        for j, v in zip(self.joints, q):
            p.resetJointState(self.robot, j, float(v), physicsClientId=self.client)

    def contacts(self, q) -> list[tuple]:
        """pybullet contact points (distance ≤ 0) of the arm at ``q``: self and obstacles."""
        self.set_joints(q)
        p.performCollisionDetection(physicsClientId=self.client)
        return penetrating(self.client, self.robot)

    def colliding(self, q) -> bool:
        return bool(self.contacts(q))

    def link_pose(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation matrix of a URDF link frame at the current joints."""
        st = p.getLinkState(self.robot, self.link_index[link], computeForwardKinematics=True,
                            physicsClientId=self.client)
        return np.array(st[4]), np.array(p.getMatrixFromQuaternion(st[5])).reshape(3, 3)

    def cores(self, names, margin: float) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """``({link: [V, 3]}, {box link: rotation [3, 3]})``: the cores pybullet collides, in URDF
        link frames, read from the scene itself (so that the sphere model's exact test sees
        pybullet's vertices: its convex hull drops near-coplanar points, up to 0.06 mm from the
        mesh's own hull). A mesh is its hull's vertices (grown by ``margin``); a box is its corners
        shrunk by ``margin``, and its axes."""
        out, box_links = {}, {}
        for name in names:
            link = self.link_index[name]
            shapes = p.getCollisionShapeData(self.robot, link, physicsClientId=self.client)
            if len(shapes) != 1 or shapes[0][2] not in (p.GEOM_MESH, p.GEOM_BOX):
                raise CmpbenchError(f"link {name}: expected one mesh or box collision shape, got {shapes}")
            state = p.getLinkState(self.robot, link, physicsClientId=self.client)   # pybullet's link frame: inertial
            inertial = np.array(p.getMatrixFromQuaternion(state[3])).reshape(3, 3), np.array(state[2])
            if shapes[0][2] == p.GEOM_MESH:
                local = np.array(p.getMeshData(self.robot, link, physicsClientId=self.client)[1])
            else:
                half = np.array(shapes[0][3]) / 2 - margin
                corners = half * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
                rot = np.array(p.getMatrixFromQuaternion(shapes[0][6])).reshape(3, 3)
                local = corners @ rot.T + np.array(shapes[0][5])
                box_links[name] = inertial[0] @ rot
            out[name] = local @ inertial[0].T + inertial[1]
        return out, box_links

    def close(self) -> None:
        if self.client is not None and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass


def penetrating(client: int, robot: int) -> list[tuple]:
    """The arm's contact points with distance ≤ 0 after ``performCollisionDetection``, each
    confirmed by a fresh ``getClosestPoints`` of its link pair. Bullet keeps contact points in
    persistent manifolds across calls and only refreshes their distances, so a point cached at an
    earlier configuration can report a penetration that the current one does not have (seen:
    −µm stale points where the pair is 0.18 mm apart), which would make the verdict depend on
    which states were checked before. The narrowphase adds every real penetration afresh, so
    confirming the reported points removes only the stale ones."""
    found = []
    for c in p.getContactPoints(bodyA=robot, physicsClientId=client):
        if c[8] > 0.0:
            continue
        fresh = p.getClosestPoints(robot, c[2], 0.0, c[3], c[4], physicsClientId=client)
        if any(f[8] <= 0.0 for f in fresh):
            found.append(c)
    return found
