"""The planner interface (SPEC §3.2).

Like a scikit-learn estimator, ``__init__`` only stores parameters (so a suite file's
parameter grid maps one-to-one onto keyword arguments and ``get_params`` can record them);
``setup`` does the expensive, separately timed work; ``solve`` is what the tables time.
A planner never decides its own success: it returns waypoints and a claim, and
:func:`cmpbench.validator.validate` judges them.
"""
from __future__ import annotations

import abc
import inspect
from typing import Any, ClassVar

from cmpbench.scenario import Scenario
from cmpbench.types import Budget, PlanResult, Query


class Planner(abc.ABC):
    id: ClassVar[str]
    #: Scenario capabilities this planner needs; ``supports`` checks them by default.
    capabilities: ClassVar[frozenset[str]] = frozenset()
    #: True for planners trained on a scenario's data: the runner then refuses test queries
    #: that were in the training data (see ``training_query_ids``).
    learned: ClassVar[bool] = False

    def __init__(self, **params: Any) -> None:
        if params:
            raise TypeError(f"{type(self).__name__} takes no parameters, got {sorted(params)}")

    def get_params(self) -> dict[str, Any]:
        """The constructor's parameters as stored on ``self`` (recorded in every result row)."""
        names = [p for p in inspect.signature(type(self).__init__).parameters if p not in ("self", "params")]
        return {name: getattr(self, name) for name in names if hasattr(self, name)}

    def supports(self, scenario: Scenario) -> tuple[bool, str | None]:
        missing = self.capabilities - scenario.capabilities
        if missing:
            return False, f"{self.id} needs scenario capabilities {sorted(missing)}, which {scenario.id} lacks"
        return True, None

    def setup(self, scenario: Scenario, *, seed: int, device: str = "cpu") -> None:
        """Load or train a model, build a solver. Timed separately from ``solve``."""
        self.scenario = scenario
        self.seed = seed
        self.device = device

    @abc.abstractmethod
    def solve(self, query: Query, budget: Budget) -> PlanResult:
        """Plan one query within the budget. Seed any randomness from ``query.seed``."""

    def training_query_ids(self) -> set[str]:
        """Ids of the scenario's queries this planner saw in training (learned planners)."""
        return set()
