"""The Ray executor gives the same rows as the local one for deterministic planners."""
import pandas as pd
import pytest

from cmpbench.execution import RayExecutor, run_suite
from cmpbench.suite import parse_suite

ray = pytest.importorskip("ray")
SAME = ["config", "scenario", "query_id", "repetition", "seed", "status", "reason", "length", "margin", "max_margin",
        "n_waypoints"]


def test_ray_rows_equal_local_rows(tmp_path):
    # a budget far above these planners' milliseconds: a loaded machine must not turn a row into a timeout
    suite = parse_suite({"name": "ray", "max_queries": 6, "budget_s": 60, "scenarios": ["sphere-v1"],
                         "planners": ["great-circle", {"id": "straight-projection", "repetitions": 2}]})
    run_suite(suite, tmp_path / "local", progress=False)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        run_suite(suite, tmp_path / "ray", executor=RayExecutor(), progress=False)
    finally:
        ray.shutdown()
    local, remote = (pd.read_csv(tmp_path / d / "runs.csv", keep_default_na=False)[SAME]
                     .sort_values(["config", "query_id", "repetition"]).reset_index(drop=True) for d in ("local", "ray"))
    assert len(local) == 18
    pd.testing.assert_frame_equal(local, remote)
