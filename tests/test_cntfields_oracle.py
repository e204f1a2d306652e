"""The oracle field (graph geodesics under the eq. 7–8 speed, planned with the eq. 14 loop):
its graph, its travel times against exact geodesics on the sphere, its lazy edge checks, and
that it routes around an obstacle where the loop with no field cannot."""
import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from cmpbench import Budget, Query, make_planner, make_scenario, validate
from cmpbench.testing import check_planner
from cmpbench.types import CmpbenchError

pytestmark = pytest.mark.usefixtures("one_torch_thread")
POLE, SOUTH = np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, -1.0])


@pytest.fixture(scope="module")
def sphere_oracle():
    planner = make_planner("cntfields-oracle", n_samples=4000)
    planner.setup(make_scenario("sphere-v1"), seed=0)
    return planner


def test_graph_is_one_component_of_valid_chords(sphere_oracle):
    graph = sphere_oracle.graph
    i, j, w = graph.edges
    n = len(graph.nodes)
    assert connected_components(csr_matrix((w, (i, j)), shape=(n, n)), directed=False)[0] == 1
    info = sphere_oracle.graph_info
    assert info["nodes"] + info["nodes_dropped"] == info["nodes_sampled"] == 4000 and graph.n_edges > 4000 * 5
    mid = 0.5 * (graph.nodes[i] + graph.nodes[j])
    assert graph.scenario.is_valid(mid).all()
    length = np.linalg.norm(graph.nodes[i] - graph.nodes[j], axis=1)
    assert (w >= length - 1e-12).all()       # slowness 1/S* >= 1: a chord never takes less than its length


def test_travel_time_matches_the_geodesic_where_speed_is_one(sphere_oracle):
    """Two points on the northern cap, far from the band (S* = 1 along the arc): graph time is
    the great-circle angle within graph discretisation error (a few %), never below it by more
    than chord shortening (chords are shorter than arcs by < 0.1 % at this spacing); the spine
    runs from one point to the other on the sphere."""
    a = np.array([np.sin(0.3), 0.0, np.cos(0.3)])
    b = np.array([0.0, np.sin(0.6), np.cos(0.6)])
    geodesic = np.arccos(a @ b)
    spine, info = sphere_oracle.graph.spine(a, b, sphere_oracle.attach, sphere_oracle._edge_path)
    assert 0.999 * geodesic <= info["graph_time"] <= 1.08 * geodesic
    assert np.array_equal(spine[0], a) and np.array_equal(spine[-1], b)
    assert np.abs(np.linalg.norm(spine, axis=1) - 1).max() < 1e-8     # interior points projected


def test_an_edge_the_check_refuses_is_searched_around(sphere_oracle):
    """Refuse the first edge the search asks about: the lazy search removes it and finds the next
    best path, which takes no less time."""
    a = np.array([np.sin(0.3), 0.0, np.cos(0.3)])
    b = np.array([0.0, np.sin(0.6), np.cos(0.6)])
    graph = sphere_oracle.graph
    _, best = graph.spine(a, b, sphere_oracle.attach, sphere_oracle._edge_path)
    refused = []

    def check(p, q):
        if not refused:
            refused.append((p.copy(), q.copy()))
            return None
        return sphere_oracle._edge_path(p, q)

    spine, info = graph.spine(a, b, sphere_oracle.attach, check)
    assert info["edges_removed"] == 1 and info["searches"] == 2
    assert info["graph_time"] >= best["graph_time"] - 1e-12 and spine is not None


def test_pole_to_pole_goes_through_the_gap(sphere_oracle):
    """The band blocks every meridian but those of the gap: the oracle's path is valid and about
    π long (exact answer: π through the gap); the loop without a field stays at the poles."""
    sphere = sphere_oracle.scenario
    query = Query("poles", POLE, SOUTH)
    res = sphere_oracle.solve(query, Budget(time_s=30.0))
    v = validate(sphere, query, res.waypoints, res.claimed_solved)
    assert v.status == "success", (v.reason, res.extras)
    assert np.pi <= v.length < 1.1 * np.pi
    assert np.pi <= res.extras["graph_time"] < 1.15 * np.pi and res.extras["graph_connected"]
    baseline = make_planner("euclid-tangent")
    baseline.setup(sphere, seed=0)
    assert baseline.solve(query, Budget(time_s=5.0)).extras["failure_kind"] == "stall"


def test_bad_parameters_are_named():
    with pytest.raises(CmpbenchError, match="sag must be > 0"):
        make_planner("cntfields-oracle", sag=0)
    with pytest.raises(CmpbenchError, match="clearance_target must be > 0"):
        make_planner("cntfields-oracle", clearance_target=-0.01)


def test_conformance():
    check_planner(make_planner("cntfields-oracle", n_samples=2000, max_iterations=60), "sphere-v1")


def test_components_the_nearest_neighbours_leave_apart_are_bridged():
    """Two dense clusters on the sphere 0.3 rad apart, farther than any node's 12 nearest
    neighbours reach: the k-NN graph has two components, the bridge joins them by a usable chord."""
    from cmpbench.planners.cntfields.oracle import SampleGraph

    scenario, rng = make_scenario("sphere-v1"), np.random.default_rng(0)

    def cluster(centre, n=200):
        q = centre + 0.02 * rng.uniform(-1, 1, size=(n, 3))
        return q / np.linalg.norm(q, axis=1, keepdims=True)

    north = np.array([0.0, 0.6, 0.8])
    tilted = np.array([0.0, np.sin(np.arccos(0.8) + 0.3), np.cos(np.arccos(0.8) + 0.3)])
    nodes = np.concatenate([cluster(north), cluster(tilted)])
    graph = SampleGraph(scenario, nodes, neighbours=12, sag=0.05, speed=lambda q: np.ones(len(q)))
    assert graph.info["components_sampled"] == 2 and graph.info["bridges"] == 3      # BRIDGES_PER_COMPONENT
    assert graph.info["nodes"] == 400 and graph.info["nodes_dropped"] == 0


def test_a_component_no_chord_joins_is_joined_by_a_planned_path():
    """Where the edge check refuses every bridging chord, the component is joined by the
    planner's path between its nearest nodes, whose interior waypoints become a chain of nodes."""
    from cmpbench.planners.cntfields.oracle import SampleGraph

    scenario, rng = make_scenario("sphere-v1"), np.random.default_rng(0)

    def cluster(centre, n=200):
        q = centre + 0.02 * rng.uniform(-1, 1, size=(n, 3))
        return q / np.linalg.norm(q, axis=1, keepdims=True)

    def arc(a, b):
        q = np.linspace(a, b, 7)
        return q / np.linalg.norm(q, axis=1, keepdims=True)

    north = np.array([0.0, 0.6, 0.8])
    tilted = np.array([0.0, np.sin(np.arccos(0.8) + 0.3), np.cos(np.arccos(0.8) + 0.3)])
    nodes = np.concatenate([cluster(north), cluster(tilted)])
    graph = SampleGraph(scenario, nodes, neighbours=12, sag=0.05, speed=lambda q: np.ones(len(q)),
                        edge_path=lambda a, b: None, connect=arc)
    info = graph.info
    assert info["bridges"] == 0 and info["planned_bridges"] == 1 and info["nodes_on_planned_bridges"] == 5
    assert info["nodes"] == 405 and info["nodes_dropped"] == 0
    refused = SampleGraph(scenario, nodes, neighbours=12, sag=0.05, speed=lambda q: np.ones(len(q)),
                          edge_path=lambda a, b: None, connect=lambda a, b: None)
    assert refused.info["nodes"] == 200 and refused.info["planned_bridges"] == 0
