"""The oracle field (graph geodesics under the eq. 7–8 speed, planned with the eq. 14 loop):
its graph, its travel times against exact geodesics on the sphere, and that it routes
around an obstacle where the loop with no field cannot."""
import numpy as np
import pytest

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
    assert sphere_oracle.graph_info["components"] == 1 and graph.n_edges > 4000 * 5
    i, j, w = graph.edges
    mid = 0.5 * (graph.nodes[i] + graph.nodes[j])
    assert graph.scenario.is_valid(mid).all()
    length = np.linalg.norm(graph.nodes[i] - graph.nodes[j], axis=1)
    assert (w >= length - 1e-12).all()       # slowness 1/S* >= 1: a chord never takes less than its length


def test_travel_time_matches_the_geodesic_where_speed_is_one(sphere_oracle):
    """Two points on the northern cap, far from the band (S* = 1 along the arc): graph time is
    the great-circle angle within graph discretisation error (a few %), never below it by more
    than chord shortening (chords are shorter than arcs by < 0.1 % at this spacing)."""
    a = np.array([np.sin(0.3), 0.0, np.cos(0.3)])
    b = np.array([0.0, np.sin(0.6), np.cos(0.6)])
    geodesic = np.arccos(a @ b)
    t = sphere_oracle._value_at(a, sphere_oracle.graph.distances_from(b, sphere_oracle.attach))
    assert 0.999 * geodesic <= t <= 1.08 * geodesic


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
    with pytest.raises(CmpbenchError, match="softness must be > 0"):
        make_planner("cntfields-oracle", softness=0)


def test_conformance():
    check_planner(make_planner("cntfields-oracle", n_samples=2000, max_iterations=60), "sphere-v1")
