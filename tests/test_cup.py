"""cup-v1: the upright-cup constraint, its frozen queries and the conservative clearance."""
import numpy as np
import pytest
import torch

from cmpbench.testing import finite_difference_jacobian
from cmpbench.scenarios.ur5e import CupScenario
from cmpbench.scenarios.ur5e.cup import SLOTS


@pytest.fixture(scope="module")
def cup():
    return CupScenario()


def _conservative(sc, n_uniform, rng):
    """Uniform configurations plus near-contact ones (query endpoints nudged towards the shelves)."""
    ends = np.array([x for q in sc.queries("train") for x in (q.start, q.goal)])
    near = ends[rng.integers(len(ends), size=10_000 - n_uniform)] + rng.normal(scale=0.08, size=(10_000 - n_uniform, 6))
    q = np.clip(np.concatenate([rng.uniform(sc.bounds[:, 0], sc.bounds[:, 1], (n_uniform, 6)), near]),
                sc.bounds[:, 0], sc.bounds[:, 1])
    torch.set_num_threads(1)
    c = sc.clearance(torch.tensor(q)).numpy()
    free = sc.collision_free(q)
    return q, c, free




def test_every_query_endpoint_valid_and_upright(cup):
    counts = {"test": 100, "train": 200, "warmup": 5}
    for split, n in counts.items():
        qs = cup.queries(split)
        assert len(qs) == n
        ends = np.array([x for q in qs for x in (q.start, q.goal)])
        assert cup.manifold_distance(ends).max() <= 1e-6
        assert cup.is_valid(ends).all()
    for q in cup.queries("test"):   # every test query changes shelf or crosses a divider
        assert q.meta["start_slot"] != q.meta["goal_slot"] and not q.meta["start_slot"][0] == q.meta["goal_slot"][0] == 0


def test_tilt_is_the_angle_of_the_pybullet_cup_axis(cup):
    q = np.random.default_rng(3).uniform(cup.bounds[:, 0], cup.bounds[:, 1], (50, 6))
    d = cup.manifold_distance(q)
    for x, dm in zip(q, d):
        cup.scene.set_joints(x)
        axis = cup.scene.link_pose("cup")[1][:, 0]          # the cylinder's axis is the link's x
        assert dm == pytest.approx(np.arccos(np.clip(axis[2], -1, 1)), abs=1e-6)
    upside_down = cup.queries("test")[0].start.copy()
    upside_down[5] += np.pi                                   # wrist 3 half a turn: cup axis points down
    assert cup.manifold_distance(upside_down[None])[0] == pytest.approx(np.pi, abs=1e-6)
    assert np.abs(cup.constraint(upside_down)).max() < 1e-6   # a spurious root of F
    assert not cup.project(upside_down)[1]                    # which project() refuses


def test_jacobian_matches_finite_differences_off_manifold(cup):
    q = np.random.default_rng(4).uniform(cup.bounds[:, 0], cup.bounds[:, 1], (6, 6))
    assert np.abs(cup.constraint_jacobian(q) - finite_difference_jacobian(cup, q)).max() < 1e-7


def test_projection_lands_upright_within_limits(cup):
    rng = np.random.default_rng(5)
    for q in cup.queries("train")[:10]:
        p, ok = cup.project(q.start + rng.normal(scale=0.05, size=6))
        assert ok and cup.manifold_distance(p[None])[0] < 1e-9 and cup.in_bounds(p[None])[0]


def test_sampler_covers_every_slot(cup):
    rng = np.random.default_rng(6)
    for slot in range(len(SLOTS)):
        q = next(x for x in (cup.slot_configuration(slot, rng) for _ in range(5)) if x is not None)
        assert cup.manifold_distance(q[None])[0] < 1e-9 and cup.is_valid(q[None])[0]


def test_torch_clearance_is_conservative(cup):
    q, c, free = _conservative(cup, 7000, np.random.default_rng(7))
    assert (~free).sum() > 2000 and free.sum() > 2000           # both outcomes well represented
    assert not np.any((c > 0) & ~free), f"{int(((c > 0) & ~free).sum())} colliding configurations reported free"
    assert (c > 0).sum() > 0.3 * free.sum()                     # and not vacuous


def check_obstacle_distance(sc, seed):
    """The training labels' d_c: pybullet's signed distance is > 0 exactly where the judge finds
    no collision, is capped, and is never below the conservative torch bound (beyond slack)."""
    q, bound, free = _conservative(sc, 400, np.random.default_rng(seed))
    q, bound, free = q[:1500], bound[:1500], free[:1500]
    d = sc.obstacle_distance(q, 0.05)
    assert (~free).sum() > 200 and free.sum() > 200
    differ = (d > 0) != free          # only within pybullet's rounding slack of contact (10 µm)
    assert np.all(np.abs(d[differ]) < 2e-5), f"signs differ from the collision check at d = {d[differ]}"
    assert d.max() <= 0.05
    assert np.all(d[free] >= np.minimum(bound[free], 0.05) - 1e-4)
    assert (bound[free] <= 0).sum() > 0.05 * free.sum() and (d[free] <= -2e-5).sum() == 0   # what the bound got wrong


def test_obstacle_distance_has_the_judges_sign_and_beats_the_bound(cup):
    check_obstacle_distance(cup, 11)


def test_reference_paths_certify_queries(cup):
    from cmpbench.validator import validate
    for q in cup.queries("test")[:3]:
        assert validate(cup, q, cup.reference_path(q)).status == "success"
