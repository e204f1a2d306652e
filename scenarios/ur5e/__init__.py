"""The UR5e manipulator scenarios ``cup-v1`` and ``door-v1``; see README.md."""
from cmpbench.scenarios.ur5e.cup import CupScenario
from cmpbench.scenarios.ur5e.door import DoorScenario

__all__ = ["CupScenario", "DoorScenario"]
