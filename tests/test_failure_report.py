"""The failure-kind report: the validator's reason for rejected claims, the planner's own
``failure_kind`` for no solution, one count per failed attempt."""
import json

import numpy as np
import pandas as pd

from cmpbench import Query, make_scenario, validate
from cmpbench.report.failures import KINDS, failure_counts, failure_of, failure_tables


def _row(config, status, reason="", extras=None, planner=None, scenario="sphere-v1"):
    return {"group": "g", "scenario": scenario, "config": config, "planner": planner or config.split("[")[0],
            "query_id": "q", "repetition": 0, "status": status, "reason": reason,
            "planner_extras": json.dumps(extras or {})}


def test_rejected_claims_use_the_validators_real_reasons():
    """The reasons come from the validator itself, so a change of its wording breaks this test."""
    sphere = make_scenario("sphere-v1")
    pole, south, gap = np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 0.0])
    angles = np.linspace(0, np.pi, 400)   # a dense arc over azimuth π: on the sphere, through the band
    arc = np.column_stack([-np.sin(angles), np.zeros_like(angles), np.cos(angles)])
    verdicts = {"collision": validate(sphere, Query("q", pole, south), arc),
                "off_manifold": validate(sphere, Query("q", pole, gap), np.stack([pole, gap])),
                "endpoint": validate(sphere, Query("q", pole, south), arc[:200])}
    for kind, v in verdicts.items():
        assert v.status == "invalid_path"
        assert failure_of(_row("cntfields", v.status, v.reason)) == kind, v.reason


def test_counts_per_cell_combine_judge_and_planner():
    rows = [
        _row("cntfields", "success"),
        _row("cntfields", "no_solution", "planner reported no solution", {"failure_kind": "stall"}),
        _row("cntfields", "no_solution", "planner reported no solution", {"failure_kind": "stall"}),
        _row("cntfields", "no_solution", "planner reported no solution", {"failure_kind": "iteration_cap"}),
        # claimed but rejected: the validator's reason wins over anything the planner says
        _row("cntfields", "invalid_path", "state 3 of 90 is in collision", {"failure_kind": "stall"}),
        _row("cntfields", "timeout", "solve took 11 s > budget 10 s"),
        _row("cntfields", "skipped", "not applicable"),
        _row("pntfields[steps=plain]", "invalid_path", "path leaves the manifold: max d_M 0.3 > tolerance 0.02",
             planner="pntfields"),
        _row("pntfields[steps=plain]", "no_solution", "", {"failure_kind": "off_manifold"}, planner="pntfields"),
        _row("ompl-rrtconnect", "no_solution", "no path in the budget"),   # reports no kinds: not tabulated
    ]
    table = failure_counts(pd.DataFrame(rows)).set_index("config")
    assert list(table.index) == ["cntfields", "pntfields[steps=plain]"]
    c = table.loc["cntfields"]
    assert (c["n"], c["n_failed"], c["stall"], c["iteration_cap"], c["collision"], c["timeout"]) == (6, 5, 2, 1, 1, 1)
    assert c[list(KINDS)].sum() == c["n_failed"]
    p = table.loc["pntfields[steps=plain]"]
    assert (p["n"], p["n_failed"], p["off_manifold"]) == (2, 2, 2)


def test_report_section_writes_csv_and_markdown(tmp_path):
    rows = [_row("euclid-tangent", "no_solution", "", {"failure_kind": "stall"}), _row("euclid-tangent", "success")]
    files = failure_tables(tmp_path, pd.DataFrame(rows), tmp_path)
    assert [f.name for f in files] == ["failures.csv", "failures.md"]
    md = files[1].read_text()
    assert "| g | sphere-v1 | euclid-tangent | 2 | 1 | 0 | 0 | 1 |" not in md   # zero columns are dropped
    assert "| g | sphere-v1 | euclid-tangent | 2 | 1 | 1 |" in md and "stall" in md and "collision" not in md
    assert failure_tables(tmp_path, pd.DataFrame([_row("ompl-prm", "no_solution")]), tmp_path / "x") == []
