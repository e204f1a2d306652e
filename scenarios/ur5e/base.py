"""What ``cup-v1`` and ``door-v1`` share: the UR5e (:mod:`.robot`) in front of the cabinet
(:mod:`.cabinet`) on its table, with the UR5e's fitted sphere model (:mod:`.spheres`); the rest
is the arm package's (:class:`cmpbench.scenarios.arm.scenario.ArmScenario`)."""
from __future__ import annotations

import numpy as np

from cmpbench.scenarios.arm.scenario import ArmScenario
from cmpbench.scenarios.arm.urdf import Tool
from cmpbench.scenarios.ur5e import robot, spheres
from cmpbench.scenarios.ur5e.cabinet import Cabinet, table_box


class CabinetScenario(ArmScenario):
    """A UR5e scenario at the cabinet; subclasses set the tool, the cabinet, the task
    constraint, the joint limits and any moving obstacle."""

    tool: Tool
    cabinet: Cabinet

    def __init__(self, task, bounds: np.ndarray, moving=()) -> None:
        super().__init__(robot.arm(self.tool), task, bounds, self.cabinet.boxes() + [table_box()], moving=moving,
                         spheres=spheres.load(), clearance_spheres=robot.clearance_spheres(self.tool))

    @property
    def camera_target(self):
        """From behind the robot's left shoulder into the cabinet."""
        return (self.cabinet.front * 0.7, self.cabinet.centre_y * 0.6, 0.3)
