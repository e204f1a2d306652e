"""The runner: hard timeouts, crashes, kill-and-resume, and refusing bad suite files."""
import csv
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from cmpbench.registry import planners
from cmpbench.execution import run_suite
from cmpbench.suite import parse_suite

HERE = Path(__file__).resolve().parent
REPO = HERE.parent

for cls in ("SleepPlanner", "AbortPlanner", "RaisePlanner", "SlowPlanner"):
    pid = {"SleepPlanner": "test-sleep", "AbortPlanner": "test-abort", "RaisePlanner": "test-raise",
           "SlowPlanner": "test-slow"}[cls]
    if pid not in planners.ids():
        planners.register(pid, f"bench_test_planners:{cls}")


def rows(out):
    with open(Path(out) / "runs.csv", newline="") as f:
        return list(csv.DictReader(f))


def suite(planner, max_queries=4, budget_s=0.5, **extra):
    return parse_suite({"name": "t", "budget_s": budget_s, "max_queries": max_queries, "scenarios": ["sphere-v1"],
                        "planners": [planner], **extra})


def test_sleeping_planner_times_out_and_the_next_query_still_runs(tmp_path):
    run_suite(suite({"id": "test-sleep", "params": {"on": ["test-1"]}}), tmp_path, progress=False)
    by_query = {r["query_id"]: r for r in rows(tmp_path)}
    assert by_query["test-1"]["status"] == "timeout"
    assert by_query["test-2"]["status"] == "success"   # after the kill, the shard restarted
    assert by_query["pole-to-pole"]["status"] != "timeout"
    assert by_query["test-1"]["worker_pid"] != by_query["test-2"]["worker_pid"]


def test_aborting_planner_is_a_crash_row_and_the_batch_goes_on(tmp_path):
    run_suite(suite({"id": "test-abort", "params": {"on": ["test-1"]}}, budget_s=5), tmp_path, progress=False)
    by_query = {r["query_id"]: r for r in rows(tmp_path)}
    assert by_query["test-1"]["status"] == "crash" and "SIGABRT" in by_query["test-1"]["reason"]
    assert by_query["test-2"]["status"] == "success"


def test_setup_failure_gives_one_crash_row_per_query(tmp_path):
    run_suite(suite({"id": "test-raise"}, budget_s=5), tmp_path, progress=False)
    got = rows(tmp_path)
    assert len(got) == 4 and all(r["status"] == "crash" and "model file is corrupt" in r["reason"] for r in got)


def test_unsupported_scenario_gives_skipped_rows_with_the_reason(tmp_path):
    run_suite(parse_suite({"name": "t", "max_queries": 2, "scenarios": ["bunny-v1"], "planners": ["great-circle"]}),
              tmp_path, progress=False)
    got = rows(tmp_path)
    assert len(got) == 2 and all(r["status"] == "skipped" and "sphere" in r["reason"] for r in got)


def _entry_point_dir(tmp_path):
    """A fake installed distribution whose entry point registers the slow test planner: this
    also exercises the `cmpbench.planners` entry-point group a third-party package would use."""
    site = tmp_path / "site"
    dist = site / "cmpbench_testplanners-0.0.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: cmpbench-testplanners\nVersion: 0.0\n")
    (dist / "entry_points.txt").write_text("[cmpbench.planners]\ntest-slow-ep = bench_test_planners:SlowPlanner\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), str(HERE), str(REPO)]))
    return env


def test_sigkill_in_the_middle_then_resume_gives_exactly_one_row_per_key(tmp_path):
    env = _entry_point_dir(tmp_path)
    suite_file = tmp_path / "kill.yaml"
    suite_file.write_text(textwrap.dedent("""
        name: kill
        budget_s: 5
        max_queries: 12
        scenarios: [sphere-v1]
        planners:
          - id: test-slow-ep
            params: {delay_s: 0.25}
            repetitions: 2
    """))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "cmpbench", "run", str(suite_file), "--out", str(out)]
    proc = subprocess.Popen(cmd, env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline:
        if (out / "runs.csv").exists() and len(rows(out)) >= 5:
            break
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    partial = len(rows(out))
    assert 5 <= partial < 24
    done = subprocess.run(cmd + ["--resume"], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    keys = [(r["config"], r["query_id"], r["repetition"]) for r in rows(out)]
    assert len(keys) == 24 and len(set(keys)) == 24
    assert all(r["status"] in ("success", "invalid_path") for r in rows(out)), {(r["status"], r["reason"]) for r in rows(out)}


@pytest.mark.parametrize("content, field", [
    ("name: x\nscenarios: [sphere-v1]\nplanners: [{id: great-circle, grid: {step: 0.1}}]\n", "planners[0].grid"),
    ("name: x\nscenarios: [sphere-v1]\nplanners: [great-circel]\n", "planners[0].id"),
    ("name: x\nscenarios: [spehre-v1]\nplanners: [great-circle]\n", "scenarios[0]"),
    ("name: x\nbudget_s: -1\nscenarios: [sphere-v1]\nplanners: [great-circle]\n", "suite field budget_s:"),
    ("name: x\nscenarios: [sphere-v1]\nplanners: [great-circle]\ntimeout: 3\n", "timeout"),
    ("name: x\nscenarios: [sphere-v1\n", "not valid YAML"),
])
def test_bad_suite_exits_2_with_one_line_naming_the_field_and_writes_nothing(tmp_path, content, field):
    suite_file = tmp_path / "bad.yaml"
    suite_file.write_text(content)
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "cmpbench", "run", str(suite_file), "--out", str(out)],
                          capture_output=True, text=True, cwd=REPO, timeout=120)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], done.stderr
    assert not out.exists()


def test_unknown_planner_id_suggests_the_close_one(tmp_path):
    suite_file = tmp_path / "bad.yaml"
    suite_file.write_text("name: x\nscenarios: [sphere-v1]\nplanners: [ompl-rrtconect]\n")
    done = subprocess.run([sys.executable, "-m", "cmpbench", "run", str(suite_file), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, cwd=REPO, timeout=120)
    assert done.returncode == 2 and "did you mean 'ompl-rrtconnect'" in done.stderr


def test_existing_results_are_not_overwritten_without_resume(tmp_path):
    run_suite(suite({"id": "great-circle"}, max_queries=1, budget_s=5), tmp_path, progress=False)
    from cmpbench.types import CmpbenchError

    with pytest.raises(CmpbenchError, match="--resume"):
        run_suite(suite({"id": "great-circle"}, max_queries=1, budget_s=5), tmp_path, progress=False)


def test_seeds_are_shared_across_planners_and_distinct_across_repetitions():
    s = parse_suite({"name": "t", "scenarios": ["sphere-v1"], "planners": [
        {"id": "great-circle", "repetitions": 2}, {"id": "straight-projection", "repetitions": 2}]})
    seeds = {(sh.config.planner_id, sh.repetition): sh.seed for sh in s.shards}
    assert seeds[("great-circle", 0)] == seeds[("straight-projection", 0)]
    assert seeds[("great-circle", 0)] != seeds[("great-circle", 1)]


def test_resume_refuses_rows_planned_on_other_query_files(tmp_path):
    import json

    run_suite(suite({"id": "great-circle"}, max_queries=1, budget_s=5), tmp_path, progress=False)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    manifest["batches"][0]["query_files"]["sphere-v1.json"] = "0" * 64
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    from cmpbench.types import CmpbenchError

    with pytest.raises(CmpbenchError, match="query file sphere-v1.json changed"):
        run_suite(suite({"id": "great-circle"}, max_queries=2, budget_s=5), tmp_path, resume=True, progress=False)
