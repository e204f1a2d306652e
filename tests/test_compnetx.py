"""Tests of the CoMPNetX baseline: expert data, training, the planner and its conformance.

The planner tests train a small model inside the test (seconds) on sphere-v1 from exact
great-circle expert paths, so they check the planning loop independently of any committed
checkpoint; the expert-data tests use the real expert (OMPL projected RRT-Connect).
"""
from __future__ import annotations

import json
import time

import numpy as np
import pytest
import torch

from cmpbench import Budget, CmpbenchError, Query, make_scenario, validate
from cmpbench.testing import check_planner
from cmpbench.planners.compnetx import CoMPNetXPlanner
from cmpbench.planners.compnetx import training
from cmpbench.planners.compnetx.data import ExpertData, generate_expert_paths, resample, training_queries


@pytest.fixture(scope="module")
def sphere():
    return make_scenario("sphere-v1")


def _arc(a, b, n=40):
    w = np.arccos(np.clip(a @ b, -1.0, 1.0))
    t = np.linspace(0.0, 1.0, n)[:, None]
    return (np.sin((1 - t) * w) * a + np.sin(t * w) * b) / np.sin(w)


def great_circle_paths(scenario, n, seed=0):
    """Exact expert paths on sphere-v1: the great-circle arc within a hemisphere, through the
    band's gap at +x across it; kept only where the validator accepts them."""
    rng = np.random.default_rng(seed)
    gap = np.array([1.0, 0.0, 0.0])
    paths = []
    while len(paths) < n:
        s, g = scenario.sample_on_manifold(2, rng)
        path = _arc(s, g) if s[2] * g[2] > 0 else np.concatenate([_arc(s, gap), _arc(gap, g)[1:]])
        if validate(scenario, Query("fixture", s, g, split="train"), path).status == "success":
            paths.append(path)
    return paths


@pytest.fixture(scope="module")
def small_checkpoint(sphere, tmp_path_factory):
    expert = ExpertData(great_circle_paths(sphere, 40), [], {"success": 40}, 0.0)
    config = training.make_config("sphere-v1", epochs=30, hidden=(64, 64))
    record = training.fit(sphere, config, expert, progress=False)
    return training.save_checkpoint(record, tmp_path_factory.mktemp("compnetx") / "sphere-v1.pt"), record


def test_training_queries_come_from_the_train_split_then_seeded_extras(sphere):
    queries = training_queries(sphere, 60, seed=3)
    train_ids = {q.id for q in sphere.queries("train")}
    test_ids = {q.id for q in sphere.queries("test")}
    assert [q.id for q in queries[:50]] == [q.id for q in sphere.queries("train")]
    assert all(q.id.startswith("compnetx-extra") for q in queries[50:]) and len(queries) == 60
    assert not {q.id for q in queries} & test_ids and {q.id for q in queries} >= train_ids
    again = training_queries(sphere, 60, seed=3)
    assert all(np.array_equal(a.start, b.start) for a, b in zip(queries, again))
    with pytest.raises(CmpbenchError, match="test queries"):
        generate_expert_paths("sphere-v1", sphere.queries("test")[:1], progress=False)


def test_expert_paths_from_ompl_are_valid(sphere):
    queries = training_queries(sphere, 6, seed=0)
    expert = generate_expert_paths("sphere-v1", queries, time_s=2.0, workers=2, progress=False)
    assert len(expert.paths) >= 5 and sum(expert.statuses.values()) == 6 and expert.generation_s > 0
    by_id = {q.id: q for q in queries}
    assert expert.query_ids == [q.id for q in queries]
    for path in expert.paths:
        query = next(q for q in by_id.values() if np.allclose(q.start, path[0]) and np.allclose(q.goal, path[-1], atol=sphere.goal_radius))
        assert validate(sphere, query, path).status == "success"


def test_resample_keeps_endpoints_and_spacing():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    r = resample(path, 0.25)
    assert np.array_equal(r[0], path[0]) and np.allclose(r[-1], path[-1]) and len(r) == 13
    assert np.allclose(np.linalg.norm(np.diff(r, axis=0), axis=1), 0.25)


def test_training_lowers_the_loss(small_checkpoint):
    history = small_checkpoint[1]["training"]["loss_history"]
    assert history["train"][-1] < 0.5 * history["train"][0]
    assert history["val"][-1] < history["val"][0]


def test_dropout_stays_on_and_is_seeded(small_checkpoint, sphere):
    model, _ = training.load_checkpoint(small_checkpoint[0], sphere)
    cur, tgt = np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]])
    a = model.sample(cur, tgt, torch.Generator().manual_seed(1))
    b = model.sample(cur, tgt, torch.Generator().manual_seed(2))
    c = model.sample(cur, tgt, torch.Generator().manual_seed(1))
    assert not torch.equal(a, b) and torch.equal(a, c)


def test_compnetx_solves_sphere_queries(small_checkpoint, sphere):
    planner = CoMPNetXPlanner(checkpoint=str(small_checkpoint[0]))
    planner.setup(sphere, seed=0)
    for i, query in enumerate(sphere.queries("test")[:10]):
        result = planner.solve(query.with_seed(i), Budget(time_s=3.0))
        check = validate(sphere, query, result.waypoints, result.claimed_solved)
        assert check.status == "success", (query.id, check.reason)
        steps = np.linalg.norm(np.diff(result.waypoints, axis=0), axis=1)
        assert steps.max() <= sphere.resolution * 1.01
        if query.id == "pole-to-pole":  # no path between the poles is shorter than the geodesic π
            assert check.length >= np.pi - 1e-3
    assert planner.training_query_ids() == set()


def test_compnetx_passes_check_planner(small_checkpoint):
    check_planner(CoMPNetXPlanner(checkpoint=str(small_checkpoint[0])), "sphere-v1")


def test_missing_or_foreign_checkpoint_is_a_clear_error(small_checkpoint, sphere, tmp_path):
    with pytest.raises(CmpbenchError, match="cmpbench train compnetx --scenario sphere-v1"):
        CoMPNetXPlanner(checkpoint=str(tmp_path / "none.pt")).setup(sphere, seed=0)
    record = torch.load(small_checkpoint[0], weights_only=True)
    record["scenario_id"] = "bunny-v1"
    torch.save(record, tmp_path / "other.pt")
    with pytest.raises(CmpbenchError, match="not a 'compnetx-v1' model for sphere-v1"):
        CoMPNetXPlanner(checkpoint=str(tmp_path / "other.pt")).setup(sphere, seed=0)
    with pytest.raises(CmpbenchError, match="unknown compnetx training option"):
        training.make_config("sphere-v1", epochz=3)


def test_train_classmethod_writes_checkpoint_and_record(tmp_path, sphere):
    path = CoMPNetXPlanner.train("sphere-v1", out=tmp_path, progress=False, n_queries=4, expert_time_s=2.0,
                                 epochs=2, hidden=(16,), workers=1)
    assert path == tmp_path / "sphere-v1.pt"
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["expert"]["generation_s"] > 0 and meta["training"]["epochs_run"] == 2
    assert meta["expert"]["query_ids"] == [q.id for q in sphere.queries("train")[:4]]
    planner = CoMPNetXPlanner(checkpoint=str(path))
    planner.setup(sphere, seed=0)
    assert planner.training_query_ids() == set(meta["expert"]["query_ids"])


def test_a_hung_expert_costs_its_query_not_the_data_set():
    """The expert pool kills a worker whose result is overdue and carries on in a fresh pool."""
    from types import SimpleNamespace

    from tqdm import tqdm

    from _hanging_expert import hang_on_second, no_setup   # light: the workers import it

    from cmpbench.planners.compnetx.data import _in_pools

    tasks = [(SimpleNamespace(id=f"q{i}"), 0.1) for i in range(4)]
    t0 = time.perf_counter()
    with tqdm(disable=True) as progress:
        results = _in_pools(tasks, 2, no_setup, (), hang_on_second, progress, hang_s=10.0)
    assert [r[0] for r in results] == ["q0", "q1", "q2", "q3"]
    assert [r[2] for r in results] == ["no_solution", "hung", "no_solution", "no_solution"]
    assert time.perf_counter() - t0 < 60
