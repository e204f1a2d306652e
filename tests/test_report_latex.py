"""The report's tables: significant figures, grouping, the fixed summary schema, the query-set
flag, and LaTeX that pdflatex compiles and that fits a portrait article page at \\small (when
pdflatex is on the PATH: CI installs TeX Live, and there a missing pdflatex fails)."""
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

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


REPO = Path(__file__).resolve().parent.parent
#: How far a table may shrink to fit the page and stay readable (\small at 0.9 is 8.1 pt).
MIN_SCALE = 0.9


@pytest.fixture(scope="module")
def published(tmp_path_factory):
    """The report's tables from a sample of the published rows: every configuration, scenario
    and split (their real names and numbers, so the widths are the real ones), two queries each."""
    runs = pd.read_csv(REPO / "results" / "paper" / "runs.csv", dtype={"query_id": str, "reason": str},
                       keep_default_na=False, na_values=[""])
    first = runs[runs["repetition"] == 0].groupby(["group", "scenario", "split", "config"], sort=False).head(2)
    out = tmp_path_factory.mktemp("published")
    first.to_csv(out / "runs.csv", index=False)
    import cmpbench.report
    import cmpbench.report.breakeven

    with pytest.MonkeyPatch.context() as patch:   # the tables only: figures take most of a report's time
        patch.setattr(cmpbench.report, "run_figures", lambda *args: [])
        patch.setattr(cmpbench.report.breakeven, "cumulative_figure", lambda *args: [])
        write_report(out, paper=True, pictures=False)
    return out / "report"


def _fit_log(fragments: list[Path], tmp_path: Path) -> str:
    """pdflatex's log of every fragment on the portrait page, each table's natural width and
    each file's name written into it (the real ``\\resizebox`` still applies)."""
    tex = document(fragments).replace(r"\begin{document}", "\n".join([
        r"\let\cmpbenchresizebox\resizebox",
        r"\renewcommand{\resizebox}[3]{\sbox0{#3}\typeout{NATURAL=\the\wd0}\cmpbenchresizebox{#1}{#2}{#3}}",
        r"\begin{document}", r"\typeout{LINEWIDTH=\the\linewidth}"]))
    for f in fragments:
        tex = tex.replace(rf"\input{{{f.resolve().as_posix()}}}", rf"\typeout{{FILE={f.name}}}\input{{{f.resolve().as_posix()}}}")
    (tmp_path / "doc.tex").write_text(tex)
    subprocess.run(["pdflatex", "-interaction=nonstopmode", "-halt-on-error", "doc.tex"], cwd=tmp_path,
                   capture_output=True, timeout=120)
    return (tmp_path / "doc.log").read_text(errors="replace")


@needs_pdflatex
def test_every_table_fits_a_portrait_article_page_at_small_without_shrinking_below_readable(published, tmp_path):
    fragments = [f for f in report_fragments(published) if f.read_text().strip()]
    assert {f.name for f in fragments} >= {"tables.tex", "paper_comparison.tex", "length_ratio.tex", "paired.tex",
                                            "breakeven.tex"}
    assert all(r"\small" in f.read_text() for f in fragments)
    log = _fit_log(fragments, tmp_path)
    assert "Output written on doc.pdf" in log, log[-2000:]
    line = float(re.search(r"LINEWIDTH=([\d.]+)pt", log)[1])
    assert line < 360, "not the portrait article page"
    problems, current = [], None
    for entry in log.splitlines():
        if entry.startswith("FILE="):
            current = entry[5:]
        elif m := re.match(r"Overfull \\hbox \(([\d.]+)pt too wide\)", entry):
            if float(m[1]) > 1.0:
                problems.append(f"{current}: {entry}")
        elif m := re.match(r"NATURAL=([\d.]+)pt", entry):
            if line / float(m[1]) < MIN_SCALE:
                problems.append(f"{current}: a table {float(m[1]):.0f}pt wide would shrink to "
                                f"{line / float(m[1]):.2f} of \\small")
        elif "Float too large" in entry:
            problems.append(f"{current}: {entry}")
    assert problems == []


@needs_pdflatex
def test_each_fragment_compiles_input_alone_into_a_plain_article(published, tmp_path):
    """A paper that \\inputs the paired tables (57 floats in results/paper) stopped with "Too many
    unprocessed floats": each fragment now flushes its floats every FLOATS_PER_BARRIER."""
    from cmpbench.report.tables import FLOATS_PER_BARRIER

    fragments = report_fragments(published)
    most = max(f.read_text().count(r"\begin{table") for f in fragments)
    assert most > 18, "the sample no longer has a fragment with more floats than LaTeX holds"
    for fragment in fragments:
        text = fragment.read_text()
        assert text.count(r"\clearpage") == (text.count(r"\begin{table") - 1) // FLOATS_PER_BARRIER
        plain = "\n".join([r"\documentclass{article}", r"\usepackage{booktabs,graphicx}", r"\begin{document}",
                            rf"\input{{{fragment.resolve().as_posix()}}}", r"\end{document}", ""])
        pdf, pages, _ = pdflatex(plain, tmp_path / f"{fragment.stem}.pdf")
        assert pages >= 1, fragment.name


def _tabulars(tex: str) -> list[str]:
    return re.findall(r"\\toprule\n(.*?)\\bottomrule", tex, flags=re.S)


def test_rows_are_grouped_by_scenario_with_one_rule_per_scenario(published):
    for name in ("tables.tex", "length_ratio.tex", "paper_comparison.tex", "breakeven.tex"):
        for body in _tabulars((published / name).read_text()):
            groups = re.findall(r"\\multicolumn\{\d+\}\{@\{\}l\}\{\\textit\{([^}]*)\}", body)
            assert groups and len(groups) == len(set(groups)), (name, groups)   # each scenario once: rows together
            assert body.count(r"\midrule") == len(groups), (name, body)        # the rule under the header, then one each


def test_length_ratio_rows_of_a_scenario_stand_together():
    from cmpbench.report.optimality import summary, with_length_ratio
    rows = []
    for config in ("a", "b"):
        for scenario in ("geometric-v1", "geometric-obstacles-v1"):
            rows.append(_row(config, scenario, "test-0", "success", 0.1))
    runs = pd.DataFrame(rows, columns=COLUMNS).assign(group="geometric")
    refs = {(s, "test", "test-0"): 1.0 for s in ("geometric-v1", "geometric-obstacles-v1")}
    table = summary(with_length_ratio(runs, refs)).drop(columns=["median", "q25", "q75", "group", "split"])
    body = _tabulars(to_latex(table, keys=["config"]))[0]
    assert body.count("geometric-v1") == 1 and body.count("geometric-obstacles-v1") == 1
    assert body.count(r"\midrule") == 2
