"""The chain and parallel scenarios against OMPL's own demo formulation, and their certified
segment check against planted and random segments."""
import numpy as np
import pytest
from ompl import base as ob

from cmpbench.registry import make_scenario, scenarios
from cmpbench.scenario import file_sha256
from cmpbench.scenarios.witnesses import load_witnesses

IDS = [s for s in scenarios.ids() if s.startswith(("chain-", "parallel-"))]
#: One id per geometry (the versions differ only in their queries).
GEOMETRIES = list({s.rsplit("-v", 1)[0]: s for s in sorted(IDS, reverse=True)}.values())
#: The ids whose queries are drawn by their family's rule (version 2).
RULE_IDS = [s for s in IDS if not s.endswith("-v1")]


# ------------------------------------------------------------- the demos' formulation, ported
class DemoChain(ob.Constraint):
    """``ChainConstraint`` of OMPL's ConstrainedPlanningImplicitChain demo, row by row."""

    def __init__(self, links, extra):
        super().__init__(3 * links, links + extra)
        self.links, self.extra, self.radius = links, extra, links - 2

    def function(self, x, out):
        joint1 = np.zeros(3)
        for i in range(self.links):
            joint2 = x[3 * i:3 * i + 3]
            out[i] = np.linalg.norm(joint1 - joint2) - 1.0
            joint1 = joint2
        L, o = self.links, self.links - 5
        if self.extra >= 1:
            out[L] = np.linalg.norm(x[-3:]) - self.radius
        if self.extra >= 2:
            out[L + 1] = x[o * 3 + 2] - x[(o + 1) * 3 + 2]
        if self.extra >= 3:
            out[L + 2] = x[(o + 1) * 3] - x[(o + 2) * 3]
        if self.extra >= 4:
            out[L + 3] = x[(o + 2) * 3 + 2] - x[(o + 3) * 3 + 2]

    def jacobian(self, x, out):
        L, o = self.links, self.links - 5
        out[:] = 0.0
        plus = np.concatenate([x, np.zeros(3)])
        minus = np.concatenate([np.zeros(3), x])
        diagonal = plus - minus
        for i in range(L):
            d = diagonal[3 * i:3 * i + 3]
            out[i, 3 * i:3 * i + 3] = d / np.linalg.norm(d)
        out[1:L, 0:3 * L - 3] -= out[1:L, 3:3 * L].copy()
        if self.extra >= 1:
            d = diagonal[-3:]
            out[L, -3:] = -d / np.linalg.norm(d)
        for k, (a, b) in enumerate(((o * 3 + 2, (o + 1) * 3 + 2), ((o + 1) * 3, (o + 2) * 3),
                                    ((o + 2) * 3 + 2, (o + 3) * 3 + 2))[:max(0, self.extra - 1)]):
            out[L + 1 + k, a], out[L + 1 + k, b] = 1.0, -1.0


class DemoParallel(ob.Constraint):
    """``ParallelConstraint`` (its chains, then ``ParallelPlatform``) of OMPL's
    ConstrainedPlanningImplicitParallel demo. No Jacobian: OMPL's finite differences, as the demo's
    platform uses."""

    def __init__(self, links, chains):
        super().__init__(3 * links * chains, links * chains + chains + max(0, chains - 3))
        self.links, self.chains = links, chains

    def function(self, x, out):
        idx, offset = 0, np.array([1.0, 0.0, 0.0])
        turn = 2 * np.pi / self.chains
        rot = np.array([[np.cos(turn), -np.sin(turn), 0], [np.sin(turn), np.cos(turn), 0], [0, 0, 1]])
        for c in range(self.chains):
            j1 = offset
            for i in range(self.links):
                j2 = x[3 * self.links * c + 3 * i:3 * self.links * c + 3 * i + 3]
                out[idx] = np.linalg.norm(j1 - j2) - 1.0
                idx += 1
                j1 = j2
            offset = rot @ offset
        tip = lambda i: x[3 * self.links * ((i % self.chains) + 1) - 3:3 * self.links * ((i % self.chains) + 1)]
        centroid = sum(tip(i) for i in range(self.chains)) / self.chains
        for i in range(self.chains):
            out[idx] = np.linalg.norm(centroid - tip(i)) - 1.0
            idx += 1
        for i in range(self.chains - 3):
            ab, ac, ad = tip(i + 1) - tip(i), tip(i + 2) - tip(i), tip(i + 3) - tip(i)
            out[idx] = ad @ np.cross(ab, ac)
            idx += 1


def demo_chain_valid(x, links, walls):
    """``ChainConstraint::isValid`` with its ``Wall`` class."""
    radius = links - 2
    step = 2 * radius / (walls + 1)
    offsets = [-radius + step * (i + 1) for i in range(walls)]
    for i in range(links):
        joint = x[3 * i:3 * i + 3]
        if joint[2] < 0:
            return False
        if np.linalg.norm(joint) >= radius - 0.2:
            for w, off in enumerate(offsets):
                thick, width = radius / 8 + 0.2, 0.5 + 0.2
                if off - thick <= joint[0] <= off + thick:
                    if joint[2] <= width and ((w % 2 == 0 and joint[1] < 0) or (w % 2 == 1 and joint[1] > 0)):
                        continue
                    return False
    for i in range(links - 1):
        if np.abs(x[3 * i:3 * i + 3]).max() < 0.2:
            return False
        for j in range(i + 1, links):
            if np.abs(x[3 * i:3 * i + 3] - x[3 * j:3 * j + 3]).max() < 0.2:
                return False
    return True


def _random_states(sc, n, rng):
    """Uniform in the bounds, and as many near the manifold (samples plus noise)."""
    box = sc.bounds[:, 0] + rng.random((n // 2, sc.dim)) * np.ptp(sc.bounds, axis=1)
    near = sc.sample_on_manifold(n - n // 2, rng) + 0.05 * rng.normal(size=(n - n // 2, sc.dim))
    return np.concatenate([box, near])


# -------------------------------------------------------------------------------- OMPL
@pytest.mark.parametrize("scenario_id", ["chain-l4-w2-e1-v1", "chain-l5-w2-e1-v1", "chain-l5-w2-e2-v1",
                                         "chain-l5-w2-e3-v1", "chain-l5-w2-e4-v1", "chain-l12-w2-e1-v1"])
def test_chain_rows_and_jacobian_equal_the_demo_built_with_ompl(scenario_id):
    sc = make_scenario(scenario_id)
    demo = DemoChain(sc.links, sc.extra)
    assert demo.getCoDimension() == sc.constraint_dim and demo.getAmbientDimension() == sc.dim
    q = _random_states(sc, 1000, np.random.default_rng(0))
    ours, ours_jac = sc.constraint(q), sc.constraint_jacobian(q)
    out, jac = np.zeros(sc.constraint_dim), np.zeros((sc.constraint_dim, sc.dim))
    for x, f, j in zip(q, ours, ours_jac):
        demo.function(x, out)
        demo.jacobian(x, jac)
        assert np.abs(out - f).max() <= 1e-12 and np.abs(jac - j).max() <= 1e-12
        assert abs(demo.distance(x) - np.linalg.norm(f)) <= 1e-12          # OMPL's C++ ‖F‖ = our d_M
    assert np.allclose(sc.manifold_distance(q), [demo.distance(x) for x in q], rtol=0, atol=1e-12)


def test_parallel_rows_equal_the_demo_and_the_jacobian_ompl_finite_differences():
    sc = make_scenario("parallel-l3-c4-v1")
    demo = DemoParallel(sc.links, sc.n_chains)
    assert demo.getCoDimension() == sc.constraint_dim
    q = _random_states(sc, 1000, np.random.default_rng(1))
    out, jac = np.zeros(sc.constraint_dim), np.zeros((sc.constraint_dim, sc.dim))
    for k, (x, f) in enumerate(zip(q, sc.constraint(q))):
        demo.function(x, out)
        assert np.abs(out - f).max() <= 1e-12
        assert abs(demo.distance(x) - np.linalg.norm(f)) <= 1e-12
        if k % 50 == 0:
            demo.jacobian(x, jac)                 # OMPL's own central differences in C++
            assert np.abs(jac - sc.constraint_jacobian(x)).max() <= 1e-5 * max(1.0, np.abs(jac).max())


@pytest.mark.parametrize("scenario_id", ["chain-l5-w2-e1-v1", "chain-l8-w2-e1-v1"])
def test_collision_test_equals_the_demo(scenario_id):
    sc = make_scenario(scenario_id)
    rng = np.random.default_rng(2)
    q = np.concatenate([sc.sample_on_manifold(300, rng) + s * rng.normal(size=(300, sc.dim)) for s in (0.0, 0.1, 0.3)])
    ours = sc.collision_free(q)
    assert ours.tolist() == [demo_chain_valid(x, sc.links, sc.n_walls) for x in q]
    assert 0.05 < ours.mean() < 0.95          # both outcomes are exercised


@pytest.mark.parametrize("scenario_id", ["chain-l5-w2-e1-v1", "chain-l8-w2-e1-v1", "parallel-l3-c4-v1"])
def test_the_demo_start_and_goal_are_query_ompl_0(scenario_id):
    sc = make_scenario(scenario_id)
    q = sc.queries("test")[0]
    start, goal = sc.demo_start_goal()
    # the file keeps 12 digits (the chain's are integers: exact)
    assert q.id == "ompl-0" and np.abs(q.start - start).max() <= 1e-12 and np.abs(q.goal - goal).max() <= 1e-12
    assert sc.manifold_distance(np.stack([start, goal])).max() <= 1e-15 and sc.is_valid(np.stack([start, goal])).all()


def test_parallel_start_goal_match_the_demo_geometry():
    sc = make_scenario("parallel-l3-c4-v1")
    start, goal = (x.reshape(4, 3, 3) for x in sc.demo_start_goal())
    # the demo's goal: each chain out along its offset, up one, and back in; tips at offset + z
    assert np.allclose(goal[0], [[2, 0, 0], [2, 0, 1], [1, 0, 1]])
    assert np.allclose(start[:, -1, 2], 1 + 2 * np.cos(np.pi / 16))


@pytest.mark.parametrize("scenario_id", IDS)
def test_query_file_is_pinned(scenario_id):
    sc = make_scenario(scenario_id)
    assert type(sc).query_sha256 and file_sha256(sc.query_file) == type(sc).query_sha256
    assert len(sc.queries("hard")) == sc.hard_count


# ----------------------------------------------------------------------- the family and its rule
@pytest.mark.parametrize("scenario_id", IDS)
def test_each_registered_variant_is_the_family_with_the_dials_its_id_names(scenario_id):
    sc = make_scenario(scenario_id)
    assert sc.id == scenario_id and type(sc) is type(make_scenario(scenario_id))     # one class per variant
    assert f"l{sc.links}-" in scenario_id and scenario_id.endswith(f"-v{sc.version}")


def test_a_family_variant_is_one_registration_with_keyword_arguments():
    from cmpbench.registry import _Registry, import_target
    from cmpbench.scenarios.implicit_chain import ChainScenario
    from cmpbench.types import CmpbenchError

    registry = _Registry("scenario", "cmpbench.test-none", {})
    registry.register("chain-l7-w1-e1-v2", ChainScenario, links=7, n_walls=1, extra=1, version=2)
    cls = registry.resolve("chain-l7-w1-e1-v2")
    assert cls.id == "chain-l7-w1-e1-v2" and issubclass(cls, ChainScenario) and cls().dim == 21
    assert len(cls().walls) == 1 and cls.query_sha256 is None               # no frozen file yet
    with pytest.raises(CmpbenchError, match="key=literal"):
        import_target("cmpbench.scenarios.implicit_chain:ChainScenario(links=seven)")


@pytest.mark.parametrize("links", [4, 5, 8, 20])
def test_the_crossing_rule(links):
    """The demo's query crosses both walls; a pair that stays beyond one wall, or ends between
    them, does not; the wall-free chain draws as if the two walls stood."""
    from cmpbench.scenarios.implicit_chain import ChainScenario
    from cmpbench.registry import import_target

    walled, free = (import_target(f"cmpbench.scenarios.implicit_chain:ChainScenario(links={links}, n_walls={w}, "
                                  "extra=1, version=2)")() for w in (2, 0))
    assert isinstance(walled, ChainScenario) and walled.crossing_edges == free.crossing_edges
    lo, hi = walled.crossing_edges
    assert hi == pytest.approx(walled.radius / 3 + walled.radius / 8 + 0.2) and lo == pytest.approx(-hi)
    start, goal = walled.demo_start_goal()
    assert walled.meets_query_rule(start, goal) and walled.meets_query_rule(goal, start) and free.meets_query_rule(start, goal)
    beside = start.copy()
    beside[-3] = 0.0                                # end ball between the walls
    assert not walled.meets_query_rule(start, beside) and not walled.meets_query_rule(start, start)


@pytest.mark.parametrize("scenario_id", RULE_IDS)
def test_every_split_of_a_rule_drawn_id_meets_its_rule(scenario_id):
    sc = make_scenario(scenario_id)
    for split in ("test", "train", "warmup", "hard"):
        queries = sc.queries(split)
        assert queries and all(sc.meets_query_rule(q.start, q.goal) for q in queries), split
    test = sc.queries("test")
    _, record = load_witnesses(scenario_id)
    if test[0].id != "ompl-0":             # only where the demo's query has no witness, said so
        assert "ompl-0" in record["searched"] and "ompl-0" not in record["witnessed"]
    drawn_queries = [q for q in test if q.id != "ompl-0"]
    assert [q.id for q in drawn_queries] == [f"test-{k}" for k in range(len(drawn_queries))]
    drawn = [q.meta["candidate"] for q in drawn_queries]
    assert drawn == sorted(drawn) and len(set(drawn)) == len(drawn)


# ------------------------------------------------------------------------ certification
def _pin_end(sc, q, target, iterations=60):
    """Newton on ``F = 0`` plus ``end ball = target`` from ``q``."""
    for _ in range(iterations):
        f = np.concatenate([sc.constraint(q), q[-3:] - target])
        jac = np.concatenate([sc.constraint_jacobian(q), np.eye(sc.dim)[-3:]])
        q = q - np.linalg.lstsq(jac, f, rcond=None)[0]
    return q


def test_a_planted_short_wall_crossing_is_refused():
    """The end ball cuts the corner of wall 0 above its gap: from outside the slab (z = 0.72) to
    inside the gap (z = 0.68), through the closed part in between; 0.045 long, below the resolution."""
    sc = make_scenario("chain-l5-w2-e1-v1")
    centre, half, _ = sc.walls[0]
    edge = centre + half
    ends = []
    for x, z in ((edge + 0.005, 0.72), (edge - 0.015, 0.68)):
        ends.append(np.array([x, -np.sqrt(sc.radius**2 - x**2 - z**2), z]))
    rng = np.random.default_rng(3)
    for _ in range(50):
        guess = sc.sample_on_manifold(1, rng)[0]
        a = _pin_end(sc, guess, ends[0])
        b = _pin_end(sc, a, ends[1])
        if sc.is_valid(np.stack([a, b])).all() and sc.manifold_distance(np.stack([a, b])).max() < 1e-9:
            break
    else:
        pytest.fail("no valid chain reaches the wall corner")
    assert np.linalg.norm(b - a) < sc.resolution
    dense = a + np.linspace(0, 1, 2001)[:, None] * (b - a)
    assert not sc.collision_free(dense).all() and sc.manifold_distance(dense).max() < sc.tolerance   # planted
    reason = sc.certify_segments(a[None], b[None])[0]
    assert "collision" in reason
    # the same ends moved clear of the corner (both in the gap) are certified
    ok = sc.certify_segments(b[None], _pin_end(sc, b, ends[1] + [-0.02, 0, -0.02])[None])[0]
    assert ok == ""


@pytest.mark.parametrize("scenario_id", ["chain-l5-w2-e1-v1", "chain-l5-w2-e4-v1", "chain-l20-w2-e1-v1",
                                         "parallel-l3-c4-v1"])
def test_planted_short_residual_violations_are_refused(scenario_id):
    """Segments 0.04 long (below the resolution) whose ends are within the tolerance and whose
    middle is not: the ends bend back towards the manifold along a curved direction."""
    sc = make_scenario(scenario_id)
    rng = np.random.default_rng(4)
    planted = []
    for q in sc.sample_on_manifold(40, rng):
        jac = sc.constraint_jacobian(q)
        normal = jac.T @ rng.normal(size=len(jac))
        normal /= np.linalg.norm(normal)
        lo, hi = 0.0, 1.0                      # α with d_M(q + α n) = δ (1 + 1e-3)
        for _ in range(60):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if sc.manifold_distance((q + mid * normal)[None])[0] < sc.tolerance * 1.001 else (lo, mid)
        centre = q + hi * normal
        v = sc.tangent_projection(q, rng.normal(size=sc.dim))[0]
        v *= 0.02 / np.linalg.norm(v)
        a, b = centre - v, centre + v
        if sc.manifold_distance(np.stack([a, b])).max() <= sc.tolerance and sc.is_valid(np.stack([a, b, centre])).all():
            planted.append((a, b))
    assert len(planted) >= 3
    a, b = np.array([p[0] for p in planted]), np.array([p[1] for p in planted])
    assert (np.linalg.norm(b - a, axis=1) < sc.resolution).all()
    assert (sc.manifold_distance((a + b) / 2) > sc.tolerance).all()                      # planted
    assert all(sc.certify_segments(a, b))


@pytest.mark.parametrize("scenario_id", GEOMETRIES)
def test_certified_segments_pass_a_dense_check(scenario_id):
    """1000 random short segments near the manifold (some ends pushed off it, towards the
    tolerance): every certified one is valid at 1e-4 steps; a good share is certified."""
    sc = make_scenario(scenario_id)
    rng = np.random.default_rng(5)
    n = 1000
    a = sc.sample_on_manifold(n, rng)
    step = rng.normal(size=a.shape)
    step *= (rng.random(n) * sc.resolution / np.linalg.norm(step, axis=1))[:, None]
    b = sc._newton(a + step, tol=sc.tolerance * 1e-3)[0]          # Scenario.project's iteration, batched
    off = rng.random(n) < 0.5                   # half the pairs: ends pushed up to 1.2 δ off
    for ends in (a, b):
        push = rng.normal(size=ends.shape)
        push *= (rng.random(n) * 1.2 * sc.tolerance / np.linalg.norm(push, axis=1))[:, None]
        ends[off] += push[off]
    verdict = np.array([not r for r in sc.certify_segments(a, b)])
    assert 0.3 < verdict.mean() < 1.0
    certified = np.flatnonzero(verdict)
    for chunk in np.array_split(certified, max(1, len(certified) // 50)):
        ks = np.ceil(np.linalg.norm(b[chunk] - a[chunk], axis=1) / 1e-4).astype(int) + 1
        seg = np.repeat(chunk, ks)
        t = np.concatenate([np.linspace(0, 1, k) for k in ks])
        dense = a[seg] + t[:, None] * (b[seg] - a[seg])
        bad = ~sc.is_valid(dense) | (sc.manifold_distance(dense) > sc.tolerance)
        assert not bad.any(), f"false accepts: segments {np.unique(seg[bad])}"


# ------------------------------------------------------------------------- projection
@pytest.mark.parametrize("scenario_id", ["chain-l5-w2-e4-v1", "chain-l20-w2-e1-v1", "parallel-l3-c4-v1"])
def test_compiled_projection_equals_the_generic_gauss_newton(scenario_id):
    """The compiled ``project`` is :meth:`Scenario.project`'s iteration: from states up to 0.3
    off the manifold both converge, to the same state (at a tolerance of 1e-10, where the last
    step's rounding no longer matters); a state that is not a number does not converge."""
    from cmpbench.scenario import Scenario

    sc = make_scenario(scenario_id)
    rng = np.random.default_rng(6)
    q = sc.sample_on_manifold(40, rng)
    q += rng.uniform(0.0, 0.3, size=(40, 1)) * rng.normal(size=q.shape) / np.sqrt(sc.dim)
    for x in q:
        ours, ok = sc.project(x, tol=1e-10)
        ref, ref_ok = Scenario.project(sc, x, tol=1e-10)
        assert ok and ref_ok and np.linalg.norm(sc.constraint(ours)) < 1e-10
        assert np.abs(ours - ref).max() < 1e-8
    assert not sc.project(np.full(sc.dim, np.nan))[1]


def test_ompl_range_rho_s_is_the_atlas_sampling_radius():
    """``range="rho_s"`` gives RRT-Connect the atlas's ρ_s = ρ / (1 − exploration)^{1/k}, as
    OMPL's constrained demos do, and OMPL's default (0) on the projected space."""
    from cmpbench.registry import make_planner
    from cmpbench.types import CmpbenchError

    sc = make_scenario("chain-l5-w2-e1-v1")
    k = sc.dim - sc.constraint_dim
    ambient = ob.RealVectorStateSpace(sc.dim)
    atlas = ob.AtlasStateSpace(ambient, DemoChain(sc.links, sc.extra))
    atlas.setRho(0.25)
    atlas.setExploration(0.75)
    for space, expected in (("atlas", 0.25 / 0.25 ** (1 / k)), ("projected", 0.0)):
        assert make_planner("ompl-rrtconnect", space=space, range="rho_s")._range(atlas) == pytest.approx(expected)
    assert make_planner("ompl-rrtconnect", space="atlas", range=0.7)._range(atlas) == 0.7
    with pytest.raises(CmpbenchError, match="rho_s"):
        make_planner("ompl-rrtconnect", space="atlas", range="rho")
