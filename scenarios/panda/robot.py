"""The Franka Emika Panda as configuration of :mod:`cmpbench.scenarios.arm`: its URDF with a tool,
its seven arm joints, geometry links and the link pairs left out of self-collision.

The URDF and collision meshes are those of ``pybullet_data`` (``franka_panda/panda.urdf``, shipped
in the pybullet wheel; Apache-2.0, ``franka_panda/LICENSE.txt``). Its meshes are named
``package://meshes/...``, which :func:`urdf_text` rewrites to the installed files. The two
prismatic finger joints are not actuated here: the fingers and their joints are removed and the
closed fingers are replaced by a box (:data:`FINGERS`) that holds the tool (the tray and its
handle, :mod:`.tray`), appended as fixed links under ``panda_hand``. Nothing is downloaded at run time.

Frames: the world frame is ``panda_link0`` (the root link ``world`` coincides with it) (x forward, y left, z up; metres, radians). The tool
mount is ``panda_hand`` (z along the approach, out of the flange; y the fingers' closing
direction; x across the hand); it is ``panda_link8`` (the flange, 0.107 m along link 7's z)
turned by −π/4 about z.
"""
from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from functools import lru_cache

from cmpbench.scenarios.arm.scene import Arm
from cmpbench.scenarios.arm.urdf import Part, Tool, attach_tool
from cmpbench.types import CmpbenchError

JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
#: URDF links carrying collision geometry, base to tip (the arm's own links).
ARM_LINKS = tuple(f"panda_link{i}" for i in range(8)) + ("panda_hand",)
#: Link pairs left out of self-collision (besides the hand and its tool, rigidly attached): they
#: were in contact in none of 3000 uniform samples within the joint limits (the criterion
#: of MoveIt's setup assistant); checking them would only cost time. A test re-checks that they never touch.
NEVER_COLLIDING = (("panda_link0", "panda_link2"), ("panda_link0", "panda_link3"),
                   ("panda_link0", "panda_link4"), ("panda_link1", "panda_link3"), ("panda_link1", "panda_link4"),
                   ("panda_link2", "panda_link4"), ("panda_link3", "panda_link5"), ("panda_link3", "panda_link6"),
                   ("panda_link3", "panda_link7"), ("panda_link4", "panda_link6"), ("panda_link4", "panda_link7"),
                   ("panda_link3", "panda_hand"), ("panda_link4", "panda_hand"), ("panda_link3", "fingers"),
                   ("panda_link4", "fingers"), ("panda_link5", "fingers"))
#: The closed fingers (both ``finger.obj`` hulls at zero opening: 2 × 2 × 5.4 cm; hand frame).
FINGERS = Part("fingers", "box", (0.01, 0.026, 0.027), (0.0, 0.0, 0.0854), rgba=(0.3, 0.3, 0.32, 1.0))
#: Spheres per link of the torch clearance's cover (:class:`cmpbench.scenarios.arm.clearance.ArmGeometry`).
CLEARANCE_SPHERES = {"panda_link0": 6, "panda_link1": 10, "panda_link2": 10, "panda_link3": 10, "panda_link4": 10,
                     "panda_link5": 12, "panda_link6": 8, "panda_link7": 6, "panda_hand": 8}
PART_SPHERES = {"box": 8, "cylinder": 6}
_FINGER_LINKS = ("panda_leftfinger", "panda_rightfinger")


def _asset_root() -> str:
    import pybullet_data

    root = os.path.join(pybullet_data.getDataPath(), "franka_panda")
    if not os.path.exists(os.path.join(root, "panda.urdf")):
        raise CmpbenchError("pybullet_data does not ship franka_panda/panda.urdf; reinstall pybullet")
    return root


@lru_cache(maxsize=None)
def urdf_text(tool: Tool) -> str:
    """The Panda URDF with absolute mesh paths, no finger joints and ``tool``'s links appended."""
    root_dir = _asset_root()
    robot = ET.parse(os.path.join(root_dir, "panda.urdf")).getroot()
    for mesh in robot.iter("mesh"):
        mesh.set("filename", os.path.join(root_dir, mesh.get("filename").replace("package://", "")))
    for link in list(robot.findall("link")):
        if link.get("name") in _FINGER_LINKS:
            robot.remove(link)
    for joint in list(robot.findall("joint")):
        if joint.find("child").get("link") in _FINGER_LINKS:
            robot.remove(joint)
    # a geometry-free root, so that panda_link0's geometry hangs off a fixed joint as every other
    # link's does (pybullet reports no link state for a root)
    robot.insert(0, ET.fromstring('<link name="world"/>'))
    robot.insert(1, ET.fromstring('<joint name="world-panda_link0" type="fixed"><parent link="world"/>'
                                  '<child link="panda_link0"/><origin xyz="0 0 0" rpy="0 0 0"/></joint>'))
    attach_tool(robot, tool, "panda_hand")
    return ET.tostring(robot, encoding="unicode")


def arm(tool: Tool) -> Arm:
    """The Panda carrying ``tool``."""
    return Arm(urdf_text(tool), JOINTS, ARM_LINKS + tuple(part.name for part in tool.parts), NEVER_COLLIDING)


def clearance_spheres(tool: Tool) -> dict[str, int]:
    return CLEARANCE_SPHERES | {part.name: PART_SPHERES[part.kind] for part in tool.parts}
