"""The UR5e's sphere model: outer and inner spheres of every link's collision hull and of the
tool parts (:func:`cmpbench.scenarios.arm.spheres.fit`), fitted once and stored in
``spheres.json`` beside this module (fitting takes minutes; ``python -m
cmpbench.scenarios.ur5e.spheres`` rewrites the file, and the tests check containment of the
stored spheres against the hulls, so a stale file fails them)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from cmpbench.types import CmpbenchError

FILE = Path(__file__).with_name("spheres.json")
#: Protrusion the greedy placement aims for (m); the proof does not depend on it.
SLACK = 0.006


def load() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``{link: (outer [K, 4], inner [K, 4])}`` in link frames."""
    data = json.loads(FILE.read_text())
    return {name: (np.array(v["outer"]), np.array(v["inner"])) for name, v in data.items()}


def bullet_cores(scene, names, margin: float) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """``({link: [V, 3]}, {box link: rotation [3, 3]})``: the cores pybullet collides, in URDF
    link frames, read from the scene itself (so that the exact test in the sphere model sees
    pybullet's vertices: its convex hull drops near-coplanar points, up to 0.06 mm from the
    mesh's own hull). A mesh is its hull's vertices (grown by ``margin``); a box is its corners
    shrunk by ``margin``, and its axes."""
    import pybullet as p

    out, box_links = {}, {}
    for name in names:
        link = scene.link_index[name]
        shapes = p.getCollisionShapeData(scene.robot, link, physicsClientId=scene.client)
        if len(shapes) != 1 or shapes[0][2] not in (p.GEOM_MESH, p.GEOM_BOX):
            raise CmpbenchError(f"link {name}: expected one mesh or box collision shape, got {shapes}")
        state = p.getLinkState(scene.robot, link, physicsClientId=scene.client)   # pybullet's link frame: inertial
        inertial = np.array(p.getMatrixFromQuaternion(state[3])).reshape(3, 3), np.array(state[2])
        if shapes[0][2] == p.GEOM_MESH:
            local = np.array(p.getMeshData(scene.robot, link, physicsClientId=scene.client)[1])
        else:
            half = np.array(shapes[0][3]) / 2 - margin
            corners = half * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
            rot = np.array(p.getMatrixFromQuaternion(shapes[0][6])).reshape(3, 3)
            local = corners @ rot.T + np.array(shapes[0][5])
            box_links[name] = inertial[0] @ rot
        out[name] = local @ inertial[0].T + inertial[1]
    return out, box_links


def _write() -> None:
    from tqdm import tqdm

    from cmpbench.scenarios.arm.spheres import fit
    from cmpbench.scenarios.ur5e.clearance import _link_hulls
    from cmpbench.scenarios.ur5e.cup import CupScenario

    hulls = _link_hulls(CupScenario.tool)           # arm links, gripper and cup (door-v1 has no cup)
    out = {}
    for name, hull in tqdm(hulls.items(), desc="fitting spheres"):
        outer, inner = fit(hull.vertices, slack=SLACK)
        out[name] = {"outer": _micrometres(outer, +1), "inner": _micrometres(inner, -1)}
    FILE.write_text(json.dumps(out) + "\n")


def _micrometres(spheres: np.ndarray, grow: int) -> list:
    """Spheres rounded to µm for the file; moving a centre by ≤ 0.9 µm is paid for by growing
    (outer, ``grow`` +1) or shrinking (inner, −1) the radius by 1 µm, rounded the same way."""
    centre = np.round(spheres[:, :3], 6)
    radius = spheres[:, 3] + grow * 1e-6
    radius = np.ceil(radius * 1e6) / 1e6 if grow > 0 else np.maximum(np.floor(radius * 1e6) / 1e6, 0.0)
    return np.round(np.column_stack([centre, radius]), 6).tolist()


if __name__ == "__main__":
    _write()
