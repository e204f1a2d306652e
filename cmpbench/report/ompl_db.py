"""Export a results directory to OMPL's benchmark database (SQLite), the format that
Planner Arena (plannerarena.org, or its local install) reads.

The database is what OMPL 2.x's ``scripts/ompl_benchmark_statistics.py`` (``readBenchmarkLog``
and ``computeViews`` in ``ompl/_benchmark_statistics.py``) writes from a benchmark log: the same
five tables created by the same statements, every run property added as a ``runs`` column the
way that script adds it (the log's ``"name words TYPE"`` → column ``name_words`` of type
``TYPE``), and the same two views. The mapping:

- one *experiment* per scenario (per group and scenario when a scenario is in several
  groups); ``runcount`` is the number of runs per planner (queries × repetitions, the largest
  over its planners), ``timelimit`` the budget; ``memorylimit`` is NULL: cmpbench enforces no
  memory limit;
- one *planner config* per cmpbench configuration, its parameters as OMPL's settings
  (``name = value`` lines, each followed by ``;``);
- one *run* per result row, with OMPL's property names where the quantity is OMPL's (``time``,
  ``solved``, ``status``, ``approximate_solution``, ``correct_solution``, ``solution_length``,
  ``solution_segments``) and cmpbench's beside them (``margin``, ``max_margin``,
  ``claimed_solved``, ``setup_time``, ``seed``, ``repetition``, and ``query``, an ENUM of the
  query ids). ``solved`` and ``correct_solution`` are the validator's verdict, never the
  planner's claim (that is ``claimed_solved``). Each planner's scalar extras (iterations,
  projections, …) are run properties of their own (numbers as INTEGER/REAL, flags as BOOLEAN,
  words as an ENUM), so Planner Arena can plot them.
"""
from __future__ import annotations

import json
import math
import sqlite3
from pathlib import Path

import pandas as pd

from cmpbench.results import read_runs
from cmpbench.types import STATUSES

#: ``readBenchmarkLog``'s CREATE statements, verbatim.
TABLES = """CREATE TABLE IF NOT EXISTS experiments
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

#: ``computeViews`` for a database without ``simplification_time`` (cmpbench does not simplify).
_S0 = """SELECT plannerid, plannerConfigs.name AS plannerName, experimentid,
            solved, time AS total_time
            FROM plannerConfigs INNER JOIN experiments INNER JOIN runs
            ON plannerConfigs.id=runs.plannerid AND experiments.id=runs.experimentid"""
VIEWS = {
    "bestPlannerConfigsPerExperiment": """SELECT plannerid, experimentid, MIN(avg_solved) AS avg_solved, avg_total_time
        FROM (%s) GROUP BY plannerName, experimentid ORDER BY avg_solved DESC,
        avg_total_time ASC""" % ("""SELECT plannerid, plannerName, experimentid, AVG(solved) AS avg_solved,
        AVG(total_time) AS avg_total_time
        FROM (%s) GROUP BY plannerid, experimentid""" % _S0),
    "bestPlannerConfigs": """SELECT plannerid, MIN(avg_solved) AS avg_solved, avg_total_time
        FROM (%s) GROUP BY plannerName ORDER BY avg_solved DESC, avg_total_time ASC""" % (
        """SELECT plannerid, plannerName, AVG(solved) AS avg_solved,
        AVG(total_time) AS avg_total_time
        FROM (%s) GROUP BY plannerid""" % _S0),
}

#: The run properties every run has, as a benchmark log names them (``name TYPE``).
RUN_PROPERTIES = ("time REAL", "solved BOOLEAN", "status ENUM", "approximate solution BOOLEAN",
                  "correct solution BOOLEAN", "solution length REAL", "solution segments INTEGER",
                  "margin REAL", "max margin REAL", "claimed solved BOOLEAN", "setup time REAL", "seed INTEGER",
                  "query ENUM", "repetition INTEGER")
_STANDARD = {" ".join(p.split()[:-1]).replace(" ", "_") for p in RUN_PROPERTIES}


def _num(v):
    return None if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)


def _bool(v):
    """CSV booleans come back as bool, 'True'/'False' or empty (no claim: the row never planned)."""
    return None if v is None or v == "" or (isinstance(v, float) and math.isnan(v)) else int(str(v) == "True")


def _column(name: str) -> str:
    """A property name as ``readBenchmarkLog`` makes it a column: words joined by ``_``."""
    return "_".join(str(name).replace("-", " ").split())


def _extras(runs: pd.DataFrame) -> tuple[list[dict], dict[str, str]]:
    """Per row, its scalar planner extras under column names, and each column's type (a column
    that holds both integers and reals is REAL; one holding words is an ENUM)."""
    rows, types = [], {}
    rank = {"BOOLEAN": 0, "INTEGER": 1, "REAL": 2, "ENUM": 3}
    for text in runs["planner_extras"]:
        extras = json.loads(text) if isinstance(text, str) and text else {}
        row = {}
        for key, value in extras.items():
            if isinstance(value, bool):
                kind = "BOOLEAN"
            elif isinstance(value, int):
                kind = "INTEGER"
            elif isinstance(value, float):
                kind = "REAL"
            elif isinstance(value, str) and key != "reason":  # the reason is free text, not a category
                kind = "ENUM"
            else:
                continue
            col = _column(key)
            col = f"extra_{col}" if col in _STANDARD else col
            row[col] = value
            types[col] = max(types.get(col, kind), kind, key=rank.get)
        rows.append(row)
    return rows, types


def _settings(params: str) -> str:
    """A configuration's parameters as OMPL's ``settings``: ``name = value`` lines, each + ``;``."""
    values = json.loads(params) if isinstance(params, str) and params else {}
    return "".join(f"{k} = {json.dumps(v) if isinstance(v, (dict, list)) else v}\n;" for k, v in sorted(values.items()))


def export_ompl_database(directory: Path, db: Path | None = None) -> Path:
    """Write ``directory/benchmark.db`` (or ``db``); an existing file is replaced."""
    runs = read_runs(directory)
    manifest = json.loads((Path(directory) / "manifest.json").read_text())
    first = manifest["batches"][0]
    machine = first.get("machine", {})
    db = Path(db or Path(directory) / "benchmark.db")
    db.unlink(missing_ok=True)
    extras, extra_types = _extras(runs)
    enum_values = {"status": list(STATUSES), "query": sorted(set(runs["query_id"].astype(str)))}
    for col, kind in extra_types.items():
        if kind == "ENUM":
            enum_values[col] = sorted({str(e[col]) for e in extras if col in e})
    conn = sqlite3.connect(db)
    c = conn.cursor()
    c.execute("PRAGMA FOREIGN_KEYS = ON")
    c.executescript(TABLES)
    columns = [(_column(" ".join(p.split()[:-1])), p.split()[-1]) for p in RUN_PROPERTIES]
    columns += sorted(extra_types.items())
    for name, kind in columns:
        c.execute(f"ALTER TABLE runs ADD {name} {kind}")
    c.executemany("INSERT INTO enums VALUES (?,?,?)",
                  [(name, i, v) for name, values in enum_values.items() for i, v in enumerate(values)])
    index = {name: {v: i for i, v in enumerate(values)} for name, values in enum_values.items()}
    several_groups = runs.groupby("scenario")["group"].nunique().gt(1)
    planner_ids: dict[tuple, int] = {}
    insert = (f"INSERT INTO runs (experimentid, plannerid, {', '.join(n for n, _ in columns)}) "
              f"VALUES ({', '.join('?' * (len(columns) + 2))})")
    runs = runs.assign(_extras=extras)
    for (group, scenario), rows in runs.groupby(["group", "scenario"], sort=False):
        name = f"{group}: {scenario}" if several_groups[scenario] else scenario
        runcount = int(rows.groupby("config").size().max())
        c.execute("INSERT INTO experiments (name, totaltime, timelimit, memorylimit, runcount, version, hostname, "
                  "cpuinfo, date, seed, setup) VALUES (?,?,?,?,?,?,?,?,?,?,?)",
                  (name, float(rows["time_s"].fillna(0).sum()), float(rows["budget_s"].max()), None, runcount,
                   f"cmpbench {first['packages'].get('cmpbench', '0.0.0')}", machine.get("platform", ""),
                   f"{machine.get('cpu', '')}, {machine.get('cores', '?')} cores", first["started_at"],
                   str(first["base_seed"]), json.dumps(first["suite"])))
        exp_id = c.lastrowid
        for rec in rows.to_dict("records"):
            key = (rec["config"], _settings(rec["params"]))
            if key not in planner_ids:
                c.execute("INSERT INTO plannerConfigs VALUES (?,?,?)", (None, *key))
                planner_ids[key] = c.lastrowid
            ok = rec["status"] == "success"
            n_waypoints = _num(rec["n_waypoints"])
            values = {"time": _num(rec["time_s"]), "solved": int(ok), "status": index["status"][rec["status"]],
                      "approximate_solution": 0, "correct_solution": int(ok),
                      "solution_length": _num(rec["length"]) if ok else None,
                      "solution_segments": int(n_waypoints) - 1 if ok and n_waypoints else None,
                      "margin": _num(rec["margin"]), "max_margin": _num(rec["max_margin"]),
                      "claimed_solved": _bool(rec["claimed_solved"]), "setup_time": _num(rec["setup_s"]),
                      "seed": int(rec["seed"]), "query": index["query"][str(rec["query_id"])],
                      "repetition": int(rec["repetition"])}
            for col, value in rec["_extras"].items():
                kind = extra_types[col]
                values[col] = index[col][str(value)] if kind == "ENUM" else int(value) if kind == "BOOLEAN" else value
            c.execute(insert, (exp_id, planner_ids[key], *(values.get(n) for n, _ in columns)))
    for view, sql in VIEWS.items():
        c.execute(f"DROP VIEW IF EXISTS {view}")
        c.execute(f"CREATE VIEW IF NOT EXISTS {view} AS {sql}")
    conn.commit()
    conn.close()
    return db
