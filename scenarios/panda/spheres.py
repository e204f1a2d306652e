"""The Panda's sphere model: outer and inner spheres of every link's collision hull and of the
tool parts (:func:`cmpbench.scenarios.arm.spheres.fit`), fitted once and stored in
``spheres.json`` beside this module (fitting takes minutes; ``python -m
cmpbench.scenarios.panda.spheres`` rewrites the file, and the tests check containment of the
stored spheres against the hulls, so a stale file fails them)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

FILE = Path(__file__).with_name("spheres.json")
#: Protrusion the greedy placement aims for (m); the proof does not depend on it.
SLACK = 0.006


def load() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``{link: (outer [K, 4], inner [K, 4])}`` in link frames."""
    data = json.loads(FILE.read_text())
    return {name: (np.array(v["outer"]), np.array(v["inner"])) for name, v in data.items()}


def _write() -> None:
    from tqdm import tqdm

    from cmpbench.scenarios.arm.spheres import fit, micrometres
    from cmpbench.scenarios.arm.urdf import link_hulls
    from cmpbench.scenarios.panda.robot import urdf_text
    from cmpbench.scenarios.panda.tray import TOOL

    out = {}
    for name, hull in tqdm(link_hulls(urdf_text(TOOL)).items(), desc="fitting spheres"):
        outer, inner = fit(hull.vertices, slack=SLACK)
        out[name] = {"outer": micrometres(outer, +1), "inner": micrometres(inner, -1)}
    FILE.write_text(json.dumps(out) + "\n")


if __name__ == "__main__":
    _write()
