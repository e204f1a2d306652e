"""The UR5e arm: URDF loading, forward kinematics (numpy and pytorch-kinematics), a pybullet
collision scene, and a conservative batched torch clearance.

The URDF and collision meshes come from the PyPI package ``compas-robots`` (MIT; UR meshes
BSD-3). The URDF names its meshes ``package://ur_description/...``, which neither pybullet nor
pytorch-kinematics resolves, so :func:`resolved_urdf` writes a copy with absolute mesh paths
into a temporary directory, with the visual ``.dae`` meshes (which pybullet cannot read)
replaced by the collision ``.stl`` ones, and with the scenario's tool (gripper, held cup, tool
centre point ``tcp``) appended as fixed links. Nothing is downloaded at run time.

Frames: the world frame is the URDF's ``base_link`` (REP-103: x forward, y left, z up; metres,
radians). The tool frame is ``tool0`` (z out of the flange); the tool links hang off it.

Two kinematic back ends on purpose: ``constraint``/``constraint_jacobian`` are called once per
state by OMPL, where torch's per-call overhead would dominate, so :class:`Kinematics` is a small
numpy chain built from the URDF's fixed transforms (checked against pytorch-kinematics in the
tests); pytorch-kinematics serves the batched, differentiable paths (``d_M``, clearance).
"""
from __future__ import annotations

import atexit
import dataclasses
import math
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from functools import lru_cache

import numpy as np
import pybullet as p
import pytorch_kinematics as pk
import torch

from cmpbench.types import CmpbenchError

URDF_ASSET = "ur_description/urdf/ur5e.urdf"
JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
          "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
#: URDF links carrying collision geometry, base to tip (the arm's own links).
ARM_LINKS = ("base_link_inertia", "shoulder_link", "upper_arm_link", "forearm_link",
             "wrist_1_link", "wrist_2_link", "wrist_3_link")


@dataclasses.dataclass(frozen=True)
class Part:
    """A primitive tool part fixed to ``tool0``: ``kind`` is ``"box"`` (``size`` = half extents)
    or ``"cylinder"`` (``size`` = (radius, half length), axis along the part's local z)."""

    name: str
    kind: str
    size: tuple[float, ...]
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rgba: tuple[float, float, float, float] = (0.25, 0.25, 0.28, 1.0)


@dataclasses.dataclass(frozen=True)
class Tool:
    """What the arm carries: primitive parts and the tool centre point (offset along tool0 z)."""

    parts: tuple[Part, ...]
    tcp_z: float


# ----------------------------------------------------------------------------- URDF
def _asset_root() -> str:
    import compas_robots

    path = compas_robots.get(URDF_ASSET)
    if not os.path.exists(path):
        raise CmpbenchError(f"compas-robots does not ship {URDF_ASSET}; reinstall it (`pip install compas-robots`)")
    return os.path.dirname(os.path.dirname(path))


def _fmt(v) -> str:
    return " ".join(repr(float(x)) for x in v)


_INERTIAL = '<inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>'


def urdf_text(tool: Tool) -> str:
    """The UR5e URDF with absolute mesh paths, STL visuals and ``tool``'s links appended."""
    root_dir = _asset_root()
    tree = ET.parse(os.path.join(root_dir, "urdf", "ur5e.urdf"))
    robot = tree.getroot()
    for mesh in robot.iter("mesh"):
        name = mesh.get("filename").replace("package://ur_description/", "")
        mesh.set("filename", os.path.join(root_dir, name.replace("/visual/", "/collision/").replace(".dae", ".stl")))
    for part in tool.parts:
        geom = (f'<box size="{_fmt(2 * np.asarray(part.size))}"/>' if part.kind == "box" else
                f'<cylinder radius="{part.size[0]!r}" length="{2 * part.size[1]!r}"/>')
        origin = f'<origin xyz="{_fmt(part.xyz)}" rpy="{_fmt(part.rpy)}"/>'
        robot.append(ET.fromstring(
            f'<link name="{part.name}"><visual>{origin}<geometry>{geom}</geometry>'
            f'<material name="{part.name}"><color rgba="{_fmt(part.rgba)}"/></material></visual>'
            f'<collision>{origin}<geometry>{geom}</geometry></collision>'
            f'{_INERTIAL}</link>'))
        robot.append(ET.fromstring(f'<joint name="tool0-{part.name}" type="fixed"><parent link="tool0"/>'
                                   f'<child link="{part.name}"/><origin xyz="0 0 0" rpy="0 0 0"/></joint>'))
    robot.append(ET.fromstring('<link name="tcp"/>'))
    for link in robot.findall("link"):   # pybullet warns about links without inertia
        if link.find("inertial") is None:
            link.append(ET.fromstring(_INERTIAL))
    robot.append(ET.fromstring(f'<joint name="tool0-tcp" type="fixed"><parent link="tool0"/><child link="tcp"/>'
                               f'<origin xyz="0 0 {tool.tcp_z!r}" rpy="0 0 0"/></joint>'))
    return ET.tostring(robot, encoding="unicode")


_TMP_DIRS: list[str] = []


@atexit.register
def _cleanup() -> None:
    for d in _TMP_DIRS:
        shutil.rmtree(d, ignore_errors=True)


@lru_cache(maxsize=None)
def resolved_urdf(tool: Tool) -> str:
    """Path of a temporary resolved copy of the URDF for ``tool`` (removed at exit)."""
    d = tempfile.mkdtemp(prefix="cmpbench-ur5e-")
    _TMP_DIRS.append(d)
    path = os.path.join(d, "ur5e.urdf")
    with open(path, "w") as f:
        f.write(urdf_text(tool))
    return path


# -------------------------------------------------------------------------- transforms
def rpy_matrix(rpy) -> np.ndarray:
    r, pch, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(pch), np.sin(pch), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def homogeneous(rot: np.ndarray, xyz) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3], t[:3, 3] = rot, xyz
    return t


def _origin(el) -> np.ndarray:
    o = el.find("origin")
    if o is None:
        return np.eye(4)
    xyz = [float(v) for v in o.get("xyz", "0 0 0").split()]
    rpy = [float(v) for v in o.get("rpy", "0 0 0").split()]
    return homogeneous(rpy_matrix(rpy), xyz)


class Kinematics:
    """Numpy forward kinematics of base_link → tcp for batches ``[N, 6]``.

    Each revolute joint is ``T_fixed · Rz(q)`` (all UR5e joint axes are their frame's z, which
    the constructor checks); fixed joints between them are folded into ``T_fixed``.
    """

    def __init__(self, tool: Tool) -> None:
        robot = ET.fromstring(urdf_text(tool))
        joints = {j.find("child").get("link"): j for j in robot.findall("joint")}
        chain, link = [], "tcp"
        while link in joints:
            chain.append(joints[link])
            link = joints[link].find("parent").get("link")
        chain.reverse()
        self.fixed: list[np.ndarray] = []   # T_fixed before each revolute joint
        acc = np.eye(4)
        for j in chain:
            acc = acc @ _origin(j)
            if j.get("type") == "revolute":
                axis = [float(v) for v in j.find("axis").get("xyz").split()]
                if axis != [0.0, 0.0, 1.0]:
                    raise CmpbenchError(f"joint {j.get('name')} has axis {axis}; Kinematics expects z axes")
                self.fixed.append(acc)
                acc = np.eye(4)
        self.tip = acc                      # last revolute joint → tcp
        self._sparse = [_nonzeros(f) for f in self.fixed]
        self._sparse_tip = _nonzeros(self.tip)
        if len(self.fixed) != 6:
            raise CmpbenchError(f"expected 6 revolute joints from base_link to tcp, found {len(self.fixed)}")

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint origins ``[N, 6, 3]``, joint axes ``[N, 6, 3]`` (world) and ``T_tcp`` ``[N, 4, 4]``."""
        if len(q) == 1:        # OMPL's per-state calls: 2-D arrays avoid batched-matmul overhead
            o, a, t = self._forward_one(q[0])
            return o[None], a[None], t[None]
        n = len(q)
        t = np.broadcast_to(np.eye(4), (n, 4, 4))
        origins, axes = np.empty((n, 6, 3)), np.empty((n, 6, 3))
        c, s = np.cos(q), np.sin(q)
        for i, fixed in enumerate(self.fixed):
            t = t @ fixed
            origins[:, i], axes[:, i] = t[:, :3, 3], t[:, :3, 2]
            col0, col1 = t[:, :, 0].copy(), t[:, :, 1].copy()     # t · Rz(q) mixes columns 0 and 1 only
            t[:, :, 0] = c[:, i, None] * col0 + s[:, i, None] * col1
            t[:, :, 1] = c[:, i, None] * col1 - s[:, i, None] * col0
        return origins, axes, t @ self.tip

    def _forward_one(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The same chain for one state in plain floats, multiplying only the nonzero entries
        of the fixed transforms (mostly quarter turns): several times faster than numpy's
        per-call overhead on 4×4 arrays."""
        cols = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))   # rotation columns
        pos = (0.0, 0.0, 0.0)
        origins, axes = [], []
        for i, (rot_nz, pos_nz) in enumerate(self._sparse):
            cols, pos = _compose(cols, pos, rot_nz, pos_nz)
            origins.append(pos)
            axes.append(cols[2])
            c, s = math.cos(q[i]), math.sin(q[i])
            x, y = cols[0], cols[1]
            cols = ((c * x[0] + s * y[0], c * x[1] + s * y[1], c * x[2] + s * y[2]),
                    (c * y[0] - s * x[0], c * y[1] - s * x[1], c * y[2] - s * x[2]), cols[2])
        cols, pos = _compose(cols, pos, *self._sparse_tip)
        t = np.eye(4)
        t[:3, :3] = np.array(cols).T
        t[:3, 3] = pos
        return np.array(origins), np.array(axes), t

    def tcp_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``T_tcp [N, 4, 4]`` and the geometric Jacobian ``[N, 6, 6]`` (rows: linear, angular)."""
        origins, axes, t = self.forward(q)
        lin = cross(axes, t[:, None, :3, 3] - origins)
        return t, np.concatenate([lin, axes], axis=2).transpose(0, 2, 1)


def _nonzeros(t: np.ndarray):
    """Nonzero entries of a transform: ``((k, j, R_kj), ...)`` and ``((k, p_k), ...)``."""
    return (tuple((k, j, float(t[k, j])) for j in range(3) for k in range(3) if t[k, j] != 0.0),
            tuple((k, float(t[k, 3])) for k in range(3) if t[k, 3] != 0.0))


def _compose(cols, pos, rot_nz, pos_nz):
    """``(R, p) · (F, f)`` = ``(R F, p + R f)`` with ``R`` as columns and ``F``, ``f`` sparse."""
    px, py, pz = pos
    for k, v in pos_nz:
        c = cols[k]
        px, py, pz = px + c[0] * v, py + c[1] * v, pz + c[2] * v
    out = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    for k, j, v in rot_nz:
        c, o = cols[k], out[j]
        o[0] += c[0] * v
        o[1] += c[1] * v
        o[2] += c[2] * v
    return out, (px, py, pz)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b`` over the last axis (broadcast); several times faster than np.cross on small arrays."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def tcp_chain(tool: Tool) -> pk.SerialChain:
    """The pytorch-kinematics serial chain base_link → tcp (float64)."""
    chain = pk.build_serial_chain_from_urdf(urdf_text(tool).encode(), "tcp")
    return chain.to(dtype=torch.float64)


def full_chain(tool: Tool) -> pk.Chain:
    """The pytorch-kinematics tree with every link (for link poses in the clearance)."""
    return pk.build_chain_from_urdf(urdf_text(tool).encode()).to(dtype=torch.float64)


# ------------------------------------------------------------------------- pybullet
#: Link pairs left out of self-collision: the gripper holds the cup, and the rest were never in
#: contact in 3000 uniform samples within the scenarios' joint limits (the criterion of MoveIt's
#: setup assistant); checking them would only cost time.
NEVER_COLLIDING = (("gripper", "cup"), ("base_link_inertia", "upper_arm_link"), ("wrist_1_link", "wrist_3_link"),
                   ("forearm_link", "wrist_2_link"), ("wrist_1_link", "gripper"), ("wrist_1_link", "cup"),
                   ("wrist_2_link", "gripper"), ("wrist_2_link", "cup"))

class BulletScene:
    """A pybullet ``DIRECT`` world of its own (one per scenario instance) with the arm and
    static boxes. ``colliding(q)`` is exact up to pybullet's geometry: link meshes are their
    convex hulls, primitives are exact.

    Self-collision covers every pair of geometry-carrying links except those joined by one joint
    (through geometry-free links such as ``flange``/``tool0``); ``ignore`` removes further pairs
    (by default :data:`NEVER_COLLIDING`).
    """

    def __init__(self, tool: Tool, ignore: tuple[tuple[str, str], ...] = NEVER_COLLIDING) -> None:
        self.client = p.connect(p.DIRECT)
        self.robot = p.loadURDF(resolved_urdf(tool), useFixedBase=True,
                                flags=p.URDF_USE_SELF_COLLISION, physicsClientId=self.client)
        self.link_index = {"base_link": -1}
        self.joint_index = {}
        for i in range(p.getNumJoints(self.robot, physicsClientId=self.client)):
            info = p.getJointInfo(self.robot, i, physicsClientId=self.client)
            self.link_index[info[12].decode()] = i
            if info[1].decode() in JOINTS:
                self.joint_index[info[1].decode()] = i
        self.joints = [self.joint_index[j] for j in JOINTS]
        geometric = list(ARM_LINKS) + [part.name for part in tool.parts]
        adjacent = set(zip(ARM_LINKS[:-1], ARM_LINKS[1:])) | {("wrist_3_link", part.name) for part in tool.parts}
        self.self_pairs = []
        for a_i, a in enumerate(geometric):
            for b in geometric[a_i + 1:]:
                ia, ib = self.link_index[a], self.link_index[b]
                if (a, b) in adjacent or (a, b) in ignore or (b, a) in ignore:
                    p.setCollisionFilterPair(self.robot, self.robot, ia, ib, 0, physicsClientId=self.client)
                else:
                    self.self_pairs.append((a, b))
        # geometry-free links (base_link, flange, tool0, tcp, base) never collide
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

    def close(self) -> None:
        if self.client is not None and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass


# ------------------------------------------------------------------------------ IK
def rotation_log(rot: np.ndarray) -> np.ndarray:
    """Rotation vectors ``[N, 3]`` of rotation matrices ``[N, 3, 3]`` (angle ≤ π)."""
    cos = np.clip((np.trace(rot, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    vee = np.stack([rot[:, 2, 1] - rot[:, 1, 2], rot[:, 0, 2] - rot[:, 2, 0], rot[:, 1, 0] - rot[:, 0, 1]], axis=1)
    sin = np.sin(angle)
    small = sin < 1e-6
    scale = np.where(small, 0.5 + angle ** 2 / 12.0, angle / (2.0 * np.where(small, 1.0, sin)))
    out = scale[:, None] * vee
    # near π the skew part vanishes: recover the axis from the symmetric part
    near_pi = small & (cos < 0)
    for i in np.flatnonzero(near_pi):
        sym = (rot[i] + np.eye(3)) / 2.0
        axis = sym[np.argmax(np.diag(sym))]
        out[i] = angle[i] * axis / np.linalg.norm(axis)
    return out


def solve_ik(kin: Kinematics, target: np.ndarray, seed: np.ndarray, bounds: np.ndarray, *,
             iters: int = 100, tol: float = 1e-22) -> tuple[np.ndarray, bool]:
    """Damped least-squares IK of ``T_tcp = target`` ([4, 4]) from ``seed``, clamped to
    ``bounds``; deterministic (no randomness), so query generation is reproducible."""
    q = np.array(seed, dtype=np.float64)
    for _ in range(iters):
        t, jac = kin.tcp_and_jacobian(q[None])
        err = np.concatenate([target[:3, 3] - t[0, :3, 3],
                              t[0, :3, :3] @ rotation_log((t[0, :3, :3].T @ target[:3, :3])[None])[0]])
        if err @ err < tol:
            return q, True
        j = jac[0]
        dq = j.T @ np.linalg.solve(j @ j.T + 1e-6 * np.eye(6), err)
        q = np.clip(q + dq, bounds[:, 0], bounds[:, 1])
    return q, False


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

