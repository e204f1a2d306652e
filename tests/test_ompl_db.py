"""benchmark.db against the database OMPL 2.x's scripts/ompl_benchmark_statistics.py writes.

The reference is built by OMPL's own code (``readBenchmarkLog`` and ``computeViews`` from the
installed ``ompl`` package, which that script calls) from a benchmark log, so a drift on
either side shows here.
"""
import json
import sqlite3

import pandas as pd
import pytest
from ompl._benchmark_statistics import computeViews, readBenchmarkLog

from cmpbench.report.ompl_db import export_ompl_database
from cmpbench.results import COLUMNS
from cmpbench.types import STATUSES

#: The smallest benchmark log in OMPL's format (every OMPL log has the time and solved properties).
OMPL_LOG = """OMPL version 2.0.1
Experiment reference
0 experiment properties
Running on host
Starting at 2026-01-01 00:00:00
<<<|
setup
|>>>
<<<|
cpu
|>>>
0 is the random seed
10 seconds per run
4096 MB per run
1 runs per planner
0.5 seconds spent to collect the data
1 enum type
status|Unknown status|Exact solution
1 planners
geometric_RRTConnect
0 common properties
2 properties for each run
time REAL
solved BOOLEAN
1 runs
0.5; 1; 
.
"""
VIEWS = ("bestPlannerConfigsPerExperiment", "bestPlannerConfigs")


def _row(config, scenario, query, rep, status, time_s, extras):
    return {"suite": "s", "group": "g", "config": config, "planner": config.split("[")[0],
            "params": json.dumps({"space": "atlas", "range": 0.5}) if "[" in config else "{}", "scenario": scenario,
            "split": "test", "query_id": query, "repetition": rep, "seed": 7, "budget_s": 10.0, "device": "cpu",
            "threads": 1, "status": status, "reason": "", "claimed_solved": True, "time_s": time_s, "setup_s": 0.2,
            "length": 2.5, "margin": 1e-6, "max_margin": 2e-6, "n_waypoints": 11, "n_checked": 30,
            "planner_extras": json.dumps(extras), "worker_pid": 1, "finished_at": ""}


@pytest.fixture()
def db(tmp_path):
    rows = []
    for q in range(5):
        for rep in range(2):  # 10 runs per planner: 5 queries × 2 repetitions
            rows.append(_row("ompl-rrtconnect[space=atlas]", "cup-v1", f"test-{q}", rep,
                             "success" if q else "invalid_path", 0.5 + q, {"iterations": 10 * q + rep, "space": "atlas"}))
        rows.append(_row("cntfields", "cup-v1", f"test-{q}", 0, "success", 0.1, {"final_gap": 0.25, "fallback": False}))
    rows.append(_row("cntfields", "door-v1", "test-0", 0, "timeout", 10.0, {}))
    pd.DataFrame(rows, columns=COLUMNS).to_csv(tmp_path / "runs.csv", index=False)
    (tmp_path / "manifest.json").write_text(json.dumps({"batches": [{
        "packages": {"cmpbench": "0.1.0"}, "machine": {"platform": "Linux", "cpu": "CPU", "cores": 2},
        "started_at": "2026-01-01T00:00:00+00:00", "base_seed": 0, "suite": {"name": "s"}}]}))
    path = export_ompl_database(tmp_path)
    (tmp_path / "ompl.log").write_text(OMPL_LOG)
    reference = tmp_path / "ompl.db"
    readBenchmarkLog(str(reference), [str(tmp_path / "ompl.log")], False)
    computeViews(str(reference), False)
    recomputed = tmp_path / "recomputed.db"  # our runs, with the views as OMPL computes them
    recomputed.write_bytes(path.read_bytes())
    computeViews(str(recomputed), False)
    with sqlite3.connect(path) as ours, sqlite3.connect(reference) as ompl, sqlite3.connect(recomputed) as again:
        yield ours, ompl, again


def _info(c, table):
    return [tuple(r[1:]) for r in c.execute(f"PRAGMA table_info({table})")]


def test_tables_and_views_are_ompls(db):
    ours, ompl, _ = db
    kinds = "SELECT type, name FROM sqlite_master WHERE name NOT LIKE 'sqlite_%' ORDER BY name"
    assert ours.execute(kinds).fetchall() == ompl.execute(kinds).fetchall()
    for table in ("experiments", "plannerConfigs", "enums", "progress",
                  "bestPlannerConfigsPerExperiment", "bestPlannerConfigs"):
        assert _info(ours, table) == _info(ompl, table), table
    runs = _info(ours, "runs")
    assert runs[:3] == _info(ompl, "runs")[:3] and runs[3:5] == _info(ompl, "runs")[3:]
    assert all(" " not in name and kind in ("REAL", "INTEGER", "BOOLEAN", "ENUM") for name, kind, *_ in runs[3:])


def test_views_give_what_ompls_views_give_on_the_same_runs(db):
    ours, _, again = db
    for name in VIEWS:
        sql = f"SELECT * FROM {name}"
        assert sorted(ours.execute(sql).fetchall()) == sorted(again.execute(sql).fetchall()), name
    best = dict(ours.execute("SELECT name, avg_solved FROM bestPlannerConfigs JOIN plannerConfigs ON id = plannerid"))
    assert best == {"cntfields": pytest.approx(5 / 6), "ompl-rrtconnect[space=atlas]": pytest.approx(0.8)}


def test_runcount_is_runs_per_planner_and_no_memory_limit_is_claimed(db):
    ours, *_ = db
    exps = ours.execute("SELECT name, runcount, timelimit, memorylimit, version FROM experiments ORDER BY id").fetchall()
    assert exps == [("cup-v1", 10, 10.0, None, "cmpbench 0.1.0"), ("door-v1", 1, 10.0, None, "cmpbench 0.1.0")]
    settings = ours.execute("SELECT settings FROM plannerConfigs WHERE name LIKE 'ompl%'").fetchone()[0]
    assert settings == "range = 0.5\n;space = atlas\n;"


def test_status_query_and_planner_extras_are_run_properties(db):
    ours, *_ = db
    enums = ours.execute("SELECT name, value, description FROM enums").fetchall()
    assert [d for n, _, d in sorted(enums) if n == "status"] == list(STATUSES)
    decoded = ours.execute("""SELECT q.description, s.description, runs.solved, runs.iterations, runs.space
        FROM runs JOIN enums q ON q.name = 'query' AND q.value = runs.query
        JOIN enums s ON s.name = 'status' AND s.value = runs.status
        JOIN plannerConfigs p ON p.id = runs.plannerid
        WHERE p.name LIKE 'ompl%' AND runs.repetition = 1 ORDER BY runs.id""").fetchall()
    atlas = ours.execute("SELECT value FROM enums WHERE name = 'space' AND description = 'atlas'").fetchone()[0]
    assert decoded == [(f"test-{q}", "success" if q else "invalid_path", int(q > 0), 10 * q + 1, atlas) for q in range(5)]
    gap = ours.execute("SELECT final_gap, fallback, iterations FROM runs WHERE final_gap IS NOT NULL").fetchall()
    assert gap == [(0.25, 0, None)] * 5
    types = {name: kind for _, name, kind, *_ in ours.execute("PRAGMA table_info(runs)")}
    assert (types["iterations"], types["final_gap"], types["fallback"], types["query"]) == \
        ("INTEGER", "REAL", "BOOLEAN", "ENUM")
