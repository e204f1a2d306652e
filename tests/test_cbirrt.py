"""``cbirrt``: ConstrainedExtend, the bidirectional search, lazy edge proofs and shortcutting."""
import time

import numpy as np
import pytest

from cmpbench import make_planner, make_scenario
from cmpbench.registry import scenarios
from cmpbench.testing import check_planner
from cmpbench.types import Budget, CmpbenchError, Query
from cmpbench.validator import validate
from cmpbench.planners._shortcut import ConstrainedExtender, shortcut
from cmpbench.planners.common import Tree, path_length, projector


def test_extension_walks_on_the_manifold_and_lands_exactly_on_an_on_manifold_target(sphere):
    ext = ConstrainedExtender(sphere, projector(sphere, 1e-6), 0.05)
    a, b = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])   # down to the band's gap
    states, reached = ext.extend(a, b, time.perf_counter() + 5)
    assert reached and states[-1] is b
    steps = np.linalg.norm(np.diff(np.array([a, *states]), axis=0), axis=1)
    assert steps.max() <= 0.05 * 1.01   # a projected step is a chord of about one step
    assert np.allclose(np.linalg.norm(states, axis=1), 1.0)


def test_extension_towards_an_off_manifold_sample_stops_where_it_gets_no_closer(sphere):
    ext = ConstrainedExtender(sphere, projector(sphere, 1e-6), 0.05)
    states, reached = ext.extend(np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.0]) + 1e-3, time.perf_counter() + 5)
    assert not reached and states == []   # every projected step is as far from the centre


def test_pruning_moves_a_subtree_out_of_reach():
    tree = Tree(np.zeros((1, 2)))
    tip = tree.add_chain([np.array([1.0, 0.0]), np.array([2.0, 0.0])], 0, proven=False)
    tree.add_chain([np.array([0.0, 1.0])], 0, proven=False)
    tree.prune(1)
    assert tree.nearest(np.array([2.0, 0.0])) in (0, 3) and not np.isfinite(tree.nodes[tip]).any()
    assert tree.branch(3) == [3, 0]


def test_shortcutting_shortens_a_detour_and_keeps_the_endpoints(sphere):
    ext = ConstrainedExtender(sphere, projector(sphere, 1e-6), 0.02)
    a, via, end = np.array([0.8, 0.0, 0.6]), np.array([0.0, 0.8, 0.6]), np.array([0.0, -0.8, 0.6])
    detour = [a]
    for target in (via, end):   # 175° of arc where the geodesic is 69°
        states, reached = ext.extend(detour[-1], target, time.perf_counter() + 5)
        assert reached
        detour += states
    detour = np.array(detour)
    short, taken = shortcut(detour, ext, np.random.default_rng(0), iterations=100, deadline=time.perf_counter() + 10)
    assert taken > 0 and path_length(short) < path_length(detour) - 1.0
    assert path_length(short) >= np.arccos(a @ end) - 1e-9          # never shorter than the geodesic
    assert np.array_equal(short[0], a) and np.array_equal(short[-1], end)


@pytest.mark.parametrize("lazy", [True, False])
def test_paths_pass_the_validator_and_shortcuts_are_no_longer(sphere, lazy):
    planner = make_planner("cbirrt", lazy=lazy, shortcut_iterations=20)
    planner.setup(sphere, seed=0)
    for q in sphere.queries("test")[: 2 if lazy else 1]:
        res = planner.solve(q.with_seed(1), Budget(10.0))
        verdict = validate(sphere, q, res.waypoints, res.claimed_solved)
        assert verdict.status == "success", verdict
        assert verdict.length <= res.extras["first_solution_length"] + 1e-9
        assert 0 < res.extras["first_solution_s"] <= 10.0


def test_the_same_seed_gives_the_same_path(sphere):
    q = sphere.queries("test")[0]
    paths = []
    for _ in range(2):
        planner = make_planner("cbirrt", shortcut_iterations=20)
        planner.setup(sphere, seed=0)
        paths.append(planner.solve(q.with_seed(7), Budget(10.0)).waypoints)
    assert np.array_equal(*paths)


def test_sequenced_manifolds_are_planned_stage_by_stage():
    sc = make_scenario("geometric-v1")
    planner = make_planner("cbirrt", shortcut_iterations=0)
    planner.setup(sc, seed=0)
    q = sc.queries("test")[0]
    res = planner.solve(q.with_seed(0), Budget(10.0))
    assert validate(sc, q, res.waypoints, res.claimed_solved).status == "success"
    assert set(np.asarray(sc.stage_index(res.waypoints)).tolist()) == {0, 1, 2}


def test_a_spent_budget_is_a_failure_not_an_overrun(sphere):
    planner = make_planner("cbirrt")
    planner.setup(sphere, seed=0)
    q = sphere.queries("test")[0]
    t0 = time.perf_counter()
    res = planner.solve(q, Budget(0.02))
    assert time.perf_counter() - t0 < 0.5
    assert not res.claimed_solved or validate(sphere, q, res.waypoints).status == "success"


def test_sequenced_manifolds_can_be_planned_on_the_union_at_once():
    sc = make_scenario("geometric-v1")
    planner = make_planner("cbirrt", sequence="union", shortcut_iterations=10)
    planner.setup(sc, seed=0)
    q = sc.queries("test")[0]
    res = planner.solve(q.with_seed(0), Budget(10.0))
    assert validate(sc, q, res.waypoints, res.claimed_solved).status == "success"


@pytest.mark.parametrize("bad", [{"step": 0.0}, {"goal_bias": 1.0}, {"shortcut_iterations": -1},
                                 {"sequence": "chain"}])
def test_bad_parameters_are_named(bad):
    with pytest.raises(CmpbenchError, match=next(iter(bad))):
        make_planner("cbirrt", **bad)


def _one_per_family(ids):
    """Every scenario, but one member of each dial family (chain lengths and extras, maze sizes):
    the dials change a problem's size, not the code a planner runs through, and each id of a
    family is checked on its own in its scenario tests."""
    keep = {"chain": "chain-l5-w2-e1-v1", "torus-maze": "torus-maze-n4-v1"}
    return [sid for sid in ids if not any(sid.startswith(f"{family}-") and sid != rep for family, rep in keep.items())]


@pytest.mark.parametrize("scenario_id", _one_per_family(scenarios.ids()))
def test_conformance_on_every_scenario(scenario_id, one_torch_thread):
    check_planner(make_planner("cbirrt", shortcut_iterations=0), scenario_id, budget_s=5.0)


@pytest.mark.parametrize("planner_id, params", [("ompl-rrtconnect", {"shortcut": 40}),
                                                ("compnetx", {"shortcut_iterations": 40})])
def test_other_sampling_planners_shortcut_along_the_manifold_on_request(planner_id, params, one_torch_thread):
    sc = make_scenario("geometric-obstacles-v1")
    q = sc.queries("test")[0]
    lengths = {}
    for p in ({}, params):
        planner = make_planner(planner_id, **p)
        planner.setup(sc, seed=0)
        res = planner.solve(q.with_seed(3), Budget(10.0))
        verdict = validate(sc, q, res.waypoints, res.claimed_solved)
        assert verdict.status == "success", verdict
        lengths[bool(p)] = verdict.length
        if p:
            assert res.extras["shortcuts"] > 0
    assert lengths[True] < lengths[False]


def test_meeting_point_lies_on_both_stages_where_they_meet():
    from cmpbench.planners._shortcut import meeting_point

    sc = make_scenario("geometric-v1")
    upper, cylinder = sc.stages[0], sc.stages[1]
    c, ok = meeting_point(np.array([2.7, 0.4, 3.1]), projector(upper, 1e-9), projector(cylinder, 1e-9), tol=1e-10)
    assert ok
    assert upper.distance(c[None])[0] < 1e-8 and cylinder.distance(c[None])[0] < 1e-8
    assert np.hypot(c[0], c[1]) == pytest.approx(2.0) and c[2] == pytest.approx(2.4)
