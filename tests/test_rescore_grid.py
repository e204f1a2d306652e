"""The waypoint grid and the grid-delta archive: the runner judges the path it stores, and the
archive gives that path back bit for bit."""
import json

import numpy as np
import pandas as pd
import pytest

from cmpbench import make_scenario, validate
from cmpbench.execution import run_suite
from cmpbench.grid import BITS, grid_step, snap
from cmpbench.rescore import FORMAT, read_paths_archive, rescore, write_paths_archive, write_scenario_archive
from cmpbench.results import read_paths
from cmpbench.suite import parse_suite

BOUNDS = np.array([[-np.pi, np.pi], [0.0, 3.0], [-6.0, 6.0]])


def bits(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def test_the_step_is_a_power_of_two_between_the_half_and_the_whole_of_2_to_minus_bits_of_the_box():
    step, width = grid_step(BOUNDS), BOUNDS[:, 1] - BOUNDS[:, 0]
    assert np.all(np.frexp(step)[0] == 0.5)                                  # powers of two
    assert np.all((step > 2.0 ** -(BITS + 1) * width) & (step <= 2.0 ** -BITS * width))


def test_snapping_moves_a_waypoint_by_at_most_half_a_step_onto_the_grid_and_keeps_it_in_bounds():
    rng = np.random.default_rng(0)
    wp = rng.uniform(BOUNDS[:, 0], BOUNDS[:, 1], size=(500, 3))
    wp[0], wp[-1] = BOUNDS[:, 0], BOUNDS[:, 1]                               # ±π is not on the grid
    step, q = grid_step(BOUNDS), snap(wp, BOUNDS)
    near_a_bound = np.minimum(wp - BOUNDS[:, 0], BOUNDS[:, 1] - wp) < step / 2
    assert np.all(np.abs(q - wp) <= np.where(near_a_bound, step, step / 2)) and np.any(q != wp)
    assert near_a_bound[0, 0] and q[0, 0] > wp[0, 0] and q[-1, 0] < wp[-1, 0]   # -π and π move inside
    assert np.all(q / step == np.rint(q / step))                             # multiples of the step
    assert np.all((q >= BOUNDS[:, 0]) & (q <= BOUNDS[:, 1]))
    assert np.array_equal(bits(snap(q, BOUNDS)), bits(q))                    # idempotent
    for off in (np.full((3, 3), np.nan), np.zeros((3, 2)), np.zeros(3), None):
        assert snap(off, BOUNDS) is off                                      # judged as returned
    assert snap(wp, np.array([[0.0, np.inf]] * 3)) is wp                     # no grid without bounds


def test_snapped_paths_round_trip_through_the_archive_bit_for_bit(tmp_path):
    rng = np.random.default_rng(1)
    paths = {("p", "s", "test", str(i), "0"): snap(np.cumsum(rng.normal(scale=0.01, size=(n, 3)), axis=0), BOUNDS)
             for i, n in enumerate([2, 1, 0, 300, 57])}
    paths[("p", "s", "test", "far", "0")] = snap(np.array([[1e6, -1e6, 5.0], [0.0, 0.0, 0.0]]), BOUNDS)
    paths[("p", "s", "test", "nan", "0")] = np.array([[0.0, np.nan, 1.0], [1.0, 2.0, 3.0]])      # kept raw
    paths[("p", "s", "test", "off-grid", "0")] = np.array([[0.1, 0.2, 0.3], [-0.0, 0.5, 0.7]])   # kept raw
    (tmp_path / "paths").mkdir()
    write_scenario_archive(paths, BOUNDS, tmp_path / "paths" / "s.npz")
    back = read_paths_archive(tmp_path)
    assert back.keys() == paths.keys()
    for key, wp in paths.items():
        assert back[key].shape == wp.shape and np.array_equal(bits(back[key]), bits(wp)), key
    with np.load(tmp_path / "paths" / "s.npz") as data:
        assert str(data["format"]) == FORMAT and (data["orders"] == -1).all(axis=1).sum() == 2


def test_the_reader_decodes_a_hand_built_archive_of_each_format(tmp_path):
    (tmp_path / "paths").mkdir()
    # Grid deltas, step (0.5, 0.25): path A has indices [[2, 4], [3, 4], [5, 4]], coordinate 0 as
    # first differences (2, 1, 2), coordinate 1 as second differences (4, 0, 0); zigzag doubles
    # them. Path B is raw.
    np.savez(tmp_path / "paths" / "new.npz", format=np.array(FORMAT),
             keys=np.array([json.dumps(["a", "new", "test", "A", "0"]), json.dumps(["a", "new", "test", "B", "0"])]),
             shapes=np.array(["[3, 2]", "[2, 2]"]), step=np.array([0.5, 0.25]),
             orders=np.array([[1, 2], [-1, -1]], dtype=np.int8),
             planes=np.array([[4, 2, 4, 8, 0, 0]], dtype=np.uint8), raw=np.array([0.1, 0.2, 0.3, 0.4]))
    # Before the grid: the 8 byte planes of the float64 values.
    old = np.array([[1.0, -2.5], [0.1, 3.0]])
    np.savez(tmp_path / "paths" / "old.npz", keys=np.array([json.dumps(["a", "old", "test", "C", "0"])]),
             shapes=np.array([[2, 2]]), planes=old.ravel().view(np.uint8).reshape(-1, 8).T.copy())
    got = read_paths_archive(tmp_path)
    assert got[("a", "new", "test", "A", "0")].tolist() == [[1.0, 1.0], [1.5, 1.0], [2.5, 1.0]]
    assert got[("a", "new", "test", "B", "0")].tolist() == [[0.1, 0.2], [0.3, 0.4]]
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
        assert np.array_equal(bits(snap(wp, sphere.bounds)), bits(wp))        # stored on the grid
        verdict = validate(sphere, queries[row["query_id"]], wp)
        assert (verdict.status, verdict.length, verdict.margin, verdict.max_margin) == \
            (row["status"], float(row["length"]), float(row["margin"]), float(row["max_margin"]))


def test_a_published_archive_re_judges_every_row_of_a_run(run, tmp_path):
    write_paths_archive(run, tmp_path / "paths")
    (tmp_path / "runs.csv").write_bytes((run / "runs.csv").read_bytes())
    original, restored = read_paths(run), read_paths_archive(tmp_path)
    assert original.keys() == restored.keys()
    assert all(np.array_equal(bits(original[k]), bits(restored[k])) for k in original)
    with np.load(next((tmp_path / "paths").glob("*.npz"))) as data:
        assert (data["orders"] > 0).all()                                     # nothing fell back to raw
    report = rescore(tmp_path)
    assert report["n"] == report["same"] == len(original) and report["missing"] == 0
