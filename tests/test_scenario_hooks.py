"""Harness hooks a new scenario family relies on: the kit certifies a known-free and refuses a
known-blocked segment (a segment check that refuses or accepts everything fails it); the learned
planners derive their scales from what an unknown scenario declares."""
import numpy as np
import pytest

from cmpbench.scenarios.sphere import SphereScenario
from cmpbench.testing import ConformanceError, check_scenario


class RefusesAll(SphereScenario):
    def certify_segments(self, a, b):
        return ["refused"] * len(np.atleast_2d(a))


class AcceptsAll(SphereScenario):
    def certify_segments(self, a, b):
        return [""] * len(np.atleast_2d(a))


@pytest.mark.parametrize("cls, message", [(RefusesAll, "must certify free segments"),
                                          (AcceptsAll, "must bound d_M between its samples")])
def test_the_kit_catches_a_segment_check_that_refuses_or_accepts_everything(cls, message):
    with pytest.raises(ConformanceError, match=message):
        check_scenario(cls())


class UndeclaredObstacles(SphereScenario):
    """Obstacles without the tag: planners reading the tags would skip its collision test."""
    capabilities = SphereScenario.capabilities - {"obstacles"}


def test_the_kit_catches_obstacles_that_are_not_declared():
    with pytest.raises(ConformanceError, match="add 'obstacles' to `capabilities`"):
        check_scenario(UndeclaredObstacles())


def test_the_kit_passes_the_real_segment_check():
    check_scenario(SphereScenario())


def test_learned_planner_scales_come_from_the_table_or_from_the_scenario():
    from cmpbench.planners.cntfields.config import SCENARIO_CONFIGS, config_for

    known = config_for("sphere-v1", "cntfields")
    assert all(getattr(known, k) == v for k, v in SCENARIO_CONFIGS["sphere-v1"].items())   # unchanged

    class Unknown(SphereScenario):
        id = "unknown-sphere-v1"

        def __init__(self):
            super().__init__()
            self.tolerance, self.resolution, self.goal_radius = 0.04, 0.02, 0.1

    cfg = config_for(Unknown(), "cntfields")
    assert (cfg.epsilon, cfg.delta_sample, cfg.alpha, cfg.goal_radius) == pytest.approx((0.1, 0.2, 0.02, 0.05))
