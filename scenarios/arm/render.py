"""Offscreen pybullet (TinyRenderer) snapshots of an arm scenario along paths: a few key frames per
planner, as one figure a paper column wide (PNG or PDF)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as p

WIDTH, HEIGHT = 480, 400


def _snapshot(scenario, q: np.ndarray) -> np.ndarray:
    scenario.place_obstacles(q)
    scenario.scene.set_joints(q)
    client = scenario.scene.client
    # from behind the robot's left shoulder, looking at the scenario's target
    view = p.computeViewMatrixFromYawPitchRoll(list(scenario.camera_target), scenario.camera_distance, -120.0, -28.0, 0.0, 2, physicsClientId=client)
    proj = p.computeProjectionMatrixFOV(45.0, WIDTH / HEIGHT, 0.05, 5.0, physicsClientId=client)
    img = p.getCameraImage(WIDTH, HEIGHT, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=client)
    return np.reshape(img[2], (HEIGHT, WIDTH, 4))[:, :, :3]


def _crop(images: list[np.ndarray], margin: int = 6) -> list[np.ndarray]:
    """Cut the background around the scene, by one box common to all frames (so they align)."""
    stack = np.stack(images).astype(np.int16)
    background = stack[:, :1, :1, :]
    busy = np.any(np.abs(stack - background) > 8, axis=(0, 3))
    rows, cols = np.flatnonzero(busy.any(axis=1)), np.flatnonzero(busy.any(axis=0))
    if len(rows) == 0:
        return images
    r0, r1 = max(0, rows[0] - margin), min(busy.shape[0], rows[-1] + margin + 1)
    c0, c1 = max(0, cols[0] - margin), min(busy.shape[1], cols[-1] + margin + 1)
    return [im[r0:r1, c0:c1] for im in images]


#: Figure width: one column of a two-column paper.
COLUMN_IN = 3.4


def render_strip(scenario, paths: list[np.ndarray], file, *, frames: int = 3, title: str | None = None,
                 labels: list[str] | None = None, dpi: int = 300) -> None:
    """One row per path (labelled by its ``labels`` entry) of ``frames`` key frames — start,
    evenly spaced middle ones, goal — one paper column wide (``dpi``: 300 for print, less for a
    small page figure)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cmpbench.report.figures import reproducible_metadata

    picks = [np.linspace(0, len(path) - 1, frames).round().astype(int) for path in paths]
    flat = _crop([_snapshot(scenario, path[i]) for path, idx in zip(paths, picks) for i in idx])
    h, w = flat[0].shape[:2]
    panel_w = COLUMN_IN / frames
    fig, axes = plt.subplots(len(paths), frames, figsize=(COLUMN_IN, len(paths) * panel_w * h / w + (0.25 if title else 0.1)),
                             squeeze=False)
    names = ["start"] + [f"{k / (frames - 1):.0%}" for k in range(1, frames - 1)] + ["goal"] if frames > 1 else ["start"]
    for r in range(len(paths)):
        for c in range(frames):
            ax = axes[r, c]
            ax.imshow(flat[r * frames + c])
            ax.set_xticks([])
            ax.set_yticks([])
            for spine in ax.spines.values():
                spine.set_linewidth(0.3)
            if r == 0:
                ax.set_title(names[c], fontsize=6, pad=2)
        if labels:
            axes[r, 0].set_ylabel(labels[r].replace("[", "\n["), fontsize=5, rotation=90, labelpad=2)
    if title:
        fig.suptitle(title, fontsize=7)
    fig.subplots_adjust(left=0.08, right=1.0, bottom=0.0, top=1 - (0.25 if title else 0.1) / fig.get_figheight(),
                        wspace=0.02, hspace=0.04)
    Path(file).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(file, dpi=dpi, metadata=reproducible_metadata(file))
    plt.close(fig)
