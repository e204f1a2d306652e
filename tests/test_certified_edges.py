"""Certified edges for every planner, declared capabilities, and planners that leave their
scenario alone.

The two queries below are published rows (``geometric-obstacles-v1`` test split, the seed the
suite gave them) whose paths the judge rejected because a segment cuts a box between the
states the planner checked; with certified edges the same (query, seed) passes.
"""
from __future__ import annotations

import numpy as np
import pytest

from cmpbench import make_planner, make_scenario
from cmpbench.registry import scenarios
from cmpbench.scenario import Scenario
from cmpbench.scenarios.sphere import SphereScenario
from cmpbench.types import Budget, CmpbenchError
from cmpbench.validator import validate
from cmpbench.planners.ompl_constrained import SPACES

OMPL_CORNER_CUT = ("test-8", 1817980970)       # discrete: "segment 47 of 156 passes through an obstacle"
COMPNETX_CORNER_CUT = ("test-13", 966079709)   # sampled: "segment 6 of 136 passes through an obstacle"


@pytest.fixture(scope="module")
def obstacles():
    return make_scenario("geometric-obstacles-v1")


def _query(scenario, query_id, seed):
    return next(q for q in scenario.queries("test") if q.id == query_id).with_seed(seed)


def _plan(planner_id, scenario, query, **params):
    planner = make_planner(planner_id, **params)
    planner.setup(make_scenario(scenario.id), seed=0)
    result = planner.solve(query, Budget(time_s=10))
    return result, validate(scenario, query, result.waypoints, result.claimed_solved)


def test_certified_ompl_paths_pass_where_discrete_ones_cut_a_corner(obstacles):
    query = _query(obstacles, *OMPL_CORNER_CUT)
    _, discrete = _plan("ompl-rrtconnect", obstacles, query, space="projected")
    assert discrete.status == "invalid_path" and "obstacle" in discrete.reason
    assert discrete.sampled_status == "success"   # the cut lies between two checked states
    result, certified = _plan("ompl-rrtconnect", obstacles, query, space="projected", motion_validator="certified")
    assert certified.status == "success", certified.reason
    segment = result.extras["segments"][0]
    assert segment["motions_certified"] > 0 and segment["motions_refuted"] > 0   # it refused what discrete took


@pytest.mark.parametrize("planner_id, space, query_id", [*(("ompl-rrtconnect", space, "test-0") for space in SPACES),
                                                         ("ompl-prm", "projected", "test-1")])   # PRM walks edges either way
def test_every_space_returns_exactly_the_segments_it_certified(planner_id, space, query_id):
    sphere = make_scenario("sphere-v1")
    query = next(q for q in sphere.queries("test") if q.id == query_id).with_seed(2)
    result, verdict = _plan(planner_id, sphere, query, space=space, motion_validator="certified")
    assert verdict.status == "success", verdict.reason
    wp = result.waypoints
    assert not any(sphere.certify_segments(wp[:-1], wp[1:]))


def test_compnetx_edges_are_certified_by_default(obstacles):
    query = _query(obstacles, *COMPNETX_CORNER_CUT)
    _, sampled = _plan("compnetx", obstacles, query, edge_check="sampled")
    assert sampled.status == "invalid_path" and "obstacle" in sampled.reason
    result, certified = _plan("compnetx", obstacles, query)
    assert certified.status == "success", certified.reason
    wp = result.waypoints
    assert not any(obstacles.certify_segments(wp[:-1], wp[1:]))


@pytest.mark.parametrize("planner_id, params", [("ompl-rrtconnect", {"motion_validator": "edges"}),
                                                ("compnetx", {"edge_check": "sometimes"})])
def test_an_unknown_edge_check_is_a_clear_error(planner_id, params):
    with pytest.raises(CmpbenchError, match="one of"):
        make_planner(planner_id, **params)


class _CountingSphere(SphereScenario):
    """A sphere that counts its segment checks (on the class: the instance stays untouched)."""

    certified: list[int] = []

    def certify_segments(self, a, b):
        type(self).certified.append(len(np.atleast_2d(a)))
        return super().certify_segments(a, b)


@pytest.mark.parametrize("planner_id, params", [("cbirrt", {}), ("ompl-rrtconnect", {"motion_validator": "certified"}),
                                                ("ompl-rrtconnect", {"space": "atlas"})])
def test_a_planner_does_not_touch_its_scenario(planner_id, params):
    scenario = _CountingSphere()
    before = {k: id(v) for k, v in vars(scenario).items()}
    planner = make_planner(planner_id, **params)
    _CountingSphere.certified.clear()
    planner.setup(scenario, seed=0)
    assert _CountingSphere.certified == []   # setup proves nothing on the scenario's behalf
    result = planner.solve(scenario.queries("test")[0].with_seed(0), Budget(time_s=10))
    assert result.claimed_solved
    assert {k: id(v) for k, v in vars(scenario).items()} == before


def _overrides(cls, name):
    return getattr(cls, name) is not getattr(Scenario, name)


@pytest.mark.parametrize("scenario_id", scenarios.ids())
def test_capabilities_are_declared(scenario_id):
    """Planners test tags, so a scenario with a feature must declare it."""
    cls = scenarios.resolve(scenario_id)
    tags = cls.capabilities
    has_obstacles = _overrides(cls, "collision_free") or _overrides(cls, "clearance")
    assert has_obstacles == ("obstacles" in tags), f"{scenario_id}: declare 'obstacles' iff it has obstacles"
    assert _overrides(cls, "project") == ("own_projection" in tags), \
        f"{scenario_id}: declare 'own_projection' iff it overrides project"
    if "mesh_surface" in tags:
        scenario = cls()
        assert scenario.vertices.shape[1] == 3 and scenario.faces.shape[1] == 3
