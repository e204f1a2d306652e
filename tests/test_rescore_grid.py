"""The waypoint grid and the grid-delta archive: the runner judges the path it stores, and the
archive gives that path back bit for bit."""
import json

import numpy as np
import pandas as pd
import pytest

from cmpbench import Budget, make_planner, make_scenario, validate
from cmpbench.execution import run_suite
from cmpbench.grid import COARSE_BITS, MARGIN_BITS, grid_step, judged_scale, snap
from cmpbench.rescore import FORMAT, read_paths_archive, rescore, write_paths_archive, write_scenario_archive
from cmpbench.results import read_paths
from cmpbench.validator import judge_on_grid
from cmpbench.suite import parse_suite


class Box:
    """The attributes the grid reads, for a 3-D box with a bound (±π) that is not a grid point."""
    id, dim = "box", 3
    bounds = np.array([[-np.pi, np.pi], [0.0, 3.0], [-6.0, 6.0]])
    tolerance, goal_radius, resolution = 0.02, 0.05, 0.01


BOX = Box()


def bits(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def test_the_step_is_the_largest_power_of_two_within_the_margin_of_the_finest_judged_length():
    step = grid_step(BOX)
    assert judged_scale(BOX) == 0.01 and np.all(step == step[0]) and np.frexp(step[0])[0] == 0.5
    reach = np.sqrt(BOX.dim) * step[0]                      # the farthest a snapped state moves
    assert reach <= 2.0 ** -MARGIN_BITS * 0.01 < 2 * reach  # within the margin, and no power of two coarser is


def test_snapping_moves_a_state_by_at_most_the_margin_onto_the_grid_and_keeps_it_in_bounds():
    rng = np.random.default_rng(0)
    bounds = BOX.bounds
    wp = rng.uniform(bounds[:, 0], bounds[:, 1], size=(500, 3))
    wp[0], wp[-1] = bounds[:, 0], bounds[:, 1]                               # ±π is not on the grid
    step, q = grid_step(BOX), snap(wp, BOX)
    near_a_bound = np.minimum(wp - bounds[:, 0], bounds[:, 1] - wp) < step / 2
    assert np.all(np.abs(q - wp) <= np.where(near_a_bound, step, step / 2)) and np.any(q != wp)
    assert np.linalg.norm(q - wp, axis=1).max() <= 2.0 ** -MARGIN_BITS * judged_scale(BOX)
    assert near_a_bound[0, 0] and q[0, 0] > wp[0, 0] and q[-1, 0] < wp[-1, 0]   # -π and π move inside
    assert np.all(q / step == np.rint(q / step))                             # multiples of the step
    assert np.all((q >= bounds[:, 0]) & (q <= bounds[:, 1]))
    assert np.array_equal(bits(snap(q, BOX)), bits(q))                       # idempotent
    for off in (np.full((3, 3), np.nan), np.zeros((3, 2)), np.zeros(3), None):
        assert snap(off, BOX) is off                                         # judged as returned


def test_a_scenario_without_finite_bounds_still_has_a_grid():
    unbounded = Box()
    unbounded.bounds = np.array([[-np.inf, np.inf]] * 3)
    wp = np.array([[0.1, 0.2, 0.3], [1e3, -1e3, 0.5]])
    q = snap(wp, unbounded)
    assert np.all(q / grid_step(unbounded) == np.rint(q / grid_step(unbounded))) and np.abs(q - wp).max() < 1e-5


def test_snapped_paths_round_trip_through_the_archive_bit_for_bit(tmp_path):
    rng = np.random.default_rng(1)
    paths = {("p", "s", "test", str(i), "0"): snap(np.cumsum(rng.normal(scale=0.01, size=(n, 3)), axis=0), BOX)
             for i, n in enumerate([2, 1, 0, 300, 57])}
    paths[("p", "s", "test", "far", "0")] = snap(np.array([[1e6, -1e6, 5.0], [0.0, 0.0, 0.0]]), BOX)
    coarse = snap(np.cumsum(rng.normal(scale=0.01, size=(80, 3)), axis=0), BOX, COARSE_BITS)
    coarse[:, 1] = 0.0                                                        # a column of zeros: shift 0
    paths[("p", "s", "test", "coarse", "0")] = coarse
    paths[("p", "s", "test", "nan", "0")] = np.array([[0.0, np.nan, 1.0], [1.0, 2.0, 3.0]])      # kept raw
    paths[("p", "s", "test", "off-grid", "0")] = np.array([[0.1, 0.2, 0.3], [-0.0, 0.5, 0.7]])   # kept raw
    (tmp_path / "paths").mkdir()
    write_scenario_archive(paths, BOX, tmp_path / "paths" / "s.npz")
    back = read_paths_archive(tmp_path)
    assert back.keys() == paths.keys()
    for key, wp in paths.items():
        assert back[key].shape == wp.shape and np.array_equal(bits(back[key]), bits(wp)), key
    with np.load(tmp_path / "paths" / "s.npz") as data:
        assert str(data["format"]) == FORMAT and (data["orders"] == -1).all(axis=1).sum() == 2
        row = sorted(paths).index(("p", "s", "test", "coarse", "0"))        # stored as indices of its own grid
        assert data["shifts"][row].tolist() == [MARGIN_BITS - COARSE_BITS, 0, MARGIN_BITS - COARSE_BITS]
    first = (tmp_path / "paths" / "s.npz").read_bytes()
    write_scenario_archive(paths, BOX, tmp_path / "again.npz")                # no dates: the same bytes
    assert (tmp_path / "again.npz").read_bytes() == first


def test_the_reader_decodes_a_hand_built_archive_of_each_format(tmp_path):
    (tmp_path / "paths").mkdir()
    # Grid deltas, step (0.5, 0.25): path A has indices [[2, 4], [3, 4], [5, 4]], coordinate 0 as
    # first differences (2, 1, 2), coordinate 1 as second differences (4, 0, 0); zigzag doubles
    # them. Path B is raw.
    np.savez(tmp_path / "paths" / "v1.npz", format=np.array("cmpbench-grid-deltas/1"),
             keys=np.array([json.dumps(["a", "new", "test", "A", "0"]), json.dumps(["a", "new", "test", "B", "0"])]),
             shapes=np.array(["[3, 2]", "[2, 2]"]), step=np.array([0.5, 0.25]),
             orders=np.array([[1, 2], [-1, -1]], dtype=np.int8),
             planes=np.array([[4, 2, 4, 8, 0, 0]], dtype=np.uint8), raw=np.array([0.1, 0.2, 0.3, 0.4]))
    # Format 2 adds shifts: path D has indices [[4, 8], [6, 8]] = [[2, 1], [3, 1]] * 2**(1, 3), both
    # coordinates as first differences, (2, 1) and (1, 0), zigzag-coded (4, 2) and (2, 0).
    np.savez(tmp_path / "paths" / "v2.npz", format=np.array(FORMAT),
             keys=np.array([json.dumps(["a", "v2", "test", "D", "0"])]), shapes=np.array(["[2, 2]"]),
             step=np.array([0.5, 0.25]), orders=np.array([[1, 1]], dtype=np.int8),
             shifts=np.array([[1, 3]], dtype=np.int8), planes=np.array([[4, 2, 2, 0]], dtype=np.uint8),
             raw=np.zeros(0))
    # Before the grid: the 8 byte planes of the float64 values.
    old = np.array([[1.0, -2.5], [0.1, 3.0]])
    np.savez(tmp_path / "paths" / "old.npz", keys=np.array([json.dumps(["a", "old", "test", "C", "0"])]),
             shapes=np.array([[2, 2]]), planes=old.ravel().view(np.uint8).reshape(-1, 8).T.copy())
    got = read_paths_archive(tmp_path)
    assert got[("a", "new", "test", "A", "0")].tolist() == [[1.0, 1.0], [1.5, 1.0], [2.5, 1.0]]
    assert got[("a", "new", "test", "B", "0")].tolist() == [[0.1, 0.2], [0.3, 0.4]]
    assert got[("a", "v2", "test", "D", "0")].tolist() == [[2.0, 2.0], [3.0, 2.0]]
    assert got[("a", "old", "test", "C", "0")].tolist() == old.tolist()


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("grid-run")
    suite = parse_suite({"name": "grid", "max_queries": 4, "budget_s": 5, "scenarios": ["sphere-v1"],
                         "planners": ["great-circle", "straight-projection"]})
    run_suite(suite, out, progress=False)
    return out


def test_the_runner_judges_exactly_the_path_it_stores(run, sphere):
    runs = pd.read_csv(run / "runs.csv", dtype={"query_id": str}, keep_default_na=False)
    paths = read_paths(run)
    queries = {q.id: q for q in sphere.queries("test")}
    planned = runs[runs["status"].isin(["success", "invalid_path"])]
    assert len(planned) == len(paths) > 0 and {"success", "invalid_path"} <= set(planned["status"])
    for row in planned.to_dict("records"):
        wp = paths[tuple(str(row[c]) for c in ("config", "scenario", "split", "query_id", "repetition"))]
        assert np.array_equal(bits(snap(wp, sphere)), bits(wp))               # stored on the grid
        if row["status"] == "success":                                        # the coarse one: judged there first
            assert np.array_equal(bits(snap(wp, sphere, COARSE_BITS)), bits(wp))
        verdict = validate(sphere, queries[row["query_id"]], wp)
        assert (verdict.status, verdict.length, verdict.margin, verdict.max_margin) == \
            (row["status"], float(row["length"]), float(row["margin"]), float(row["max_margin"]))


def test_a_path_the_judge_refuses_on_the_coarse_grid_is_judged_again_on_the_fine_one(sphere):
    """A path ending just inside the goal radius, where the coarse grid's move takes it out and
    the fine grid's does not: the runner stores the fine path, and its success."""
    query = sphere.queries("test")[0]
    planner = make_planner("great-circle")
    planner.setup(sphere, seed=0)
    path = planner.solve(query, Budget(time_s=5)).waypoints
    coarse_step, rng = grid_step(sphere, COARSE_BITS), np.random.default_rng(0)
    for _ in range(500):                      # an end the coarse snap moves past goal_radius
        u = sphere.tangent_projection(query.goal[None], rng.normal(size=(1, 3)))[0]     # along the manifold
        end = query.goal + (sphere.goal_radius - 0.05 * coarse_step[0]) * u / np.linalg.norm(u)
        if np.linalg.norm(snap(end[None], sphere, COARSE_BITS)[0] - query.goal) > sphere.goal_radius:
            break
    path[-1] = end
    stored, verdict = judge_on_grid(sphere, query, path)
    coarse_verdict = validate(sphere, query, snap(path, sphere, COARSE_BITS))
    assert coarse_verdict.status == "invalid_path" and "goal_radius" in coarse_verdict.reason
    assert verdict.status == "success" and np.array_equal(bits(stored), bits(snap(path, sphere)))
    kept, good = judge_on_grid(sphere, query, path[:-1])          # the same path without that end: coarse
    assert good.status == "success" and np.array_equal(bits(kept), bits(snap(path[:-1], sphere, COARSE_BITS)))


def test_a_published_archive_re_judges_every_row_of_a_run(run, tmp_path):
    write_paths_archive(run, tmp_path / "paths")
    (tmp_path / "runs.csv").write_bytes((run / "runs.csv").read_bytes())
    original, restored = read_paths(run), read_paths_archive(tmp_path)
    assert original.keys() == restored.keys()
    assert all(np.array_equal(bits(original[k]), bits(restored[k])) for k in original)
    files = sorted((tmp_path / "paths").rglob("*.npz"))                       # one per scenario and configuration
    assert [f.relative_to(tmp_path / "paths").as_posix() for f in files] == \
        ["sphere-v1/great-circle.npz", "sphere-v1/straight-projection.npz"]
    for file in files:
        with np.load(file) as data:
            assert (data["orders"] > 0).all()                                 # nothing fell back to raw
    report = rescore(tmp_path)
    assert report["n"] == report["same"] == len(original) and report["missing"] == 0
