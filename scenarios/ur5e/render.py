"""Offscreen pybullet (TinyRenderer) snapshots of the arm along paths, as one PNG strip."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as p

WIDTH, HEIGHT = 480, 400


def _snapshot(scenario, q: np.ndarray) -> np.ndarray:
    scenario._pose_obstacles(q)
    scenario.scene.set_joints(q)
    client = scenario.scene.client
    # from behind the robot's left shoulder, looking into the cabinet
    target = [scenario.cabinet.front * 0.7, scenario.cabinet.centre_y * 0.6, 0.3]
    view = p.computeViewMatrixFromYawPitchRoll(target, 1.5, -120.0, -28.0, 0.0, 2, physicsClientId=client)
    proj = p.computeProjectionMatrixFOV(45.0, WIDTH / HEIGHT, 0.05, 5.0, physicsClientId=client)
    img = p.getCameraImage(WIDTH, HEIGHT, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=client)
    return np.reshape(img[2], (HEIGHT, WIDTH, 4))[:, :, :3]


def render_strip(scenario, paths: list[np.ndarray], file, *, frames: int = 4, title: str | None = None,
                 labels: list[str] | None = None) -> None:
    """One row per path (titled by its ``labels`` entry), ``frames`` evenly spaced snapshots per
    row (first and last included)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cmpbench.report.figures import reproducible_metadata

    rows = [[_snapshot(scenario, path[i]) for i in np.linspace(0, len(path) - 1, frames).round().astype(int)]
            for path in paths]
    fig, axes = plt.subplots(len(rows), frames, figsize=(3.6 * frames, 3.0 * len(rows)), squeeze=False)
    for r, row in enumerate(rows):
        for c, im in enumerate(row):
            axes[r, c].imshow(im)
            axes[r, c].axis("off")
        if labels:
            axes[r, 0].set_title(labels[r], fontsize=9, loc="left")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    Path(file).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(file, dpi=100, metadata=reproducible_metadata(file))
    plt.close(fig)
