"""Every registered scenario and planner passes the conformance kit."""
import numpy as np
import pytest

from cmpbench.queries import regenerated_bytes
from cmpbench.registry import make_planner, make_scenario, planners, scenarios
from cmpbench.scenario import file_sha256
from cmpbench.testing import ConformanceError, check_planner, check_scenario

# Where each planner is checked: the cheapest scenario it supports.
CHECK_ON = {"heat-method": "bunny-v1", "cntfields": "sphere-v1", "cntfields-proj": "sphere-v1",
            "pntfields": "sphere-v1", "compnetx": "sphere-v1"}
BUILTIN_SCENARIOS = [s for s in scenarios.ids()]
BUILTIN_PLANNERS = [p for p in planners.ids() if not p.startswith("test-")]


@pytest.mark.parametrize("scenario_id", BUILTIN_SCENARIOS)
def test_scenario_conformance(scenario_id):
    check_scenario(scenario_id)


@pytest.mark.parametrize("scenario_id", BUILTIN_SCENARIOS)
def test_query_file_is_pinned_and_regenerates_exactly_from_its_seed(scenario_id):
    sc = make_scenario(scenario_id)
    assert file_sha256(sc.query_file) == type(sc).query_sha256
    assert regenerated_bytes(sc) == sc.query_file.read_bytes()


# OMPL's PRM grows its roadmap in a second thread while the first searches it, so the same seed
# need not give the same path: the kit's determinism check does not apply to it.
NOT_DETERMINISTIC = {"ompl-prm"}


@pytest.mark.parametrize("planner_id", BUILTIN_PLANNERS)
def test_planner_conformance(planner_id):
    check_planner(planner_id, CHECK_ON.get(planner_id, "sphere-v1"), budget_s=5.0,
                  deterministic=planner_id not in NOT_DETERMINISTIC)


def test_the_kit_reports_every_broken_part_with_a_fix():
    from bench_test_planners import BrokenParams

    with pytest.raises(ConformanceError, match=r"__init__ must store each parameter unchanged"):
        check_planner(BrokenParams(), "sphere-v1")


def test_the_kit_refuses_an_is_valid_that_forgets_the_bounds():
    from cmpbench.scenarios.sphere import SphereScenario

    class ForgetsBounds(SphereScenario):
        def is_valid(self, q):
            return self.collision_free(np.atleast_2d(q))

    with pytest.raises(ConformanceError, match=r"overridden is_valid must equal in_bounds and collision_free"):
        check_scenario(ForgetsBounds())


def test_the_kit_catches_a_planner_that_ignores_the_query_seed():
    from bench_test_planners import Unseeded

    with pytest.raises(ConformanceError, match=r"the same query.seed must give the same path"):
        check_planner(Unseeded(), "sphere-v1")


def test_the_kit_refuses_a_planner_class_the_worker_cannot_import():
    from bench_test_planners import SleepPlanner
    from cmpbench.types import CmpbenchError

    class Local(SleepPlanner):
        id = "local"

    with pytest.raises(CmpbenchError, match="define it at the top level of a module"):
        check_planner(Local(), "sphere-v1")


def test_make_planner_rejects_unknown_parameters_clearly():
    from cmpbench.types import CmpbenchError

    with pytest.raises(CmpbenchError, match="bad parameters for planner 'great-circle'"):
        make_planner("great-circle", stepsize=0.1)
