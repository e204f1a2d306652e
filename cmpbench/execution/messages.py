"""What a shard's worker process and its parent say to each other over their pipe.

Typed records instead of tuples told apart by strings, so that each side matches on a class
and a new message cannot be confused with an old one.
"""
from __future__ import annotations

import dataclasses
import enum
from typing import Any, Literal

import numpy as np


@dataclasses.dataclass(frozen=True)
class Task:
    """Parent → worker: plan this query with this seed."""
    query_id: str
    seed: int


@dataclasses.dataclass(frozen=True)
class Ready:
    """Worker → parent: setup finished. ``trained_on`` are the query ids a learned planner saw
    in training; ``checkpoints`` the files it loaded, with their sha256."""
    setup_s: float
    trained_on: tuple[str, ...]
    checkpoints: dict[str, str]


#: ``unsupported``: the planner declares it does not apply (``skipped`` rows);
#: ``bad_input``: setup refused its input with a :class:`CmpbenchError` (a missing or corrupt
#: checkpoint, a scenario it cannot handle: ``setup_error`` rows, fixable by the user);
#: ``error``: any other exception (``crash`` rows: a bug).
SetupFailureKind = Literal["unsupported", "bad_input", "error"]
SETUP_FAILURE_STATUS: dict[str, str] = {"unsupported": "skipped", "bad_input": "setup_error", "error": "crash"}


@dataclasses.dataclass(frozen=True)
class SetupFailed:
    """Worker → parent: setup did not finish; every query of the shard gets a row saying why."""
    kind: SetupFailureKind
    reason: str

    @property
    def status(self) -> str:
        return SETUP_FAILURE_STATUS[self.kind]


@dataclasses.dataclass(frozen=True)
class Solved:
    """Worker → parent, the moment ``solve`` returns (so the hard timeout covers planning
    only, never validation). ``time_s`` is None when the query was refused before planning."""
    time_s: float | None


@dataclasses.dataclass(frozen=True)
class RowReady:
    """Worker → parent: the validated row fields of the query and its waypoints exactly as
    judged (snapped to the scenario's grid), which the parent stores."""
    fields: dict[str, Any]
    waypoints: np.ndarray | None


class Silence(enum.Enum):
    """What the parent got instead of a message."""
    TIMEOUT = "timeout"     # the worker is alive but said nothing in time
    DIED = "died"           # the worker's process ended
    STOPPED = "stopped"     # the run is being interrupted (Ctrl-C)
