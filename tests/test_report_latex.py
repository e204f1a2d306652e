"""The report's tables: significant figures, grouping, the fixed summary schema, the query-set
flag, and LaTeX that pdflatex compiles (when pdflatex is on the PATH: CI installs TeX Live)."""
import json
import os
import shutil

import pandas as pd
import pytest

from cmpbench.report import write_report
from cmpbench.report.latex import document, pdflatex, report_fragments, tables_pdf
from cmpbench.report.paper import comparison
from cmpbench.report.tables import SUMMARY_COLUMNS, display_table, sig, summarize, tex_escape, to_latex
from cmpbench.results import COLUMNS
from cmpbench.types import STATUSES

NASTY = "goal ≥ 5 % < budget_x #1 & ~ ^ {a} $ – × ρ naïve"


def _row(config, scenario, query, status, time_s, *, group="g", planner=None, rep=0, reason=""):
    return {"suite": "s", "group": group, "config": config, "planner": planner or config.split("[")[0],
            "params": json.dumps({"space": "projected"}) if "[" in config else "{}", "scenario": scenario,
            "split": "test", "query_id": query, "repetition": rep, "seed": 1, "budget_s": 10.0, "device": "cpu",
            "threads": 1, "status": status, "reason": reason, "claimed_solved": status == "success", "time_s": time_s,
            "setup_s": 0.1, "length": 1.2345 if status == "success" else None,
            "margin": 1.9e-15 if status == "success" else None, "max_margin": 2e-15, "n_waypoints": 10,
            "n_checked": 20, "planner_extras": json.dumps({"iterations": 7}), "worker_pid": 1, "finished_at": ""}


@pytest.fixture()
def rows():
    """Two scenarios whose rows interleave, one planner on fewer queries, every kind of status."""
    r = []
    for q in range(4):
        r.append(_row("heat-method", "bunny-v1", f"test-{q}", "success", 0.00512 + q * 1e-4))
        r.append(_row("cntfields", "door-v1", f"test-{q}", "success" if q else "no_solution", 0.12, reason=NASTY))
        r.append(_row("ompl-rrtconnect[space=projected]", "bunny-v1", f"test-{q}", "timeout" if q == 3 else "success",
                      12.435))
    r.append(_row("cntfields", "bunny-v1", "test-0", "success", 0.107))  # one query where the others ran four
    return pd.DataFrame(r, columns=COLUMNS)


def test_significant_figures_keep_fast_planners_readable():
    assert [sig(v) for v in (0.00512, 12.435, 0.388, 99.96, 1.9e-15, 0.0)] == \
        ["0.00512", "12.4", "0.388", "100", "1.90e-15", "0"]
    assert sig(0.00404, 2) == "0.0040" and sig(float("nan")) == "–"


def test_summary_schema_is_fixed_and_rows_are_grouped_by_scenario(rows):
    summary = summarize(rows)
    assert list(summary.columns) == SUMMARY_COLUMNS
    assert {f"n_{s}" for s in STATUSES} <= set(SUMMARY_COLUMNS)
    assert summary["n_crash"].eq(0).all() and summary["n_timeout"].sum() == 1
    assert list(summary["scenario"]) == ["bunny-v1", "bunny-v1", "bunny-v1", "door-v1"]
    only_success = summarize(rows[rows["status"] == "success"])
    assert list(only_success.columns) == SUMMARY_COLUMNS


def test_a_planner_on_another_query_set_is_flagged(rows):
    summary = summarize(rows).set_index("config")
    flagged = summary[summary["scenario"] == "bunny-v1"]["query_set_differs"]
    assert flagged.to_dict() == {"heat-method": False, "ompl-rrtconnect[space=projected]": False, "cntfields": True}
    table = display_table(summarize(rows))
    assert table["runs"].str.contains("†").sum() == 1 and "1 (1 q) †" in set(table["runs"])
    paper = comparison(rows).query("scenario == 'bunny-v1'").set_index("planner")
    assert paper.loc["C-NTFields", "n"] == "1 †" and paper.loc["HM", "n"] == 4


def test_latex_escapes_every_special_and_unicode_character():
    out = tex_escape(NASTY)
    assert out.isascii() and r"$\geq$" in out and r"\textless{}" in out and r"\_" in out and r"\$" in out
    tex = to_latex(display_table(summarize(pd.DataFrame([_row("p", "s", "q", "success", 0.5)], columns=COLUMNS))),
                   caption="a_b 50%", label="tab:a_b")
    assert r"\toprule" in tex and r"a\_b 50\%" in tex and r"\label{tab:a-b}" in tex


# CI installs TeX Live (scripts/system-deps.sh), so there a missing pdflatex fails instead of skipping.
needs_pdflatex = pytest.mark.skipif(shutil.which("pdflatex") is None and os.environ.get("CI") != "true",
                                    reason="pdflatex not installed (Debian: texlive-latex-base, -recommended)")


@needs_pdflatex
def test_every_generated_tex_file_compiles_with_pdflatex(rows, tmp_path):
    (tmp_path / "runs.csv").write_text(rows.to_csv(index=False))
    write_report(tmp_path, paper=True, pictures=False)
    fragments = report_fragments(tmp_path / "report")
    assert {f.name for f in fragments} >= {"tables.tex", "paper_comparison.tex"}
    for fragment in fragments:
        pdf, pages, overfull = pdflatex(document([fragment]), tmp_path / f"{fragment.stem}.pdf")
        assert pages >= 1 and overfull == [], (fragment.name, overfull)
    pdf, pages, _ = tables_pdf(tmp_path)
    assert pdf.read_bytes().startswith(b"%PDF") and pages >= len(fragments)
