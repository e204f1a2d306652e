"""C-NTFields / P-NTFields / euclid-tangent planners: a short training run on sphere-v1, the
trained planner on a pole-to-pole query, checkpoint errors, batching, budgets, conformance."""
import json

import numpy as np
import pytest
import torch

from cmpbench import Budget, Query, make_planner, make_scenario, validate
from cmpbench.testing import check_planner
from cmpbench.types import CmpbenchError
from cmpbench.planners.cntfields import CNTFieldsPlanner, PNTFieldsPlanner
from cmpbench.planners.cntfields.config import config_for
from cmpbench.planners.cntfields.loop import bidirectional_descent, euclidean_field
from cmpbench.planners.cntfields.data import generate
from cmpbench.planners.cntfields.training import build_model, isotropic_loss, load_checkpoint, save_checkpoint, train_model
from cmpbench.scenarios.sphere import SphereScenario

SHORT = dict(epochs=80, batch_size=300, n_samples=2000, n_pairs=5000, val_every=80, n_val_queries=4,
             max_iterations=500, beta_start=1.0, beta_end=1.0, compile_step=False)


class BandlessSphere(SphereScenario):
    """sphere-v1 without its band obstacle (same id, bounds, tolerance and queries).

    Pole to pole on sphere-v1 must pass the band's gap, which a seconds-long training does not
    learn (measured: the ends stall at the band); without the band the query still tells a
    field from no field, because the straight line's tangential component vanishes at the
    poles (euclid-tangent cannot leave them)."""

    @property
    def query_file(self):
        return SphereScenario().query_file     # sphere-v1's frozen queries, not a file beside this test

    def clearance(self, q):
        return torch.full(q.shape[:1], float("inf"), dtype=q.dtype)

    def collision_free(self, q):
        return np.ones(len(q), dtype=bool)

    def clearance_numpy(self, q):
        return np.full(len(q), np.inf)          # the validator's segment certificate uses this one


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def sphere():
    return BandlessSphere()


@pytest.fixture(scope="module")
def trained(tmp_path_factory, sphere):
    content = train_model(sphere, config_for("sphere-v1", "cntfields", **SHORT), progress=False)
    content["planner"] = "cntfields"
    path = tmp_path_factory.mktemp("ck") / "sphere-v1.pt"
    save_checkpoint(content, path)
    return path


def _loss(model, sphere, cfg):
    data = generate(sphere, cfg.replace(n_pairs=2000, seed=99), np.random.default_rng(99))
    q0, qT = torch.as_tensor(data.starts, dtype=torch.float32), torch.as_tensor(data.goals, dtype=torch.float32)
    with torch.no_grad():
        s0, s_t, *_ = model.both_endpoints(q0, qT)
    return float((isotropic_loss(s0, torch.as_tensor(data.speed_start, dtype=torch.float32))
                  + isotropic_loss(s_t, torch.as_tensor(data.speed_goal, dtype=torch.float32))).mean())


def test_short_training_lowers_the_loss(trained, sphere):
    content = load_checkpoint(trained)
    cfg = config_for("sphere-v1", "cntfields", **SHORT)
    untrained = build_model({**content, "state_dict": _initial_state(content)})
    assert _loss(build_model(content), sphere, cfg) < 0.7 * _loss(untrained, sphere, cfg)
    meta = json.loads(trained.with_suffix(".json").read_text())
    assert meta["training_s"] > 0 and meta["data_generation_s"] > 0 and len(meta["loss_history"]) == SHORT["epochs"]
    assert trained.with_suffix(".png").stat().st_size > 1000
    assert trained.stat().st_size < 5e6


def _initial_state(content):
    from cmpbench.planners.cntfields.config import CNTFieldsConfig
    from cmpbench.planners.cntfields.model import TimeField

    cfg = CNTFieldsConfig.from_dict(content["config"])
    state = content["state_dict"]
    fresh = TimeField(content["dim"], cfg, state["center"], float(state["scale"]),
                      generator=torch.Generator().manual_seed(cfg.seed))
    return fresh.state_dict()


def test_trained_planner_solves_pole_to_pole(trained, sphere):
    planner = CNTFieldsPlanner(checkpoint=str(trained))
    planner.setup(sphere, seed=0)
    query = next(q for q in sphere.queries("test") if q.id == "pole-to-pole")
    res = planner.solve(query, Budget(time_s=30.0))
    assert res.claimed_solved
    v = validate(sphere, query, res.waypoints, res.claimed_solved)
    assert v.status == "success" and v.length < 1.1 * np.pi, v.reason
    baseline = make_planner("euclid-tangent")
    baseline.setup(sphere, seed=0)
    assert not baseline.solve(query, Budget(time_s=5.0)).claimed_solved
    assert planner.training_query_ids() and not planner.training_query_ids() & {q.id for q in sphere.queries("test")}


def test_batch_equals_single_queries(trained, sphere):
    planner = CNTFieldsPlanner(checkpoint=str(trained))
    planner.setup(sphere, seed=0)
    queries = sphere.queries("test")[:3]
    batch = planner.solve_batch(queries, Budget(time_s=10.0))
    for q, b in zip(queries, batch):
        s = planner.solve(q, Budget(time_s=5.0))
        assert s.claimed_solved == b.claimed_solved
        if s.claimed_solved:
            np.testing.assert_allclose(s.waypoints, b.waypoints, atol=1e-5)


def test_budget_is_respected(trained, sphere):
    planner = CNTFieldsPlanner(checkpoint=str(trained), alpha=1e-4, max_iterations=10 ** 6)
    planner.setup(sphere, seed=0)
    res = planner.solve(sphere.queries("test")[0], Budget(time_s=0.3))
    assert not res.claimed_solved and "time budget" in res.extras["reason"]


def test_missing_or_mismatched_checkpoint_names_the_training_command(trained, sphere, tmp_path):
    with pytest.raises(CmpbenchError, match="cmpbench train pntfields --scenario sphere-v1"):
        PNTFieldsPlanner(checkpoint=str(tmp_path / "none.pt")).setup(sphere, seed=0)
    with pytest.raises(CmpbenchError, match="speed model.*cmpbench train pntfields"):
        PNTFieldsPlanner(checkpoint=str(trained)).setup(sphere, seed=0)


def test_euclid_tangent_straight_line_is_exact_on_a_great_circle():
    """Between two points of one great circle off the band, the tangential straight-line steps
    stay on that circle's plane: the path is the arc (length within step error of the angle)."""
    a = np.array([np.cos(0.3), 0.0, np.sin(0.3)])
    b = np.array([np.cos(1.3), 0.0, np.sin(1.3)])
    sphere = make_scenario("sphere-v1")
    planner = make_planner("euclid-tangent")
    planner.setup(sphere, seed=0)
    query = Query("arc", a, b)
    res = planner.solve(query, Budget(time_s=5.0))
    v = validate(sphere, query, res.waypoints, res.claimed_solved)
    assert v.status == "success"
    assert np.abs(res.waypoints[:, 1]).max() < 1e-12
    assert v.length == pytest.approx(1.0, abs=0.02)


@pytest.mark.parametrize("planner_id, params", [("euclid-tangent", {}), ("cntfields", {}), ("cntfields-proj", {}),
                                               ("pntfields", {}), ("pntfields", {"steps": "plain"})])
def test_conformance(planner_id, params):
    """On the committed sphere-v1 checkpoints; a short iteration cap keeps failing queries fast, so
    these capped planners are not compared with cbirrt (test_conformance.py checks each planner at
    its defaults beside cbirrt)."""
    check_planner(make_planner(planner_id, max_iterations=60, **params), "sphere-v1", reference=None)


def test_speed_is_clamped_to_one_in_the_step():
    """A field that predicts S = 50 (as the viscous denominator clamp allows) takes the steps of
    the same field with S = 1, not steps 2500× longer."""
    sphere = make_scenario("sphere-v1")
    a, b = np.array([[np.cos(0.3), 0.0, np.sin(0.3)]]), np.array([[np.cos(1.3), 0.0, np.sin(1.3)]])

    def fast_field(q0, qT):
        s0, s_t, g0, g_t = euclidean_field(q0, qT)
        return 50 * s0, 50 * s_t, g0, g_t

    fast, unit = (bidirectional_descent(sphere, a, b, f, alpha=0.01, goal_radius=0.02, max_iterations=3)[0]
                  for f in (fast_field, euclidean_field))
    assert fast.extras["final_gap"] == unit.extras["final_gap"]
    assert 0.7 * 6 * 0.01 < np.linalg.norm(a - b) - fast.extras["final_gap"] < 6 * 0.01


def test_pntfields_plans_tangentially_by_default_and_plain_on_request():
    assert PNTFieldsPlanner().tangential_steps() and not PNTFieldsPlanner(steps="plain").tangential_steps()
    assert PNTFieldsPlanner(steps="plain").get_params()["steps"] == "plain"
    with pytest.raises(CmpbenchError, match="steps 'curved' is unknown"):
        PNTFieldsPlanner(steps="curved")



def _on_sphere(azimuth, z):
    r = np.sqrt(1 - z ** 2)
    return np.array([[r * np.cos(azimuth), r * np.sin(azimuth), z]])


def _slow_field(q0, qT):
    s0, s_t, g0, g_t = euclidean_field(q0, qT)
    return 0.05 * s0, 0.05 * s_t, g0, g_t


@pytest.mark.parametrize("case, start, goal, field, loop, kind", [
    # the straight line's tangential part vanishes at antipodes: both ends stay put
    ("antipodes", _on_sphere(0, 1.0), _on_sphere(0, -1.0), euclidean_field, {}, "stall"),
    # S = 0.05: each end moves α·0.0025 per step
    ("slow field", _on_sphere(0, 0.3), _on_sphere(0, -0.3), _slow_field, {}, "stall"),
    # through the band at azimuth π: after 5 steps of ≈0.05 both ends are inside it (|z| < 0.15)
    ("into the band", _on_sphere(np.pi, 0.3), _on_sphere(np.pi, -0.3), euclidean_field, {"max_iterations": 5}, "collision"),
    # plain steps along the chord sag ≈0.07 below the sphere after 4 steps (tolerance 0.02)
    ("plain steps", _on_sphere(0, 0.5), _on_sphere(0, -0.5), euclidean_field,
     {"max_iterations": 4, "tangential": False}, "off_manifold"),
    ("still moving", _on_sphere(0, 0.5), _on_sphere(0, -0.5), euclidean_field, {"max_iterations": 4}, "iteration_cap"),
    ("deadline passed", _on_sphere(0, 0.5), _on_sphere(0, -0.5), euclidean_field, {"deadline": 0.0}, "time_budget"),
])
def test_failure_kind_is_read_from_the_trajectory(case, start, goal, field, loop, kind):
    sphere = make_scenario("sphere-v1")
    res = bidirectional_descent(sphere, start, goal, field, **{"alpha": 0.05, "goal_radius": 0.1,
                                                                "max_iterations": 200, **loop})[0]
    assert not res.claimed_solved
    assert res.extras["failure_kind"] == kind, res.extras["reason"]
    assert kind.replace("_", " ") in res.extras["reason"]


def test_a_met_query_has_no_failure_kind():
    sphere = make_scenario("sphere-v1")
    res = bidirectional_descent(sphere, _on_sphere(0, 0.5), _on_sphere(0, -0.5), euclidean_field,
                                alpha=0.05, goal_radius=0.1, max_iterations=200)[0]
    assert res.claimed_solved and "failure_kind" not in res.extras
