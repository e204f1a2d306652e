"""cmpbench: a benchmark suite for constrained motion planning.

The public surface is small: the two interfaces (:class:`Scenario`, :class:`Planner`), the
records passed between them, the registries, and the validator that alone judges a path.
"""
from cmpbench.planner import Planner
from cmpbench.registry import make_planner, make_scenario, planners, scenarios
from cmpbench.scenario import Scenario
from cmpbench.types import Budget, CmpbenchError, PlanResult, Query
from cmpbench.validator import Validation, validate

__all__ = ["Budget", "CmpbenchError", "PlanResult", "Planner", "Query", "Scenario", "Validation",
           "make_planner", "make_scenario", "planners", "scenarios", "validate"]
__version__ = "0.1.0"
