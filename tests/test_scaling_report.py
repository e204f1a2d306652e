"""The dials report on synthetic rows: power-law times give their exponent exactly (and a
bootstrap interval of zero width), the fit uses only dimensions with ≥ 50 % success and needs
three of them, unsolved attempts count in the time to solve, success carries its Wilson
interval, and learned planners' missing sizes are named with their reason."""
import json

import numpy as np
import pandas as pd
import pytest

from cmpbench.report import write_report
from cmpbench.report.scaling import (chain_rows, exponents, learned_coverage, per_dimension, time_quartiles,
                                     write_scaling)
from cmpbench.report.tables import wilson_interval
from cmpbench.results import COLUMNS

LINKS = (4, 5, 6, 8, 12)


def _row(config, links, query, rep, status, time_s, *, extra=1):
    return {"suite": "scaling", "group": "chain", "config": config, "planner": config.split("[")[0],
            "params": "{}", "scenario": f"chain-l{links}-w2-e{extra}-v1", "split": "test", "query_id": query,
            "repetition": rep, "seed": 1, "budget_s": 20.0, "device": "cpu", "threads": 1, "status": status,
            "reason": "", "claimed_solved": status == "success", "time_s": time_s, "setup_s": 0.1,
            "length": 1.0 if status == "success" else None, "margin": 0.0, "max_margin": 0.0, "n_waypoints": 2,
            "n_checked": 2, "planner_extras": json.dumps({}), "worker_pid": 1, "finished_at": ""}


@pytest.fixture()
def runs():
    """`cube`: time = 1e-3 · dim³ on every attempt. `fading`: time = 0.01 · dim² but below
    50 % success from L = 8 on (its slow failures must not enter the fit). `cntfields`: L = 4
    only. Plus rows of another scenario and a skipped row, which the report ignores."""
    r = []
    for L in LINKS:
        dim = 3 * L
        for q in range(2):
            for rep in range(3):
                r.append(_row("cube", L, f"test-{q}", rep, "success", 1e-3 * dim ** 3))
                ok = L < 8 or (q == 0 and rep == 0)
                r.append(_row("fading", L, f"test-{q}", rep, "success" if ok else "timeout",
                              0.01 * dim ** 2 if ok else 20.0))
        r.append(_row("cube", L, "test-9", 0, "skipped", None))
    r.append(_row("cntfields", 4, "test-0", 0, "success", 0.5))
    r.append({**_row("cube", 5, "test-0", 0, "success", 1.0), "scenario": "sphere-v1"})
    return pd.DataFrame(r, columns=COLUMNS)


def test_power_law_times_give_their_exponent_exactly(runs):
    rows = chain_rows(runs)
    table = per_dimension(rows)
    fit = exponents(table, rows).set_index("config")
    assert fit.loc["cube", "exponent"] == pytest.approx(3.0, abs=1e-12)
    assert fit.loc["cube", "ci_low"] == pytest.approx(3.0, abs=1e-9) and fit.loc["cube", "ci_high"] == pytest.approx(3.0, abs=1e-9)
    assert (fit.loc["cube", "largest_dim_50"], fit.loc["fading", "largest_dim_50"]) == (36, 18)
    assert fit.loc["cube", "r2"] == pytest.approx(1.0)
    assert (fit.loc["cube", "dim_min"], fit.loc["cube", "dim_max"], fit.loc["cube", "points"]) == (12, 36, 5)
    # Only L = 4, 5, 6 have ≥ 50 % success: exactly 2 on those three dimensions.
    assert fit.loc["fading", "exponent"] == pytest.approx(2.0, abs=1e-12)
    assert (fit.loc["fading", "dim_min"], fit.loc["fading", "dim_max"]) == (12, 18)
    assert fit.loc["cntfields", "note"].startswith("n/a: 1 dimension(s) whose median")
    assert fit.loc["cube", "note"] == "" and fit.loc["fading", "note"] == ""
    # Failures count in the success rate; the skipped row does not.
    cube = table[table["config"] == "cube"]
    assert (cube["n"] == 6).all() and (cube["success_rate_pct"] == 100).all()
    fading = table[(table["config"] == "fading") & (table["links"] == 8)].iloc[0]
    assert fading["success_rate_pct"] == pytest.approx(100 / 6)


def test_a_fit_across_failing_dimensions_says_so(runs):
    gap = runs.copy()
    gap.loc[(gap["config"] == "cube") & (gap["scenario"] == "chain-l6-w2-e1-v1"), "status"] = "timeout"
    fit = exponents(per_dimension(chain_rows(gap))).set_index("config")
    assert fit.loc["cube", "exponent"] == pytest.approx(3.0, abs=1e-12)
    assert fit.loc["cube", "note"] == "fit skips dim 18 (half or fewer solved)"


def test_learned_planner_sizes_without_rows_are_named_with_the_recorded_reason(runs):
    rows = chain_rows(runs)
    trained = pd.DataFrame([{"planner": "cntfields", "scenario": "chain-l4-w2-e1-v1"}])
    reasons = {("cntfields", "chain-l5-w2-e1-v1"): "training exceeds 30 min"}
    line = [x for x in learned_coverage(rows, trained, reasons) if "cntfields" in x][0]
    assert "ran at L ∈ {4}" in line
    assert "not at L ∈ {5}: training exceeds 30 min" in line
    assert "not at L ∈ {6, 8, 12}: no committed checkpoint" in line


def test_section_files(tmp_path, runs):
    (tmp_path / "figures").mkdir()
    written = {p.name for p in write_scaling(tmp_path, runs, tmp_path)}
    assert {"scaling.md", "scaling.tex", "scaling.csv", "scaling_exponents.csv", "scaling_chain-w2-e1-v1.png"} <= written
    md = (tmp_path / "scaling.md").read_text()
    assert "k = 3.00 [3.00, 3.00]" in md and "dim 12–36" in md and "largest dim with ≥ 50 % success: 36" in md
    tex = (tmp_path / "scaling.tex").read_text()
    assert tex.count(r"\begin{table}") == 2 and "table*" not in tex   # fits a portrait column of text
    # Nothing solved anywhere: still a figure and a table, every exponent n/a.
    failed = runs.assign(status="timeout")
    assert any(p.suffix == ".png" for p in write_scaling(tmp_path, failed, tmp_path))
    assert pd.read_csv(tmp_path / "scaling_exponents.csv")["exponent"].isna().all()
    # One chain length only (L = 5 with its extras): no scaling section.
    assert write_scaling(tmp_path, runs[runs["scenario"].str.startswith("chain-l5")], tmp_path) == []


def test_cmpbench_report_includes_the_section(tmp_path, runs):
    small = runs[(runs["config"] == "cube") & runs["scenario"].isin(["chain-l4-w2-e1-v1", "chain-l5-w2-e1-v1"])]
    small.to_csv(tmp_path / "runs.csv", index=False)
    assert "scaling.md" in {p.name for p in write_report(tmp_path, pictures=False)}


def test_unsolved_attempts_count_in_the_time_to_solve_and_success_has_its_wilson_interval():
    times = np.array([1.0, 2.0, 3.0, 20.0, 20.0])
    solved = np.array([True, True, True, False, False])
    assert time_quartiles(times, solved).tolist() == [2.0, 3.0, np.inf]            # median over all five
    assert np.isinf(time_quartiles(times, solved & (times < 2.5))[1])            # 2 of 5 solved: no median
    rows = chain_rows(pd.DataFrame([_row("p", 4, f"test-{q}", 0, "success" if q < 3 else "timeout", t)
                                    for q, t in enumerate(times)], columns=COLUMNS))
    r = per_dimension(rows).iloc[0]
    lo, hi = wilson_interval(3, 5)
    assert (r["sr_ci_low_pct"], r["sr_ci_high_pct"]) == pytest.approx((100 * lo, 100 * hi))
    assert r["time_s_median"] == 3.0 and np.isinf(r["time_s_q75"])


def test_bootstrap_interval_widens_with_the_spread_over_queries():
    """Times spread over queries give an interval round the estimate; a dimension whose resampled
    median can land on an unsolved attempt is counted as censored."""
    rng = np.random.default_rng(0)
    r = []
    for L in LINKS:
        for q in range(20):
            solved = q < 16 or L < 8
            r.append(_row("p", L, f"test-{q}", 0, "success" if solved else "timeout",
                          1e-3 * (3 * L) ** 2 * rng.lognormal(0, 0.5) if solved else 20.0))
    rows = chain_rows(pd.DataFrame(r, columns=COLUMNS))
    fit = exponents(per_dimension(rows), rows).iloc[0]
    assert fit["ci_low"] < fit["exponent"] < fit["ci_high"] and fit["ci_high"] - fit["ci_low"] < 2
    assert 0 < fit["censored_pct"] < 50


def test_the_extras_and_maze_dials_get_tables_and_figures(tmp_path, runs):
    extras = pd.DataFrame([_row("p", 5, f"test-{q}", 0, "success", 1.0 + e, extra=e) for e in (1, 2, 3) for q in range(3)]
                          + [{**_row("p", 5, f"test-{q}", 0, "success", 2.0), "scenario": f"torus-maze-n{n}-v1"}
                             for n in (4, 8) for q in range(3)], columns=COLUMNS)
    (tmp_path / "figures").mkdir()
    written = {p.name for p in write_scaling(tmp_path, extras, tmp_path)}
    assert {"scaling_chain-l5-w2-v1-extras.png", "scaling_torus-maze-v1.png"} <= written
    md = (tmp_path / "scaling.md").read_text()
    assert "codimension L + E" in md and "maze size n" in md
