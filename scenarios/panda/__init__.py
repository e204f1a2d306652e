"""The Franka Panda scenario ``panda-tray-v1``; see README.md."""
from cmpbench.scenarios.panda.tray import TrayScenario

__all__ = ["TrayScenario"]
