"""A robot's kinematic tree read from its URDF: revolute joints with arbitrary axes, fixed
joints folded into the transforms, and every link's frame as (moving joint, fixed offset).

This is what the kinematics (:mod:`cmpbench.scenarios.arm.kinematics`) and the compiled kernels of
:mod:`cmpbench.scenarios.arm.collision` take: joint ``j``
has a parent joint ``parent[j]`` (−1: the root), a fixed transform ``origin[j]`` from the
parent joint's child frame to joint ``j``'s frame, and an axis; its child frame is
``T_parent · origin_j · Rot(axis_j, q_j)`` (URDF convention). A serial arm, a tree (two arms on
one torso) and a tool hanging off a fixed flange are all this form.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from cmpbench.types import CmpbenchError


def _rpy(rpy) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def origin(el) -> np.ndarray:
    """``[4, 4]`` of an URDF element's ``<origin>`` (identity when absent)."""
    t = np.eye(4)
    o = el.find("origin")
    if o is not None:
        t[:3, :3] = _rpy([float(v) for v in o.get("rpy", "0 0 0").split()])
        t[:3, 3] = [float(v) for v in o.get("xyz", "0 0 0").split()]
    return t


class Chain:
    """The tree of ``joints`` (names of the actuated revolute joints, in configuration order)
    in ``urdf`` (text). ``frame(link)`` is ``(joint index or −1, offset [4, 4])``."""

    def __init__(self, urdf: str, joints: tuple[str, ...]) -> None:
        robot = ET.fromstring(urdf)
        self.names = tuple(joints)
        by_child = {j.find("child").get("link"): j for j in robot.findall("joint")}
        self._frames: dict[str, tuple[int, np.ndarray]] = {}
        index = {name: i for i, name in enumerate(joints)}
        self.parent = np.full(len(joints), -1, dtype=np.int64)
        self.origin = np.zeros((len(joints), 4, 4))
        self.axis = np.zeros((len(joints), 3))

        def resolve(link: str) -> tuple[int, np.ndarray]:
            if link in self._frames:
                return self._frames[link]
            j = by_child.get(link)
            if j is None:                                   # the root
                out = (-1, np.eye(4))
            elif j.get("name") in index:
                k = index[j.get("name")]
                par, off = resolve(j.find("parent").get("link"))
                self.parent[k], self.origin[k] = par, off @ origin(j)
                axis = np.array([float(v) for v in (j.find("axis").get("xyz") if j.find("axis") is not None
                                                    else "1 0 0").split()])
                self.axis[k] = axis / np.linalg.norm(axis)
                out = (k, np.eye(4))
            elif j.get("type") == "fixed":
                par, off = resolve(j.find("parent").get("link"))
                out = (par, off @ origin(j))
            else:
                raise CmpbenchError(f"joint {j.get('name')} ({j.get('type')}) is neither fixed nor listed as actuated")
            self._frames[link] = out
            return out

        for link in robot.findall("link"):
            resolve(link.get("name"))
        missing = [n for n in joints if n not in {j.get("name") for j in robot.findall("joint")}]
        if missing:
            raise CmpbenchError(f"the URDF has no joints {missing}")
        order = [k for k in range(len(joints)) if self.parent[k] >= k]
        if order:
            raise CmpbenchError("list the actuated joints parents first (each after the joint it hangs from)")

    def frame(self, link: str) -> tuple[int, np.ndarray]:
        if link not in self._frames:
            raise CmpbenchError(f"the URDF has no link {link!r}")
        return self._frames[link]

    def lineage(self) -> np.ndarray:
        """``[J, J]`` bool: ``[i, k]`` where joint ``i`` is joint ``k`` or one of its ancestors,
        i.e. where turning joint ``i`` moves joint ``k``'s child frame (a tree, not a chain)."""
        out = np.eye(len(self.names), dtype=bool)
        for k in range(len(self.names)):
            if self.parent[k] >= 0:
                out[:, k] |= out[:, self.parent[k]]
        return out
