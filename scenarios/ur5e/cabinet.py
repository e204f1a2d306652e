"""The cabinet in front of the arm, built from boxes, and its hinged door.

Dimensions follow a standard kitchen wall cabinet (60 cm wide, 32 cm deep, 76 cm tall,
18 mm chipboard, two shelves) of the kind the paper's real-world set-up uses, with thin 10 mm
dividers in the middle and top compartments that stop 12 cm short of the front edge: moving
the cup between the halves of a compartment means threading it past a divider's front edge.
All values are metres in the world frame (the robot's ``base_link``); the cabinet opening
faces the robot (−x).

A box is ``(name, centre[3], half_extents[3])`` and axis aligned; the door panel is the only
rotated box, a moving obstacle (:meth:`Door.obstacle`).
"""
from __future__ import annotations

import dataclasses
from functools import cached_property

import numpy as np

from cmpbench.scenarios.arm.arc import PoseOnArc
from cmpbench.scenarios.arm.obstacles import HingedPanel

BOARD = 0.018           # chipboard thickness
DIVIDER = 0.010         # thin divider thickness
WIDTH, DEPTH, HEIGHT = 0.60, 0.32, 0.76
SHELF_TOPS = (BOARD, 0.27, 0.52)          # top faces of bottom board and the two shelves (above the cabinet floor)
DIVIDER_GAP = 0.12                         # open strip between a divider's front edge and the cabinet front
DIVIDERS = ((1, 0.05), (2, -0.05))         # (compartment index, y of the divider relative to the cabinet centre)
TABLE_TOP = -0.005                         # the table the robot and cabinet stand on (robot base plate 5 mm above)


@dataclasses.dataclass(frozen=True)
class Cabinet:
    """A cabinet whose front plane is at ``x = front`` and whose centre line is ``y = centre_y``."""

    front: float
    centre_y: float = 0.0
    floor: float = 0.0

    @property
    def back(self) -> float:
        return self.front + DEPTH

    def compartment(self, i: int) -> tuple[float, float]:
        """``(z_bottom, z_top)`` of the free space of compartment ``i`` (0 = bottom)."""
        tops = [self.floor + s for s in SHELF_TOPS]
        upper = self.floor + HEIGHT - BOARD if i == len(tops) - 1 else tops[i + 1] - BOARD
        return tops[i], upper

    def boxes(self) -> list[tuple[str, np.ndarray, np.ndarray]]:
        f, b, cy, z0 = self.front, self.back, self.centre_y, self.floor
        mid_x, half_d, half_w = (f + b) / 2, DEPTH / 2, WIDTH / 2
        out = [
            ("side_left", (mid_x, cy + half_w - BOARD / 2, z0 + HEIGHT / 2), (half_d, BOARD / 2, HEIGHT / 2)),
            ("side_right", (mid_x, cy - half_w + BOARD / 2, z0 + HEIGHT / 2), (half_d, BOARD / 2, HEIGHT / 2)),
            ("back", (b - BOARD / 2, cy, z0 + HEIGHT / 2), (BOARD / 2, half_w, HEIGHT / 2)),
            ("top", (mid_x, cy, z0 + HEIGHT - BOARD / 2), (half_d, half_w, BOARD / 2)),
        ]
        for i, top in enumerate(SHELF_TOPS):
            out.append((f"shelf_{i}", (mid_x, cy, z0 + top - BOARD / 2), (half_d, half_w, BOARD / 2)))
        for comp, y in DIVIDERS:
            lo, hi = self.compartment(comp)
            x0 = f + DIVIDER_GAP
            out.append((f"divider_{comp}", ((x0 + b) / 2, cy + y, (lo + hi) / 2), ((b - x0) / 2, DIVIDER / 2, (hi - lo) / 2)))
        return [(n, np.asarray(c, float), np.asarray(h, float)) for n, c, h in out]


def table_box(x_range=(-0.6, 1.2), y_range=(-1.0, 1.0), thickness=0.05) -> tuple[str, np.ndarray, np.ndarray]:
    c = ((x_range[0] + x_range[1]) / 2, (y_range[0] + y_range[1]) / 2, TABLE_TOP - thickness / 2)
    h = ((x_range[1] - x_range[0]) / 2, (y_range[1] - y_range[0]) / 2, thickness / 2)
    return "table", np.asarray(c, float), np.asarray(h, float)


@dataclasses.dataclass(frozen=True)
class Door:
    """A door covering the cabinet front, hinged on its right edge (−y, seen from the robot),
    opening outwards (towards −x) by ``θ`` about the vertical hinge axis (+z, so ``θ > 0``
    swings the free edge towards the robot).

    The handle is a vertical bar 35 mm proud of the panel's outer face and 50 mm from the free
    edge, at ``handle_z``. The *handle frame* is where the tool centre point must be when the
    gripper holds the bar: origin on the bar axis, z into the panel (the approach direction),
    x down along the bar, y = z × x.
    """

    cabinet: Cabinet
    handle_z: float
    theta_max: float = np.pi / 2
    thickness: float = BOARD
    handle_standoff: float = 0.035
    handle_inset: float = 0.05
    bar_radius: float = 0.012
    bar_half_length: float = 0.08

    @cached_property
    def hinge(self) -> np.ndarray:
        """Hinge axis position (x, y) at the outer face's right edge."""
        return np.array([self.cabinet.front - self.thickness, self.cabinet.centre_y - WIDTH / 2])

    @cached_property
    def handle_offset(self) -> np.ndarray:
        """Handle origin relative to the hinge at θ = 0 (x, y)."""
        return np.array([-self.handle_standoff - self.bar_radius, WIDTH - self.handle_inset])

    @cached_property
    def phi0(self) -> float:
        """Polar angle of the handle about the hinge at θ = 0."""
        return float(np.arctan2(self.handle_offset[1], self.handle_offset[0]))

    #: handle-frame orientation at θ = 0 (columns: x down, y = z × x, z into the panel = +x).
    R0 = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])

    def arc(self, tip: str, lever: float) -> PoseOnArc:
        """The task constraint of holding the handle: ``tip`` at the handle frame at some θ."""
        return PoseOnArc(tip, self.hinge, self.handle_offset, self.handle_z, self.R0, self.theta_max, lever)

    def obstacle(self) -> HingedPanel:
        """The panel as a moving obstacle (its angle follows the hand that holds the handle), with
        the handle bar drawn but not collided: the gripper holds it."""
        import pybullet as p

        bar = (p.GEOM_CYLINDER, {"radius": self.bar_radius, "length": 2 * self.bar_half_length,
                                 "rgbaColor": [0.85, 0.85, 0.9, 1]}, self.handle_offset, self.handle_z)
        return HingedPanel("door", self.hinge, self.phi0, self.theta_max, (self.thickness / 2, WIDTH / 2),
                           self.cabinet.floor + HEIGHT / 2, (self.thickness / 2, WIDTH / 2, HEIGHT / 2), visuals=(bar,))
