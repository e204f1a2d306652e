"""Planners that misbehave on purpose, for the runner's tests (timeouts, crashes, kills)."""
import os
import time

import numpy as np

from cmpbench.planner import Planner
from cmpbench.types import PlanResult
from cmpbench.planners.great_circle import slerp


def _arc(query):
    a, b = query.start / np.linalg.norm(query.start), query.goal / np.linalg.norm(query.goal)
    return slerp(a, b, 0.02)


class SleepPlanner(Planner):
    """Sleeps ``sleep_s`` on the queries in ``on`` (ignoring its budget), else returns the arc."""
    id = "test-sleep"

    def __init__(self, on=("test-1",), sleep_s=60.0):
        self.on, self.sleep_s = on, sleep_s

    def solve(self, query, budget):
        if query.id in self.on:
            time.sleep(self.sleep_s)
        return PlanResult(_arc(query), True)


class AbortPlanner(Planner):
    """Kills its own process (SIGABRT, like a failed assertion in native code) on ``on``."""
    id = "test-abort"

    def __init__(self, on=("test-1",)):
        self.on = on

    def solve(self, query, budget):
        if query.id in self.on:
            os.abort()
        return PlanResult(_arc(query), True)


class RaisePlanner(Planner):
    """Raises in setup: every query of the shard becomes a crash row."""
    id = "test-raise"

    def setup(self, scenario, *, seed, device="cpu"):
        raise RuntimeError("model file is corrupt")

    def solve(self, query, budget):
        raise AssertionError("never called")


class SlowPlanner(Planner):
    """Takes ``delay_s`` per query, so a test can kill a batch in the middle."""
    id = "test-slow"

    def __init__(self, delay_s=0.3):
        self.delay_s = delay_s

    def solve(self, query, budget):
        time.sleep(self.delay_s)
        return PlanResult(_arc(query), True, extras={"max_iterations": budget.max_iterations})


class CheckpointPlanner(Planner):
    """Loads ``checkpoint`` in setup the way learned planners do (``read_checkpoint``)."""
    id = "test-checkpoint"

    def __init__(self, checkpoint="missing.pt"):
        self.checkpoint = checkpoint

    def setup(self, scenario, *, seed, device="cpu"):
        from cmpbench.planner import read_checkpoint

        super().setup(scenario, seed=seed, device=device)
        read_checkpoint(self.checkpoint, retrain="`cmpbench train test-checkpoint`")

    def solve(self, query, budget):
        return PlanResult(_arc(query), True)
