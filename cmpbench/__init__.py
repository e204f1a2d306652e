"""cmpbench: a benchmark suite for constrained motion planning.

The public surface is small: the two interfaces (:class:`Scenario`, :class:`Planner`), the
records passed between them, the registry functions, and the validator that alone judges a path.
The registries themselves are :data:`cmpbench.registry.planners` and
:data:`cmpbench.registry.scenarios`: ``cmpbench.planners`` and ``cmpbench.scenarios`` are the
packages of built-in planners and scenarios.
"""
from cmpbench import _checkout

_checkout.install()   # first: the imports below may need cmpbench.planners / .scenarios

from cmpbench.planner import Planner
from cmpbench.registry import make_planner, make_scenario
from cmpbench.scenario import Scenario
from cmpbench.types import Budget, CmpbenchError, PlanResult, Query
from cmpbench.validator import Validation, validate

__all__ = ["Budget", "CmpbenchError", "PlanResult", "Planner", "Query", "Scenario", "Validation",
           "make_planner", "make_scenario", "validate"]
__version__ = "0.1.0"
