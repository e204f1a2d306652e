"""The runner: hard timeouts, crashes, kill-and-resume, and refusing bad suite files."""
import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from cmpbench.registry import planners
from cmpbench.scenario import file_sha256
from cmpbench.execution import run_suite
from cmpbench.suite import parse_suite
from bench_test_planners import register_all
from test_cli import run_cli

HERE = Path(__file__).resolve().parent
REPO = HERE.parent

register_all()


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


def test_a_bug_in_setup_gives_one_crash_row_per_query(tmp_path):
    result = run_suite(suite({"id": "test-raise"}, budget_s=5), tmp_path, progress=False)
    got = rows(tmp_path)
    assert len(got) == 4 and all(r["status"] == "crash" and "model file is corrupt" in r["reason"] for r in got)
    assert [f.kind for _, f in result.setup_failures] == ["error"]


def test_unsupported_scenario_gives_skipped_rows_with_the_reason(tmp_path):
    run_suite(parse_suite({"name": "t", "max_queries": 2, "scenarios": ["bunny-v1"], "planners": ["great-circle"]}),
              tmp_path, progress=False)
    got = rows(tmp_path)
    assert len(got) == 2 and all(r["status"] == "skipped" and "sphere" in r["reason"] for r in got)


def test_a_solve_that_returns_a_bare_array_is_a_crash_row_naming_the_type_with_no_traceback(tmp_path, capfd):
    run_suite(suite({"id": "test-array"}, max_queries=2, budget_s=5), tmp_path, progress=False)
    got = rows(tmp_path)
    assert [r["status"] for r in got] == ["crash", "crash"] and all(r["time_s"] for r in got)
    assert got[0]["reason"].startswith("solve returned numpy.ndarray, not a cmpbench.PlanResult; return PlanResult(")
    assert "Traceback" not in capfd.readouterr().err


def test_the_planner_s_own_failure_reason_goes_into_reason(tmp_path):
    run_suite(suite({"id": "test-gives-up"}, max_queries=1, budget_s=5), tmp_path, progress=False)
    row = rows(tmp_path)[0]
    assert (row["status"], row["reason"]) == ("no_solution", "planner reported no solution: budget exhausted")
    assert json.loads(row["planner_extras"]) == {"reason": "budget exhausted", "iterations": 7}


def test_a_planner_that_moves_the_query_s_goal_is_judged_against_the_real_one(tmp_path):
    run_suite(suite({"id": "test-moves-goal"}, max_queries=2, budget_s=5), tmp_path, progress=False)
    assert all(r["status"] == "invalid_path" and "from the query's goal" in r["reason"] for r in rows(tmp_path))


def test_an_inapplicable_pair_is_skipped_and_the_run_exits_0(tmp_path, capsys):
    code, out, err = run_cli(capsys, "run", "--scenario", "sphere-v1", "--planner", "heat-method", "--planner",
                             "great-circle", "--max-queries", "2", "--out", tmp_path / "o")
    statuses = {(r["planner"], r["status"]) for r in rows(tmp_path / "o")}
    assert code == 0 and statuses == {("heat-method", "skipped"), ("great-circle", "success")}, (out, err)
    assert "failed to set up" not in err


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
    plugin = json.loads((out / "manifest.json").read_text())["batches"][-1]["entry_points"]["planners"]["test-slow-ep"]
    from cmpbench.provenance import source_digest

    assert plugin == {"target": "bench_test_planners:SlowPlanner", "distribution": "cmpbench-testplanners",
                      "version": "0.0", **source_digest("bench_test_planners")}
    assert plugin["source_files"] == 1 and len(plugin["source_sha256"]) == 64


@pytest.mark.parametrize("content, field", [
    ("name: x\nscenarios: [sphere-v1]\nplanners: [{id: great-circle, grid: {step: 0.1}}]\n", "planners[0].grid"),
    ("name: x\nscenarios: [sphere-v1]\nplanners: [great-circel]\n", "planners[0].id"),
    ("name: x\nscenarios: [spehre-v1]\nplanners: [great-circle]\n", "scenarios[0]"),
    ("name: x\nbudget_s: -1\nscenarios: [sphere-v1]\nplanners: [great-circle]\n", "suite field budget_s:"),
    ("name: x\nscenarios: [sphere-v1]\nplanners: [great-circle]\ntimeout: 3\n", "timeout"),
    ("name: x\nscenarios: [sphere-v1\n", "not valid YAML at line 3"),
    ("name: x\nscenarios: [sphere-v1]\nplanners: [{id: great-circle, params: {foo: 1}}]\n",
     "planners[0].params.foo: planner 'great-circle' has no parameter 'foo'; it accepts: chunk, n_via, step"),
    ("name: x\nscenarios: [sphere-v1]\nplanners: [{id: great-circle, grid: {stp: [1, 2]}}]\n",
     "planners[0].grid.stp: planner 'great-circle' has no parameter 'stp'"),
    ("name: x\nscenarios: [sphere-v1]\nplanners: [{id: heat-method, params: {t: 1}}]\n", "it accepts: t_coef"),
    ("name: x\nscenarios: [sphere-v1]\nplanners: [{id: test-raise, params: {x: 1}}]\n", "(no parameters)"),
    ("name: x\ndevice: tpu\nscenarios: [sphere-v1]\nplanners: [great-circle]\n", "unknown device 'tpu'"),
    ("name: x\nscenarios: [sphere-v1]\nqueries: nope-0\nplanners: [great-circle]\n", "'nope-0' matches no query"),
])
def test_bad_suite_exits_2_with_one_line_naming_the_field_and_writes_nothing(tmp_path, capsys, content, field):
    suite_file = tmp_path / "bad.yaml"
    suite_file.write_text(content)
    out = tmp_path / "out"
    code, _, err = run_cli(capsys, "run", suite_file, "--out", out)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], err
    assert not out.exists()


def test_unknown_planner_id_suggests_the_close_one(tmp_path, capsys):
    suite_file = tmp_path / "bad.yaml"
    suite_file.write_text("name: x\nscenarios: [sphere-v1]\nplanners: [ompl-rrtconect]\n")
    code, _, err = run_cli(capsys, "run", suite_file, "--out", tmp_path / "o")
    assert code == 2 and "did you mean 'ompl-rrtconnect'" in err


def test_missing_or_corrupt_checkpoint_is_a_setup_error_naming_the_file_and_the_fix(tmp_path, capsys):
    (tmp_path / "truncated.pt").write_bytes(b"PK\x03\x04 not a whole file")
    code, out, err = run_cli(capsys, "run", "--scenario", "sphere-v1", "--planner", "test-checkpoint",
                             "--planner", f"test-checkpoint[checkpoint={tmp_path / 'truncated.pt'}]",
                             "--queries", "0:2", "--out", tmp_path / "out")
    assert code == 1 and "2 shard(s) failed to set up" in err
    got = {r["config"]: r for r in rows(tmp_path / "out")}
    assert len(rows(tmp_path / "out")) == 4 and all(r["status"] == "setup_error" for r in got.values())
    assert "checkpoint missing.pt does not exist; train it with `cmpbench train test-checkpoint`" in \
        got["test-checkpoint"]["reason"]
    corrupt = got[f"test-checkpoint[checkpoint={tmp_path / 'truncated.pt'}]"]["reason"]
    assert "truncated.pt cannot be read" in corrupt and "retrain with `cmpbench train test-checkpoint`" in corrupt


def test_a_setup_error_is_planned_again_on_resume_once_the_input_is_fixed(tmp_path, capsys):
    import torch

    args = ["run", "--scenario", "sphere-v1", "--planner", "test-checkpoint[checkpoint=model.pt]", "--queries", "0:3",
            "--out", tmp_path / "out"]
    os.chdir(tmp_path)
    try:
        assert run_cli(capsys, *args)[0] == 1
        assert [r["status"] for r in rows(tmp_path / "out")] == ["setup_error"] * 3
        torch.save({"weights": torch.zeros(2)}, tmp_path / "model.pt")
        code, _, err = run_cli(capsys, *args, "--resume")
    finally:
        os.chdir(REPO)
    assert code == 0, err
    got = rows(tmp_path / "out")
    assert len(got) == 3 and len({r["query_id"] for r in got}) == 3
    assert all(r["status"] in ("success", "invalid_path") for r in got)   # planned, judged by the validator
    batch = json.loads((tmp_path / "out" / "manifest.json").read_text())["batches"][-1]
    assert batch["checkpoints_loaded"] == {"test-checkpoint[checkpoint=model.pt] on sphere-v1":
                                           {"model.pt": file_sha256(tmp_path / "model.pt")}}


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
    run_suite(suite({"id": "great-circle"}, max_queries=1, budget_s=5), tmp_path, progress=False)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    manifest["batches"][0]["query_files"]["sphere-v1.json"] = "0" * 64
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    from cmpbench.types import CmpbenchError

    with pytest.raises(CmpbenchError, match="query file sphere-v1.json changed"):
        run_suite(suite({"id": "great-circle"}, max_queries=2, budget_s=5), tmp_path, resume=True, progress=False)


def test_max_iterations_reaches_the_planner_budget_from_the_suite_and_the_command_line(tmp_path, capsys):
    result = run_suite(suite({"id": "test-slow", "params": {"delay_s": 0}, "max_iterations": 7}, max_queries=1),
                       tmp_path / "suite", progress=False)
    assert result.counts and json.loads(rows(tmp_path / "suite")[0]["planner_extras"]) == {"max_iterations": 7}
    code, _, err = run_cli(capsys, "run", "--scenario", "sphere-v1", "--planner", "test-slow[delay_s=0]",
                           "--max-iterations", 3, "--queries", "0:1", "--out", tmp_path / "cli")
    assert code == 0, err
    assert json.loads(rows(tmp_path / "cli")[0]["planner_extras"]) == {"max_iterations": 3}


def test_the_worker_warms_the_judge_up_before_the_first_row(sphere, monkeypatch):
    """A standing-still path through every check of the validator, certification included, at
    the worker's start: the compile of a judge's kernels lands in ``worker_start_s``, never in
    the first row's ``validate_s``."""
    from cmpbench.execution.worker import _warm_up

    certified = []
    real = type(sphere).certify_segments
    monkeypatch.setattr(type(sphere), "certify_segments", lambda self, a, b: certified.append(len(a)) or real(self, a, b))
    _warm_up(sphere, {q.id: q for q in sphere.queries("test")})
    assert certified == [1]
