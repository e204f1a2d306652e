"""sphere-v1 and its two planners: exact answers where geometry gives them."""
import numpy as np

from cmpbench import Budget, make_planner, validate


def test_great_circle_is_exact_pole_to_pole_and_solves_every_query(sphere):
    planner = make_planner("great-circle")
    planner.setup(sphere, seed=0)
    verdicts = {q.id: validate(sphere, q, planner.solve(q, Budget(5)).waypoints) for q in sphere.queries("test")}
    assert all(v.status == "success" for v in verdicts.values())
    # the lattice via point lies within its spacing of the optimal route through the gap
    assert abs(verdicts["pole-to-pole"].length - np.pi) < 1e-3


def test_straight_projection_fails_where_the_band_is_in_the_way(sphere):
    planner = make_planner("straight-projection")
    planner.setup(sphere, seed=0)
    results = [(q, planner.solve(q, Budget(5))) for q in sphere.queries("test")]
    statuses = [validate(sphere, q, r.waypoints, r.claimed_solved).status for q, r in results]
    assert statuses[0] == "no_solution"          # antipodal: the chord passes through the centre
    assert "invalid_path" in statuses and "success" in statuses
