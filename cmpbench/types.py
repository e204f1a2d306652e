"""Plain data passed between the harness, scenarios and planners.

These are deliberately small frozen records: a planner receives a :class:`Query` and a
:class:`Budget` and hands back a :class:`PlanResult`; everything that decides *success* lives
in :mod:`cmpbench.validator`, never in a planner.
"""
from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

#: Every status a row can have, the single list reports and exports read. ``setup_error``: the
#: planner's setup refused its input (a missing or corrupt checkpoint, a scenario it cannot
#: handle); the reason says how to fix it, and a resumed run plans those keys again.
STATUSES = ("success", "invalid_path", "no_solution", "timeout", "crash", "setup_error", "invalid_query", "skipped")


@dataclasses.dataclass(frozen=True)
class Query:
    """One frozen start/goal pair of a scenario.

    ``seed`` is set by the runner for each (query, repetition) so that a planner's randomness
    does not depend on which queries ran before it in the same process (a resumed or restarted
    shard reproduces the same rows).
    """

    id: str
    start: np.ndarray
    goal: np.ndarray
    split: str = "test"
    seed: int = 0
    meta: dict[str, Any] = dataclasses.field(default_factory=dict)

    def with_seed(self, seed: int) -> "Query":
        return dataclasses.replace(self, seed=int(seed))


@dataclasses.dataclass(frozen=True)
class Budget:
    """What a planner may spend on one query. The runner kills the worker past ``time_s``
    plus a grace period; a planner should stop by itself before ``time_s``."""

    time_s: float
    max_iterations: int | None = None


@dataclasses.dataclass
class PlanResult:
    """What a planner returns: its waypoints ``[T, m]`` (or ``None``), whether it *claims*
    to have solved the query, and free-form extras that end up in ``planner_extras``."""

    waypoints: np.ndarray | None
    claimed_solved: bool
    extras: dict[str, Any] = dataclasses.field(default_factory=dict)

    @classmethod
    def failure(cls, reason: str, **extras: Any) -> "PlanResult":
        return cls(waypoints=None, claimed_solved=False, extras={"reason": reason, **extras})


class CmpbenchError(Exception):
    """An error the user can fix; the CLI prints it on one line and exits with code 2."""
