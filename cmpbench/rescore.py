"""``cmpbench validate``: re-judge stored paths with today's validator, without planning.

A result directory is only as trustworthy as its scoring; this recomputes status and metrics
from ``paths.jsonl`` and lists every row whose stored verdict differs (for example after a
scenario's tolerance changed or a query file was edited).
"""
from __future__ import annotations

import math
from pathlib import Path

from cmpbench.registry import make_scenario
from cmpbench.results import read_paths, read_runs, row_key
from cmpbench.validator import validate

_PLANNED = {"success", "invalid_path"}


def rescore(directory: Path) -> dict:
    runs, paths = read_runs(directory), read_paths(directory)
    scenarios, queries = {}, {}
    report = {"n": 0, "same": 0, "differ": [], "missing": 0}
    for row in runs.to_dict("records"):
        if row["status"] not in _PLANNED:
            continue
        key = row_key(row)
        if key not in paths:
            report["missing"] += 1
            continue
        sid = row["scenario"]
        if sid not in scenarios:
            scenarios[sid] = make_scenario(sid)
        if (sid, row["split"]) not in queries:
            queries[(sid, row["split"])] = {q.id: q for q in scenarios[sid].queries(row["split"])}
        verdict = validate(scenarios[sid], queries[(sid, row["split"])][str(row["query_id"])], paths[key])
        report["n"] += 1
        same_status = verdict.status == row["status"]
        same_length = math.isclose(verdict.length, float(row["length"]), rel_tol=1e-9, abs_tol=1e-12)
        if same_status and same_length:
            report["same"] += 1
        else:
            report["differ"].append(f"{'/'.join(key)}: stored {row['status']} {row['length']}, now "
                                    f"{verdict.status} {verdict.length} {verdict.reason}")
    return report
