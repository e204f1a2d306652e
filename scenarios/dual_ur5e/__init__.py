"""The two-arm closed-chain scenario ``dual-ur5e-box-v1``; see README.md."""
from cmpbench.scenarios.dual_ur5e.box import DualBoxScenario

__all__ = ["DualBoxScenario"]
