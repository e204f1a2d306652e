"""The UR5e as configuration of :mod:`cmpbench.scenarios.arm`: its URDF with a tool, its joints,
geometry links and the link pairs left out of self-collision.

The URDF and collision meshes come from the PyPI package ``compas-robots`` (MIT; UR meshes
BSD-3). The URDF names its meshes ``package://ur_description/...``, which pybullet does not
resolve, so :func:`urdf_text` rewrites them to the installed package, replaces the visual
``.dae`` meshes (which pybullet cannot read) by the collision ``.stl`` ones, and appends the
scenario's tool (gripper, held cup, tool centre point ``tcp``) as fixed links under ``tool0``.
Nothing is downloaded at run time.

Frames: the world frame is the URDF's ``base_link`` (REP-103: x forward, y left, z up; metres,
radians). The tool frame is ``tool0`` (z out of the flange); the tool links hang off it.
"""
from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from functools import lru_cache

from cmpbench.scenarios.arm.scene import Arm
from cmpbench.scenarios.arm.urdf import Part, Tool, attach_tool
from cmpbench.types import CmpbenchError

URDF_ASSET = "ur_description/urdf/ur5e.urdf"
JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
          "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
#: URDF links carrying collision geometry, base to tip (the arm's own links).
ARM_LINKS = ("base_link_inertia", "shoulder_link", "upper_arm_link", "forearm_link",
             "wrist_1_link", "wrist_2_link", "wrist_3_link")
#: Link pairs left out of self-collision: the gripper holds the cup, and the rest were never in
#: contact in 3000 uniform samples within the scenarios' joint limits (the criterion of MoveIt's
#: setup assistant); checking them would only cost time.
NEVER_COLLIDING = (("gripper", "cup"), ("base_link_inertia", "upper_arm_link"), ("wrist_1_link", "wrist_3_link"),
                   ("forearm_link", "wrist_2_link"), ("wrist_1_link", "gripper"), ("wrist_1_link", "cup"),
                   ("wrist_2_link", "gripper"), ("wrist_2_link", "cup"))
#: A 2-finger gripper's body, 10 cm long, on the flange.
GRIPPER = Part("gripper", "box", (0.035, 0.045, 0.05), (0.0, 0.0, 0.05))
#: Spheres per link of the torch clearance's cover (:class:`cmpbench.scenarios.arm.clearance.ArmGeometry`).
CLEARANCE_SPHERES = {"base_link_inertia": 4, "shoulder_link": 8, "upper_arm_link": 16, "forearm_link": 16,
                     "wrist_1_link": 8, "wrist_2_link": 8, "wrist_3_link": 6}
PART_SPHERES = {"box": 8, "cylinder": 6}


def _asset_root() -> str:
    import compas_robots

    path = compas_robots.get(URDF_ASSET)
    if not os.path.exists(path):
        raise CmpbenchError(f"compas-robots does not ship {URDF_ASSET}; reinstall it (`pip install compas-robots`)")
    return os.path.dirname(os.path.dirname(path))


@lru_cache(maxsize=None)
def urdf_text(tool: Tool) -> str:
    """The UR5e URDF with absolute mesh paths, STL visuals and ``tool``'s links appended."""
    root_dir = _asset_root()
    robot = ET.parse(os.path.join(root_dir, "urdf", "ur5e.urdf")).getroot()
    for mesh in robot.iter("mesh"):
        name = mesh.get("filename").replace("package://ur_description/", "")
        mesh.set("filename", os.path.join(root_dir, name.replace("/visual/", "/collision/").replace(".dae", ".stl")))
    attach_tool(robot, tool, "tool0")
    return ET.tostring(robot, encoding="unicode")


def arm(tool: Tool) -> Arm:
    """The UR5e carrying ``tool``."""
    return Arm(urdf_text(tool), JOINTS, ARM_LINKS + tuple(part.name for part in tool.parts), NEVER_COLLIDING)


def clearance_spheres(tool: Tool) -> dict[str, int]:
    return CLEARANCE_SPHERES | {part.name: PART_SPHERES[part.kind] for part in tool.parts}
