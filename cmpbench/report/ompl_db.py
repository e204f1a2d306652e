"""Export a results directory to OMPL's benchmark database (SQLite), the format that
Planner Arena (plannerarena.org, or its local install) and ``ompl_benchmark_statistics.py``'s
plotting read.

Mapping: one *experiment* per scenario; one *planner config* per cmpbench configuration (its
settings are the JSON parameters); one *run* per result row, with OMPL's usual columns
(``time``, ``solved``, ``correct_solution``, ``approximate_solution``, ``solution_length``)
plus ``status`` as an ENUM and cmpbench's ``margin``, ``max_margin``, ``setup_time``. ``solved``
is the validator's verdict, never the planner's claim (that is ``claimed_solved``).
"""
from __future__ import annotations

import json
import math
import sqlite3
from pathlib import Path

from cmpbench.results import read_runs
from cmpbench.types import STATUSES

SCHEMA = """
CREATE TABLE experiments (id INTEGER PRIMARY KEY AUTOINCREMENT, name VARCHAR(512), totaltime REAL,
  timelimit REAL, memorylimit REAL, runcount INTEGER, version VARCHAR(128), hostname VARCHAR(1024),
  cpuinfo TEXT, date DATETIME, seed VARCHAR(24), setup TEXT);
CREATE TABLE plannerConfigs (id INTEGER PRIMARY KEY AUTOINCREMENT, name VARCHAR(512) NOT NULL, settings TEXT);
CREATE TABLE enums (name VARCHAR(512), value INTEGER, description TEXT, PRIMARY KEY (name, value));
CREATE TABLE runs (id INTEGER PRIMARY KEY AUTOINCREMENT, experimentid INTEGER, plannerid INTEGER,
  time REAL, solved BOOLEAN, correct_solution BOOLEAN, approximate_solution BOOLEAN, claimed_solved BOOLEAN,
  solution_length REAL, status ENUM, margin REAL, max_margin REAL, setup_time REAL, seed INTEGER,
  query VARCHAR(128), repetition INTEGER,
  FOREIGN KEY (experimentid) REFERENCES experiments(id) ON DELETE CASCADE,
  FOREIGN KEY (plannerid) REFERENCES plannerConfigs(id) ON DELETE CASCADE);
CREATE TABLE progress (runid INTEGER, time REAL, PRIMARY KEY (runid, time),
  FOREIGN KEY (runid) REFERENCES runs(id) ON DELETE CASCADE);
CREATE VIEW bestPlannerConfigsPerExperiment AS
  SELECT experimentid, plannerid, name AS plannerName, solved_rate, avg_time FROM (
    SELECT runs.experimentid, runs.plannerid, plannerConfigs.name, AVG(runs.solved) AS solved_rate,
           AVG(runs.time) AS avg_time,
           ROW_NUMBER() OVER (PARTITION BY runs.experimentid, plannerConfigs.name
                              ORDER BY AVG(runs.solved) DESC, AVG(runs.time) ASC) AS rank
    FROM runs JOIN plannerConfigs ON runs.plannerid = plannerConfigs.id
    GROUP BY runs.experimentid, runs.plannerid) WHERE rank = 1;
CREATE VIEW bestPlannerConfigs AS
  SELECT plannerid, plannerName, AVG(solved_rate) AS solved_rate, AVG(avg_time) AS avg_time
  FROM bestPlannerConfigsPerExperiment GROUP BY plannerid;
"""


def _num(v):
    return None if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)


def _bool(v):
    """CSV booleans come back as bool, 'True'/'False' or empty (no claim: the row never planned)."""
    return None if v is None or v == "" or (isinstance(v, float) and math.isnan(v)) else int(str(v) == "True")


def export_ompl_database(directory: Path, db: Path | None = None) -> Path:
    """Write ``directory/benchmark.db`` (or ``db``); an existing file is replaced."""
    runs = read_runs(directory)
    manifest = json.loads((Path(directory) / "manifest.json").read_text())
    first = manifest["batches"][0]
    db = Path(db or Path(directory) / "benchmark.db")
    db.unlink(missing_ok=True)
    conn = sqlite3.connect(db)
    c = conn.cursor()
    c.executescript(SCHEMA)
    c.executemany("INSERT INTO enums VALUES (?,?,?)", [("status", i, s) for i, s in enumerate(STATUSES)])
    planner_ids: dict[tuple, int] = {}
    for scenario, rows in runs.groupby("scenario", sort=False):
        c.execute("INSERT INTO experiments (name, totaltime, timelimit, memorylimit, runcount, version, hostname, "
                  "cpuinfo, date, seed, setup) VALUES (?,?,?,?,?,?,?,?,?,?,?)",
                  (scenario, float(rows["time_s"].fillna(0).sum()), float(rows["budget_s"].max()), 0.0,
                   int(rows["repetition"].nunique()), f"cmpbench {first['packages'].get('cmpbench', '')}",
                   first["machine"].get("platform", ""), first["machine"].get("cpu", ""), first["started_at"],
                   str(first["base_seed"]), json.dumps(first["suite"])))
        exp_id = c.lastrowid
        for rec in rows.to_dict("records"):
            key = (rec["config"], rec["params"])
            if key not in planner_ids:
                c.execute("INSERT INTO plannerConfigs (name, settings) VALUES (?, ?)", key)
                planner_ids[key] = c.lastrowid
            ok = rec["status"] == "success"
            c.execute("INSERT INTO runs (experimentid, plannerid, time, solved, correct_solution, approximate_solution, "
                      "claimed_solved, solution_length, status, margin, max_margin, setup_time, seed, query, repetition) "
                      "VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
                      (exp_id, planner_ids[key], _num(rec["time_s"]), int(ok), int(ok), 0,
                       _bool(rec["claimed_solved"]),
                       _num(rec["length"]) if ok else None, STATUSES.index(rec["status"]), _num(rec["margin"]),
                       _num(rec["max_margin"]), _num(rec["setup_s"]), int(rec["seed"]), str(rec["query_id"]),
                       int(rec["repetition"])))
    conn.commit()
    conn.close()
    return db
