"""Two UR5e arms facing each other as one kinematic tree: configuration of :mod:`cmpbench.scenarios.arm`.

The tree's root is a geometry-free ``world`` link; each arm is the UR5e URDF of
:func:`cmpbench.scenarios.ur5e.robot.urdf_text` (compas-robots' URDF and collision meshes, with
its tool attached under ``tool0``) with every link and joint name prefixed (``a_``, ``b_``) and its
``base_link`` fixed to the world at the arm's base pose. Arm ``a`` carries the box as a tool
part, so the box's pose is arm ``a``'s forward kinematics; arm ``b`` holds the box's far face.

Frames: world z up, the table top at z = −5 mm (each base plate stands 5 mm above it, as in
``cup-v1``); arm ``a``'s base at ``(−BASE_X, −BASE_Y, 0)`` facing +x, arm ``b``'s at ``(+BASE_X,
+BASE_Y, 0)`` facing −x (turned by π about z), so the same joint values put the two arms in poses
turned by π about the world z axis into each other.
"""
from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path

import numpy as np

from cmpbench.scenarios.arm.scene import Arm
from cmpbench.scenarios.arm.urdf import Part, Tool
from cmpbench.scenarios.ur5e import robot as ur5e
from cmpbench.scenarios.ur5e import spheres as ur5e_spheres

PREFIXES = ("a_", "b_")
#: Half the distance between the two bases (m): each tool centre point works 0.3–0.5 m from its
#: base, where the UR5e (reach 0.85 m) is far from its singular stretched-out poses.
BASE_X = 0.62
#: Sideways shift of each base (m): the UR5e's wrist sits d4 = 13.3 cm off the plane of its
#: shoulder and elbow, so with the bases on the x axis a box between them is reached with wrist 2
#: at 1.0 rad and at one station 0.04 rad from its singular value 0 (wrists 1 and 3 aligned);
#: shifted by 15 cm the box at the centre has wrist 2 at π/2, at the stations within [0.25, 2.6].
BASE_Y = 0.15
#: The grasp: the tool centre point 12 cm along tool0's z, on the box face (the gripper body ends
#: at 10 cm, its fingers or pads close the 2 cm to the face).
TCP_Z = 0.12
#: The box (half extents, m) in the box frame = arm a's tool frame at the grasp: x (world up when
#: level) 8 cm, y 10 cm, z (between the grippers) 15 cm: a 16 × 20 × 30 cm box.
BOX_HALF = (0.08, 0.10, 0.15)
BOX = Part("box", "box", BOX_HALF, (0.0, 0.0, TCP_Z + BOX_HALF[2]), rgba=(0.85, 0.55, 0.2, 1.0))
TOOLS = (Tool(parts=(ur5e.GRIPPER, BOX), tcp_z=TCP_Z), Tool(parts=(ur5e.GRIPPER,), tcp_z=TCP_Z))
#: Base poses (x, y, yaw) of arms a and b.
BASES = ((-BASE_X, -BASE_Y, 0.0), (BASE_X, BASE_Y, np.pi))


def _prefixed(prefix: str, tool: Tool) -> ET.Element:
    """The UR5e URDF with ``tool`` and every link, joint and material name prefixed (no transmissions)."""
    robot = ET.fromstring(ur5e.urdf_text(tool))
    for t in robot.findall("transmission"):
        robot.remove(t)
    for el in robot.iter():
        key = {"link": "name", "joint": "name", "material": "name", "parent": "link", "child": "link"}.get(el.tag)
        if key and el.get(key):
            el.set(key, prefix + el.get(key))
    return robot


@lru_cache(maxsize=None)
def urdf_text() -> str:
    """One URDF: ``world`` with both arms (prefixed names) fixed to it, arm a carrying the box."""
    root = ET.Element("robot", name="dual_ur5e")
    root.append(ET.fromstring('<link name="world"/>'))
    for prefix, tool, (x, y, yaw) in zip(PREFIXES, TOOLS, BASES):
        arm = _prefixed(prefix, tool)
        for child in arm:
            root.append(child)
        root.append(ET.fromstring(f'<joint name="world-{prefix}base" type="fixed"><parent link="world"/>'
                                  f'<child link="{prefix}base_link"/><origin xyz="{x!r} {y!r} 0.0" rpy="0 0 {yaw!r}"/></joint>'))
    return ET.tostring(root, encoding="unicode")


JOINTS = tuple(p + j for p in PREFIXES for j in ur5e.JOINTS)
#: Geometry links: both arms (the static bases first), grippers, the box.
LINKS = tuple(p + n for p in PREFIXES for n in ur5e.ARM_LINKS[:1]) + \
    tuple(p + n for p in PREFIXES for n in ur5e.ARM_LINKS[1:] + ("gripper",)) + ("a_box",)
#: Pairs left out of self-collision: each arm's own pairs the UR5e leaves out (never in contact
#: within its joint limits, :data:`cmpbench.scenarios.ur5e.robot.NEVER_COLLIDING`); the box and
#: arm b's gripper and wrist 3, which hold it; and the pairs of the parts rigidly held together
#: while the box is held (arm a's wrist 3 and gripper with arm b's), at least the box's 30 cm apart.
_HELD = ("a_wrist_3_link", "a_gripper", "a_box", "b_wrist_3_link", "b_gripper")
NEVER_COLLIDING = tuple((p + a, p + b) for p in PREFIXES for a, b in ur5e.NEVER_COLLIDING if "cup" not in (a, b)) + \
    tuple((a, b) for i, a in enumerate(_HELD) for b in _HELD[i + 1:] if a[:2] != b[:2])


def arm() -> Arm:
    return Arm(urdf_text(), JOINTS, LINKS, NEVER_COLLIDING)


#: The box's fitted spheres (:func:`cmpbench.scenarios.arm.spheres.fit`, seconds), stored like the
#: UR5e's; ``python -m cmpbench.scenarios.dual_ur5e.robot`` rewrites the file, and the tests check
#: containment of the stored spheres against the box, so a stale file fails them.
BOX_SPHERES = Path(__file__).with_name("box_spheres.json")


def spheres() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The UR5e's fitted sphere model under both prefixes, and the box's."""
    fitted = ur5e_spheres.load()
    box = json.loads(BOX_SPHERES.read_text())
    return {p + n: fitted[n] for p in PREFIXES for n in ur5e.ARM_LINKS + ("gripper",)} | \
        {"a_box": (np.array(box["outer"]), np.array(box["inner"]))}


def _write_box_spheres() -> None:
    from cmpbench.scenarios.arm.spheres import fit, micrometres
    from cmpbench.scenarios.arm.urdf import link_hulls

    outer, inner = fit(link_hulls(urdf_text())["a_box"].vertices, slack=ur5e_spheres.SLACK)
    BOX_SPHERES.write_text(json.dumps({"outer": micrometres(outer, +1),
                                       "inner": micrometres(inner, -1)}) + "\n")


def clearance_spheres() -> dict[str, int]:
    per = ur5e.CLEARANCE_SPHERES | {"gripper": ur5e.PART_SPHERES["box"]}
    return {p + n: k for p in PREFIXES for n, k in per.items()} | {"a_box": 12}


if __name__ == "__main__":
    _write_box_spheres()
