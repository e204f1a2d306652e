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


class ChordPlanner(Planner):
    """Claims the straight chord start → goal: through the sphere, off the manifold."""
    id = "test-chord"

    def solve(self, query, budget):
        t = np.linspace(0.0, 1.0, 30)[:, None]
        return PlanResult(query.start + t * (query.goal - query.start), True)


class NaNPlanner(Planner):
    """Claims the arc with one waypoint NaN."""
    id = "test-nan"

    def solve(self, query, budget):
        path = _arc(query)
        path[len(path) // 2] = np.nan
        return PlanResult(path, True)


class ArrayPlanner(Planner):
    """Returns the arc as a bare array instead of a PlanResult."""
    id = "test-array"

    def solve(self, query, budget):
        return _arc(query)


class GivesUpPlanner(Planner):
    """Never finds a path, and says why in its own words."""
    id = "test-gives-up"

    def solve(self, query, budget):
        return PlanResult.failure("budget exhausted", iterations=7)


class ThroughObstaclesPlanner(Planner):
    """The projected chord, never looking at obstacles: claims paths that cross them."""
    id = "test-through-obstacles"

    def solve(self, query, budget):
        t = np.linspace(0.0, 1.0, 400)[:, None]
        path = np.array([self.scenario.project(q)[0] for q in query.start + t * (query.goal - query.start)])
        path[0], path[-1] = query.start, query.goal
        return PlanResult(path, True)


class Unseeded(SleepPlanner):
    """Returns the arc less one waypoint, picked by a count it keeps across calls instead of by
    the query's seed: the bug of a generator seeded once in setup()."""
    id = "test-unseeded"
    calls = 0

    def __init__(self, on=(), sleep_s=0.0):
        super().__init__(on, sleep_s)

    def solve(self, query, budget):
        res = super().solve(query, budget)
        type(self).calls += 1
        return type(res)(np.delete(res.waypoints, 1 + self.calls % 5, axis=0), True)


class BrokenParams(SleepPlanner):
    """Does not store its parameter unchanged."""
    id = "test-broken-params"

    def __init__(self, on=("none",), sleep_s=0.0):
        self.on = list(on) + ["x"]
        self.sleep_s = sleep_s


class MovesGoalPlanner(Planner):
    """Moves the query's goal onto the end of a short arc, then claims the arc: the judge must
    still compare the path with the query's own goal."""
    id = "test-moves-goal"

    def solve(self, query, budget):
        path = _arc(query)[:3]
        query.goal[:] = path[-1]
        return PlanResult(path, True)


#: Every planner of this module under its id, for a test to register.
TEST_PLANNERS = {cls.id: f"bench_test_planners:{cls.__name__}" for cls in
                 (SleepPlanner, AbortPlanner, RaisePlanner, SlowPlanner, CheckpointPlanner, ChordPlanner, NaNPlanner,
                  ArrayPlanner, GivesUpPlanner, ThroughObstaclesPlanner, Unseeded, BrokenParams, MovesGoalPlanner)}


def register_all() -> None:
    """Register every planner of this module (those already registered are left as they are)."""
    from cmpbench.registry import planners

    for pid, target in TEST_PLANNERS.items():
        if pid not in planners.ids():
            planners.register(pid, target)
