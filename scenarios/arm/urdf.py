"""URDF handling shared by every arm: a tool of primitive parts appended as fixed links, the
temporary copy pybullet loads, and each link's collision geometry as the convex hull pybullet
collides it as."""
from __future__ import annotations

import atexit
import dataclasses
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from functools import lru_cache

import numpy as np
import trimesh

from cmpbench.scenarios.arm.chain import origin


@dataclasses.dataclass(frozen=True)
class Part:
    """A primitive tool part fixed to the tool mount: ``kind`` is ``"box"`` (``size`` = half
    extents) or ``"cylinder"`` (``size`` = (radius, half length), axis along the part's local z)."""

    name: str
    kind: str
    size: tuple[float, ...]
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rgba: tuple[float, float, float, float] = (0.25, 0.25, 0.28, 1.0)


@dataclasses.dataclass(frozen=True)
class Tool:
    """What the arm carries: primitive parts and the tool centre point ``tcp`` (offset along the
    mount's z)."""

    parts: tuple[Part, ...]
    tcp_z: float


def _fmt(v) -> str:
    return " ".join(repr(float(x)) for x in v)


_INERTIAL = '<inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>'


def attach_tool(robot: ET.Element, tool: Tool, mount: str) -> None:
    """Append ``tool``'s parts and its ``tcp`` link to ``robot`` as fixed children of ``mount``
    (in place), and give every link an inertia (pybullet warns about links without one)."""
    for part in tool.parts:
        geom = (f'<box size="{_fmt(2 * np.asarray(part.size))}"/>' if part.kind == "box" else
                f'<cylinder radius="{part.size[0]!r}" length="{2 * part.size[1]!r}"/>')
        at = f'<origin xyz="{_fmt(part.xyz)}" rpy="{_fmt(part.rpy)}"/>'
        robot.append(ET.fromstring(
            f'<link name="{part.name}"><visual>{at}<geometry>{geom}</geometry>'
            f'<material name="{part.name}"><color rgba="{_fmt(part.rgba)}"/></material></visual>'
            f'<collision>{at}<geometry>{geom}</geometry></collision>'
            f'{_INERTIAL}</link>'))
        robot.append(ET.fromstring(f'<joint name="{mount}-{part.name}" type="fixed"><parent link="{mount}"/>'
                                   f'<child link="{part.name}"/><origin xyz="0 0 0" rpy="0 0 0"/></joint>'))
    robot.append(ET.fromstring('<link name="tcp"/>'))
    for link in robot.findall("link"):
        if link.find("inertial") is None:
            link.append(ET.fromstring(_INERTIAL))
    robot.append(ET.fromstring(f'<joint name="{mount}-tcp" type="fixed"><parent link="{mount}"/><child link="tcp"/>'
                               f'<origin xyz="0 0 {tool.tcp_z!r}" rpy="0 0 0"/></joint>'))


_TMP_DIRS: list[str] = []


@atexit.register
def _cleanup() -> None:
    for d in _TMP_DIRS:
        shutil.rmtree(d, ignore_errors=True)


@lru_cache(maxsize=None)
def temporary_file(urdf: str) -> str:
    """Path of a temporary copy of the URDF text ``urdf`` (pybullet reads files; removed at exit)."""
    d = tempfile.mkdtemp(prefix="cmpbench-arm-")
    _TMP_DIRS.append(d)
    path = os.path.join(d, "robot.urdf")
    with open(path, "w") as f:
        f.write(urdf)
    return path


def link_hulls(urdf: str) -> dict[str, trimesh.Trimesh]:
    """Collision geometry of each link that has one, in its link frame: meshes as their convex
    hulls (pybullet's treatment of URDF meshes), primitives exactly (cylinders as 64-gons)."""
    out = {}
    for link in ET.fromstring(urdf).findall("link"):
        col = link.find("collision")
        if col is None:
            continue
        geom = col.find("geometry")
        if geom.find("mesh") is not None:
            shape = trimesh.load(geom.find("mesh").get("filename"), force="mesh").convex_hull
        elif geom.find("box") is not None:
            shape = trimesh.creation.box(extents=[float(v) for v in geom.find("box").get("size").split()])
        else:
            cyl = geom.find("cylinder")
            shape = trimesh.creation.cylinder(radius=float(cyl.get("radius")), height=float(cyl.get("length")),
                                              sections=64)
        shape.apply_transform(origin(col))
        out[link.get("name")] = shape
    return out
