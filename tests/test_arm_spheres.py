"""The compiled sphere model of the arm scenarios: outer spheres hold every hull, inner spheres
lie inside it, and the fast paths (balls, then the exact compiled test on pybullet's own cores)
give the exact checker's verdicts and a lower bound of its distance."""
import numpy as np
import pytest
import trimesh

from cmpbench.scenarios.arm import spheres as sp
from cmpbench.scenarios.arm.collision import BAND, COLLIDING, FREE
from cmpbench.scenarios.ur5e import CupScenario, DoorScenario
from cmpbench.scenarios.ur5e import spheres as ur5e_spheres
from cmpbench.scenarios.arm.urdf import link_hulls
from cmpbench.scenarios.ur5e.robot import urdf_text


@pytest.fixture(scope="module", params=["cup", "door"])
def arm(request):
    return CupScenario() if request.param == "cup" else DoorScenario()


def test_outer_spheres_hold_the_hulls_and_inner_spheres_lie_inside():
    fitted = ur5e_spheres.load()
    for name, hull in link_hulls(urdf_text(CupScenario.tool)).items():
        outer, inner = fitted[name]
        points = np.concatenate([hull.vertices, trimesh.sample.sample_surface(hull, 3000, seed=1)[0]])
        assert sp.contained(outer, points).all(), f"{name}: a hull point outside the outer spheres"
        planes = sp.hull_planes(hull.vertices)
        assert (inner[:, 3] <= sp.inscribed_radius(planes, inner[:, :3]) + 1e-9).all(), f"{name}: inner sphere pokes out"
        grown = points + 0.0014 * np.random.default_rng(3).normal(size=points.shape).clip(-1, 1) / np.sqrt(3)
        assert sp.contained(outer, grown).all(), f"{name}: the pad does not cover pybullet's margin"


def test_fit_proves_containment_on_a_fresh_shape():
    box = trimesh.creation.box(extents=(0.1, 0.04, 0.02))
    outer, inner = sp.fit(box.vertices, slack=0.004, pad=0.0)
    dense = trimesh.sample.sample_surface(box, 20000, seed=2)[0]
    assert sp.contained(outer, dense).all()
    assert (inner[:, 3] <= sp.inscribed_radius(sp.hull_planes(box.vertices), inner[:, :3]) + 1e-12).all()


def _states(sc, rng, n=2000):
    ends = np.array([x for q in sc.queries("train") for x in (q.start, q.goal)])
    near = ends[rng.integers(len(ends), size=n // 2)] + rng.normal(scale=0.08, size=(n // 2, 6))
    q = np.concatenate([rng.uniform(sc.bounds[:, 0], sc.bounds[:, 1], (n - n // 2, 6)), near])
    return np.clip(q, sc.bounds[:, 0], sc.bounds[:, 1])


def test_fast_verdicts_equal_the_exact_ones(arm):
    q = _states(arm, np.random.default_rng(21))
    exact = arm.collision_free_exact(q)
    codes = arm.spheres.classify(q)
    assert exact[codes == FREE].all() and not exact[codes == COLLIDING].any()
    assert (codes == FREE).sum() > 0.2 * exact.sum() and (codes == COLLIDING).sum() > 0.2 * (~exact).sum()
    assert (codes == BAND).mean() < 0.01, "the exact compiled test should leave almost no state to pybullet"
    assert (arm.is_valid(q) == exact).all()
    assert (arm.is_valid(q[:1]) == exact[:1]).all()
    outside = q[:5].copy()
    outside[:, 0] = arm.bounds[0, 1] + 0.1
    assert not arm.is_valid(outside).any()


def test_sphere_distance_is_below_pybullets(arm):
    q = _states(arm, np.random.default_rng(22), 1000)
    bound = arm.spheres.distances(q, 0.05).min(axis=1)
    exact = arm.motion_certifier.signed_distances(q, 0.05)
    free = exact > 0
    assert free.sum() > 100 and (~free).sum() > 100
    # pybullet's answer is cap − 10 µm (its slack) where a pair's boxes are nearer than the cap
    below = free & (exact < 0.05 - 2e-5)
    assert np.all(bound[below] <= exact[below] + 1e-9), f"the sphere bound exceeds pybullet's distance {(bound - exact)[below].max()}"
    assert np.all(bound[~free] <= 1e-9)
    assert np.median((exact - bound)[below]) < 1e-4, "the bound should be pybullet's distance less its slack"
    assert np.allclose(arm.obstacle_distance(q, 0.05), np.where(bound >= 0.05, 0.05, exact), atol=2e-5)


def test_the_simplex_step_ignores_unused_scratch_rows():
    """GJK's nearest point on a segment must not read the scratch rows of edges the face does
    not have: with NaN left there (what an unset buffer may hold) the edge's interior point was
    discarded for a vertex, and the same state was judged differently from run to run."""
    from cmpbench.scenarios.arm.gjk import closest_on_simplex

    w = np.zeros((4, 3))
    w[0], w[1] = (1.0, -1.0, 0.0), (1.0, 1.0, 0.0)
    tmp, e = np.zeros(4), np.full((3, 4), np.nan)
    assert closest_on_simplex(w, 2, tmp, e) == 2
    assert tmp.tolist() == [1.0, 0.0, 0.0, 1.0]
