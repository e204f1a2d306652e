"""What a results directory turns into: report files, re-scoring, the OMPL database."""
import json
import sqlite3

import pandas as pd
import pytest

from cmpbench.report import write_report
from cmpbench.report.ompl_db import export_ompl_database
from cmpbench.rescore import rescore
from cmpbench.execution import run_suite
from cmpbench.suite import parse_suite


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    suite = parse_suite({"name": "out", "max_queries": 8, "budget_s": 5, "scenarios": ["sphere-v1"],
                         "planners": ["great-circle", "straight-projection"]})
    run_suite(suite, out, progress=False)
    return out


def test_manifest_records_provenance(results, sphere):
    batch = json.loads((results / "manifest.json").read_text())["batches"][0]
    for key in ("git_sha", "git_dirty", "packages", "machine", "threads", "base_seed", "query_files", "command"):
        assert key in batch
    assert batch["packages"]["torch"].startswith("2.13.0") and "sphere-v1.json" in batch["query_files"]
    assert batch["status_counts"] and batch["rows_written"] == 16
    from cmpbench.grid import COARSE_BITS, MARGIN_BITS, grid_step             # the grids its paths are on
    assert batch["waypoint_grid"] == {"margin_bits": MARGIN_BITS, "step": {"sphere-v1": grid_step(sphere)[0]},
                                      "coarse_margin_bits": COARSE_BITS}


def test_report_writes_tables_and_figures(results):
    files = write_report(results, paper=True)
    names = {f.name for f in files}
    assert {"tables.md", "tables.tex", "summary.csv", "time_sphere-v1.png", "success_vs_budget_sphere-v1.png",
            "paper_comparison.md"} <= names and not any(f.suffix == ".pdf" for f in files)
    (results / "report" / "figures" / "old.png").write_bytes(b"")              # left from an earlier report
    pdf = {f.name for f in write_report(results, paper=True, pdf=True)}
    assert {"time_sphere-v1.pdf", "time_sphere-v1.png"} <= pdf and not (results / "report" / "figures" / "old.png").exists()
    summary = pd.read_csv(results / "report" / "summary.csv")
    assert summary.set_index("config").loc["great-circle", "success_rate_pct"] == 100.0


def test_rescoring_stored_paths_agrees_with_the_rows(results):
    report = rescore(results)
    assert report["n"] > 0 and report["differ"] == [] and report["missing"] == 0


def test_ompl_database_has_one_run_per_row_and_the_validator_verdict(results):
    db = export_ompl_database(results)
    rows = pd.read_csv(results / "runs.csv")
    with sqlite3.connect(db) as c:
        n, solved = c.execute("SELECT count(*), sum(solved) FROM runs").fetchone()
        configs = {r[0] for r in c.execute("SELECT name FROM plannerConfigs")}
        best = c.execute("SELECT name, avg_solved FROM bestPlannerConfigs JOIN plannerConfigs ON id = plannerid").fetchall()
    assert n == len(rows) and solved == (rows["status"] == "success").sum()
    assert configs == {"great-circle", "straight-projection"} and dict(best)["great-circle"] == 1.0


def test_a_rerun_of_deterministic_planners_gives_identical_non_time_columns(results, tmp_path):
    suite = parse_suite({"name": "out", "max_queries": 8, "budget_s": 5, "scenarios": ["sphere-v1"],
                         "planners": ["great-circle", "straight-projection"]})
    run_suite(suite, tmp_path, progress=False)
    cols = ["config", "query_id", "repetition", "seed", "status", "reason", "length", "margin", "max_margin",
            "n_waypoints", "n_checked"]
    first, second = (pd.read_csv(d / "runs.csv", keep_default_na=False)[cols].sort_values(cols[:3]).reset_index(drop=True)
                     for d in (results, tmp_path))
    pd.testing.assert_frame_equal(first, second)


def test_a_plugin_s_source_hash_changes_with_its_code_and_names_its_commit(tmp_path, monkeypatch):
    import subprocess
    import sys

    from cmpbench.provenance import source_digest

    package = tmp_path / "my_plugin"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "planner.py").write_text("X = 1\n")
    (package / "weights.bin").write_bytes(b"data is not code")
    monkeypatch.syspath_prepend(str(tmp_path))
    first = source_digest("my_plugin.planner")
    assert first["source_files"] == 2 and "vcs_commit" not in first
    (package / "planner.py").write_text("X = 2\n")
    assert source_digest("my_plugin")["source_sha256"] != first["source_sha256"]
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run(git + ["init", "-q", str(tmp_path)], check=True)
    subprocess.run(git + ["-C", str(tmp_path), "add", "my_plugin"], check=True)
    subprocess.run(git + ["-C", str(tmp_path), "commit", "-qm", "plugin"], check=True)
    committed = source_digest("my_plugin")
    assert len(committed["vcs_commit"]) == 40 and committed["vcs_dirty"] is False
    (package / "planner.py").write_text("X = 3\n")
    assert source_digest("my_plugin")["vcs_dirty"] is True
