"""The bookshelf in front of the Panda, built from boxes: MotionBenchMaker's *tall* bookshelf
(Chamzas, Quintero-Peña, Kingston, Orthey, Rakita, Gleicher, Toussaint & Kavraki,
"MotionBenchMaker: A Tool to Generate and Benchmark Motion Planning Datasets", IEEE RA-L 2022;
``configs/scenes/bookshelf/scene_tall.yaml`` of ``KavrakiLab/motion_bench_maker``, BSD-3).

From ``scene_tall.yaml`` (scene frame): four boards 1.2 m deep (x) × 1.0 m wide (y) × 0.04 m
thick, centred at x = 1.0, z = 0.7, 1.0, 1.3, 1.6; two sides 1.3 × 0.04 × 1.64 m centred at
x = 1.0, y = ±0.5, z = 0.82. ``configs/problems/bookshelf_tall_panda.yaml`` places the scene at
``base_offset`` (0.3, 0, −0.7) in the Panda's base frame, and ``variation_tall.yaml`` varies its
position by 0.1 m in x and y; this scenario fixes it at the nearest of those placements,
``base_offset`` (0.2, 0, −0.7): boards' front edge 0.6 m ahead of the base, the lowest board's
top 2 cm above it. Its lower two compartments (the tray's shelves) are then well within reach
of the Panda holding the tray out on its handle with the hand pointing down; the top one is not
(:mod:`.tray`). The scene's cans (clutter that MotionBenchMaker's queries
grasp) are left out: here the shelf boards and the upright tray make the problem. The robot
stands on a pedestal (the scene's sides reach 0.7 m below the base, to the floor).

All values are metres in the world frame (the robot's ``panda_link0``). A box is ``(name,
centre[3], half_extents[3])``, axis aligned.
"""
from __future__ import annotations

import numpy as np

#: MotionBenchMaker's scene_tall.yaml (scene frame).
BOARD_SIZE = (1.2, 1.0, 0.04)
BOARD_X, BOARD_Z = 1.0, (0.7, 1.0, 1.3, 1.6)
SIDE_SIZE = (1.3, 0.04, 1.64)
SIDE_X, SIDE_Y, SIDE_Z = 1.0, 0.5, 0.82
#: The scene's placement in the robot's base frame (bookshelf_tall_panda.yaml's base_offset,
#: moved 0.1 m towards the robot within variation_tall.yaml's range).
OFFSET = np.array([0.2, 0.0, -0.7])
#: The robot's pedestal: top 5 mm below the base, down to the floor.
PEDESTAL = ((-0.25, 0.15), (-0.15, 0.15), (-0.7, -0.005))


def boxes() -> list[tuple[str, np.ndarray, np.ndarray]]:
    half_b, half_s = np.array(BOARD_SIZE) / 2, np.array(SIDE_SIZE) / 2
    out = [(f"board_{i}", OFFSET + (BOARD_X, 0.0, z), half_b) for i, z in enumerate(BOARD_Z)]
    out += [(f"side_{name}", OFFSET + (SIDE_X, sign * SIDE_Y, SIDE_Z), half_s) for name, sign in (("right", -1), ("left", 1))]
    (x0, x1), (y0, y1), (z0, z1) = PEDESTAL
    out.append(("table", np.array([(x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2]),
                np.array([(x1 - x0) / 2, (y1 - y0) / 2, (z1 - z0) / 2])))
    return [(n, np.asarray(c, float), np.asarray(h, float)) for n, c, h in out]


def front() -> float:
    """x of the boards' front edge."""
    return float(OFFSET[0] + BOARD_X - BOARD_SIZE[0] / 2)


def compartment(i: int) -> tuple[float, float]:
    """``(z_bottom, z_top)`` of the free space above board ``i`` (0 = the lowest) and below the next."""
    half = BOARD_SIZE[2] / 2
    return float(OFFSET[2] + BOARD_Z[i] + half), float(OFFSET[2] + BOARD_Z[i + 1] - half)
