"""OMPL constrained planners: judged by the validator on sphere-v1 and geometric-v1."""
from __future__ import annotations

import importlib.util
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from cmpbench.registry import make_planner, make_scenario
from cmpbench.testing import check_planner
from cmpbench.types import Budget, CmpbenchError
from cmpbench.validator import validate
from cmpbench.planners.ompl_constrained import SPACES, OMPLPRM, OMPLRRTConnect

REPO = Path(__file__).resolve().parent.parent
from cmpbench.scenarios.sphere import BAND_HALF_HEIGHT, SphereScenario

torch.set_num_threads(1)


def _solve_all(planner, scenario, budget_s=10.0):
    planner.setup(scenario, seed=0)
    failed = []
    for i, query in enumerate(scenario.queries("test")):
        query = query.with_seed(i)
        result = planner.solve(query, Budget(budget_s))
        v = validate(scenario, query, result.waypoints, result.claimed_solved)
        if v.status != "success":
            failed.append((query.id, v.status, v.reason))
    return failed


def test_projected_rrtconnect_solves_every_sphere_query():
    assert _solve_all(make_planner("ompl-rrtconnect", space="projected"), make_scenario("sphere-v1")) == []


def test_projected_rrtconnect_solves_every_geometric_query():
    try:
        scenario = make_scenario("geometric-v1")
        scenario.queries("test")
    except (ImportError, CmpbenchError) as err:  # not landed yet: module or query file missing
        pytest.skip(f"geometric-v1 not available: {err}")
    assert _solve_all(make_planner("ompl-rrtconnect", space="projected"), scenario) == []


@pytest.mark.parametrize("space", SPACES)
def test_every_space_solves_pole_to_pole_on_the_manifold(space):
    sc = make_scenario("sphere-v1")
    planner = make_planner("ompl-rrtconnect", space=space)
    planner.setup(sc, seed=0)
    query = sc.queries("test")[0].with_seed(3)
    result = planner.solve(query, Budget(10.0))
    v = validate(sc, query, result.waypoints, result.claimed_solved)
    assert v.status == "success", v.reason
    assert v.length >= np.pi - 1e-6           # no path on the sphere is shorter than the geodesic
    step = np.linalg.norm(np.diff(result.waypoints, axis=0), axis=1)
    assert step.max() <= 1.5 * sc.resolution  # interpolated to the validator's resolution


def test_closed_form_project_replaces_newton():
    sc = make_scenario("sphere-v1")
    planner = make_planner("ompl-rrtconnect")
    planner.setup(sc, seed=0)
    segment = planner.solve(sc.queries("test")[1], Budget(5.0)).extras["segments"][0]
    assert segment["project"] > 0 and segment["jacobian"] == 0


@pytest.mark.parametrize("space", ["projected", "atlas"])
def test_fixed_seed_gives_the_same_path(space):
    sc = make_scenario("sphere-v1")
    planner = make_planner("ompl-rrtconnect", space=space)
    planner.setup(sc, seed=0)
    query = sc.queries("test")[5]
    a = planner.solve(query.with_seed(11), Budget(5.0)).waypoints
    planner.solve(query.with_seed(12), Budget(5.0))  # a query in between must not change the next one
    b = planner.solve(query.with_seed(11), Budget(5.0)).waypoints
    c = planner.solve(query.with_seed(13), Budget(5.0)).waypoints
    assert np.array_equal(a, b)
    assert not (len(a) == len(c) and np.array_equal(a, c))


class ClosedBand(SphereScenario):
    """sphere-v1 with the gap closed: no path joins the hemispheres."""

    def collision_free(self, q):
        return np.abs(q[:, 2]) >= BAND_HALF_HEIGHT


@pytest.mark.parametrize("cls", [OMPLRRTConnect, OMPLPRM])
def test_stops_by_itself_within_the_budget(cls):
    sc = ClosedBand()
    planner = cls()
    planner.setup(sc, seed=0)
    query = sc.queries("test")[0]
    t0 = time.perf_counter()
    result = planner.solve(query, Budget(0.5))
    assert time.perf_counter() - t0 < 0.5
    assert not result.claimed_solved and result.waypoints is None


def test_unknown_space_is_a_clear_error():
    with pytest.raises(CmpbenchError, match="tangent-bundle"):
        OMPLRRTConnect(space="tangent_bundle")


@pytest.mark.parametrize("planner", [OMPLRRTConnect(), OMPLRRTConnect(space="atlas"),
                                     OMPLRRTConnect(space="tangent-bundle"), OMPLPRM()],
                         ids=["rrtconnect-projected", "rrtconnect-atlas", "rrtconnect-tb", "prm-projected"])
def test_conformance(planner):
    # PRM grows its roadmap in a second thread while it searches, so a seed need not fix its path.
    check_planner(planner, "sphere-v1", deterministic=not isinstance(planner, OMPLPRM))


@pytest.mark.parametrize("motion_validator, n", [("discrete", 60), ("certified", 40)])
def test_long_loops_do_not_leak(motion_validator, n):
    """Lighter version of benchmarks/ompl_memory.py: RSS after ``n`` queries is within 2 MiB of
    RSS after 20 (a space, planner and tree leaked per query would add far more; the certified
    validator and the space information hold each other until the problem is done)."""
    spec = importlib.util.spec_from_file_location("ompl_memory", REPO / "benchmarks" / "ompl_memory.py")
    ompl_memory = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ompl_memory)   # a script, not a package: load it from its file

    params = {"space": "projected", "motion_validator": motion_validator}
    trace = ompl_memory.rss_trace("sphere-v1", "ompl-rrtconnect", params, n, 5.0, every=20)
    assert trace[-1][1] - trace[0][1] < 2.0, trace


def test_conformance_on_sequenced_manifolds():
    check_planner(OMPLRRTConnect(), "geometric-v1")
