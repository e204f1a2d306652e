"""benchmark.db against the schema OMPL 2.x's scripts/ompl_benchmark_statistics.py writes.

The reference below is copied from OMPL's ``py-bindings/ompl/_benchmark_statistics.py``
(``readBenchmarkLog``'s CREATE statements and ``computeViews``' SQL for a log without
simplification), independently of cmpbench's own copy, so that a drift in either shows here.
"""
import json
import sqlite3

import pandas as pd
import pytest

from cmpbench.report.ompl_db import export_ompl_database
from cmpbench.results import COLUMNS
from cmpbench.types import STATUSES

OMPL_TABLES = """CREATE TABLE IF NOT EXISTS experiments
        (id INTEGER PRIMARY KEY AUTOINCREMENT, name VARCHAR(512),
        totaltime REAL, timelimit REAL, memorylimit REAL, runcount INTEGER,
        version VARCHAR(128), hostname VARCHAR(1024), cpuinfo TEXT,
        date DATETIME, seed VARCHAR(24), setup TEXT);
        CREATE TABLE IF NOT EXISTS plannerConfigs
        (id INTEGER PRIMARY KEY AUTOINCREMENT,
        name VARCHAR(512) NOT NULL, settings TEXT);
        CREATE TABLE IF NOT EXISTS enums
        (name VARCHAR(512), value INTEGER, description TEXT,
        PRIMARY KEY (name, value));
        CREATE TABLE IF NOT EXISTS runs
        (id INTEGER PRIMARY KEY AUTOINCREMENT, experimentid INTEGER, plannerid INTEGER,
        FOREIGN KEY (experimentid) REFERENCES experiments(id) ON DELETE CASCADE,
        FOREIGN KEY (plannerid) REFERENCES plannerConfigs(id) ON DELETE CASCADE);
        CREATE TABLE IF NOT EXISTS progress
        (runid INTEGER, time REAL, PRIMARY KEY (runid, time),
        FOREIGN KEY (runid) REFERENCES runs(id) ON DELETE CASCADE)"""
S0 = """SELECT plannerid, plannerConfigs.name AS plannerName, experimentid,
            solved, time AS total_time
            FROM plannerConfigs INNER JOIN experiments INNER JOIN runs
            ON plannerConfigs.id=runs.plannerid AND experiments.id=runs.experimentid"""
OMPL_VIEWS = {
    "bestPlannerConfigsPerExperiment": """SELECT plannerid, experimentid, MIN(avg_solved) AS avg_solved, avg_total_time
        FROM (%s) GROUP BY plannerName, experimentid ORDER BY avg_solved DESC,
        avg_total_time ASC""" % ("""SELECT plannerid, plannerName, experimentid, AVG(solved) AS avg_solved,
        AVG(total_time) AS avg_total_time
        FROM (%s) GROUP BY plannerid, experimentid""" % S0),
    "bestPlannerConfigs": """SELECT plannerid, MIN(avg_solved) AS avg_solved, avg_total_time
        FROM (%s) GROUP BY plannerName ORDER BY avg_solved DESC, avg_total_time ASC""" % (
        """SELECT plannerid, plannerName, AVG(solved) AS avg_solved,
        AVG(total_time) AS avg_total_time
        FROM (%s) GROUP BY plannerid""" % S0),
}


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
    reference = tmp_path / "ompl.db"
    with sqlite3.connect(reference) as c:
        c.executescript(OMPL_TABLES)
        for prop in ("time REAL", "solved BOOLEAN"):  # every OMPL log has these run properties
            c.execute(f"ALTER TABLE runs ADD {prop}")
        for name, sql in OMPL_VIEWS.items():
            c.execute(f"CREATE VIEW {name} AS {sql}")
    with sqlite3.connect(path) as ours, sqlite3.connect(reference) as ompl:
        yield ours, ompl


def _info(c, table):
    return [tuple(r[1:]) for r in c.execute(f"PRAGMA table_info({table})")]


def test_tables_and_views_are_ompls(db):
    ours, ompl = db
    kinds = "SELECT type, name FROM sqlite_master WHERE name NOT LIKE 'sqlite_%' ORDER BY name"
    assert ours.execute(kinds).fetchall() == ompl.execute(kinds).fetchall()
    for table in ("experiments", "plannerConfigs", "enums", "progress",
                  "bestPlannerConfigsPerExperiment", "bestPlannerConfigs"):
        assert _info(ours, table) == _info(ompl, table), table
    runs = _info(ours, "runs")
    assert runs[:3] == _info(ompl, "runs")[:3] and runs[3:5] == _info(ompl, "runs")[3:]
    assert all(" " not in name and kind in ("REAL", "INTEGER", "BOOLEAN", "ENUM") for name, kind, *_ in runs[3:])


def test_views_give_what_ompls_sql_gives_on_the_same_runs(db):
    ours, _ = db
    for name, sql in OMPL_VIEWS.items():
        assert sorted(ours.execute(f"SELECT * FROM {name}").fetchall()) == sorted(ours.execute(sql).fetchall()), name
    best = dict(ours.execute("SELECT name, avg_solved FROM bestPlannerConfigs JOIN plannerConfigs ON id = plannerid"))
    assert best == {"cntfields": pytest.approx(5 / 6), "ompl-rrtconnect[space=atlas]": pytest.approx(0.8)}


def test_runcount_is_runs_per_planner_and_no_memory_limit_is_claimed(db):
    ours, _ = db
    exps = ours.execute("SELECT name, runcount, timelimit, memorylimit, version FROM experiments ORDER BY id").fetchall()
    assert exps == [("cup-v1", 10, 10.0, None, "cmpbench 0.1.0"), ("door-v1", 1, 10.0, None, "cmpbench 0.1.0")]
    settings = ours.execute("SELECT settings FROM plannerConfigs WHERE name LIKE 'ompl%'").fetchone()[0]
    assert settings == "range = 0.5\n;space = atlas\n;"


def test_status_query_and_planner_extras_are_run_properties(db):
    ours, _ = db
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
