"""Reference shortest lengths against closed forms and against the heat method's known error."""
import numpy as np
import potpourri3d as pp3d
import pytest

from cmpbench import references as refs
from cmpbench.registry import make_scenario


def test_great_circle_closed_form():
    assert refs.great_circle_length(np.array([0, 0, 1.0]), np.array([0, 0, -1.0])) == pytest.approx(np.pi)
    assert refs.great_circle_length(np.array([1.0, 0, 0]), np.array([0, 1.0, 0])) == pytest.approx(np.pi / 2)


def test_the_sphere_graph_search_recovers_the_great_circle_where_the_band_is_not_in_the_way():
    sc = make_scenario("sphere-v1")
    graph = refs.sphere_graph(sc)
    a, b = np.array([0.6, 0.0, 0.8]), np.array([0.0, 0.6, 0.8])          # both above the band
    path = refs.shorten_path(sc, graph.route(a, b), graph.project, refs.SPHERE_SPACINGS)
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    # chords at 0.01 rad fall short of the arc by h²/24 relative, 4e-6
    assert length == pytest.approx(refs.great_circle_length(a, b), rel=1e-5)
    # through the band it must detour to the gap: longer than the (blocked) great circle
    c = np.array([0.0, 0.6, -0.8])
    detour = refs.shorten_path(sc, graph.route(a, c), graph.project, refs.SPHERE_SPACINGS)
    assert sc.is_valid(detour).all()
    assert np.linalg.norm(np.diff(detour, axis=0), axis=1).sum() > refs.great_circle_length(a, c) + 0.05


def test_exact_mesh_geodesic_against_the_heat_method_and_the_bounds():
    sc = make_scenario("bunny-v1")
    geo = refs.MeshGeodesic(sc.vertices, sc.faces, lambda q: sc.mesh.closest(q)[1])
    solver = pp3d.MeshHeatMethodDistanceSolver(sc.vertices, sc.faces)
    rng = np.random.default_rng(0)
    for source, target in rng.integers(len(sc.vertices), size=(3, 2)):
        a, b = sc.vertices[source], sc.vertices[target]
        # a vertex lies on several faces; nudge it into one so that it is a face's interior point
        face = int(sc.mesh.closest(a[None])[1][0])
        a = 0.999 * a + 0.001 * sc.vertices[sc.faces[face]].mean(axis=0)
        exact = geo.distance(a, b)
        heat = float(solver.compute_distance(int(source))[target])
        assert np.linalg.norm(a - b) <= exact <= geo.upper_bound(a, b) + 1e-12
        # the heat method (t = mean edge length²) is within a few percent on a mesh this fine
        assert heat == pytest.approx(exact, rel=0.05, abs=2e-3)
