"""Reports: tables (Markdown, LaTeX, CSV) and figures (PNG; PDF too with ``pdf=True``) from a results directory.

Everything here is a function of ``runs.csv`` (and ``paths.jsonl`` for path pictures), so a
report can be rebuilt at any time, on any machine, without planning again. :func:`write_report`
is a plain list of sections; a new section is a function ``(directory, runs, out) -> files``
that writes Markdown/CSV/LaTeX tables or figures into ``out`` (``report/``) — the HTML page
(:mod:`cmpbench.report.html`) shows every Markdown table and figure found there.
"""
from __future__ import annotations

from pathlib import Path

import pandas as pd

from cmpbench.report.breakeven import write_breakeven
from cmpbench.report.failures import failure_tables
from cmpbench.report.optimality import write_length_ratios
from cmpbench.report.paired import write_paired
from cmpbench.report.scaling import FIGURE_CAPTION as SCALING_CAPTION, write_scaling
from cmpbench.report.figures import (ECDF_CAPTION, FIGURE_FORMATS, compact_png, figure_files, success_vs_budget,
                                     time_distributions)
from cmpbench.report.tables import display_table, flag_note, summarize, tex_fragment, to_latex, to_markdown
from cmpbench.report.verdicts import write_verdicts
from cmpbench.results import read_runs

__all__ = ["write_report", "summarize", "display_table"]

#: Captions of the figures, by file-name prefix (the HTML page shows them under each figure).
FIGURE_CAPTIONS = {
    "time_": "Planning time of every attempted run per planner (log scale): successes in blue, failures in grey, "
             "red bar the median of the successes.",
    "success_vs_budget_": ECDF_CAPTION,
    "scaling_": SCALING_CAPTION,
    "paths_": "Each planner's path on one query (paper-0, the paper's figure query, where the scenario has it; "
              "else the hard query the most planners solved): dot = start, star = goal.",
}


def results_tables(directory: Path, runs: pd.DataFrame, out: Path) -> list[Path]:
    """``summary.csv`` (fixed columns), and per group one table, rows grouped by scenario."""
    summary = summarize(runs)
    table = display_table(summary)
    written = [out / "summary.csv", out / "tables.md", out / "tables.tex"]
    summary.to_csv(written[0], index=False)
    md = ["# Results", "", f"{len(runs)} rows from `runs.csv`; time/length/margin over successful runs "
          "(mean ± std, median [IQR]); success rate over all attempted runs with a Wilson 95 % interval; "
          "runs = attempts (queries × repetitions).", ""]
    tex = []
    for group, g in table.groupby(summary["group"], sort=False):
        note = flag_note(summary[summary["group"] == group])
        md += [f"## {group}", "", to_markdown(g), ""] + ([note, ""] if note else [])
        tex.append(to_latex(g, caption=f"{group}: planning results (time in s, over successful runs).",
                            label=f"tab:{group}", note=note))
    written[1].write_text("\n".join(md))
    written[2].write_text(tex_fragment(tex))
    return written


def figure_cells(runs: pd.DataFrame):
    """``(name, rows)`` per group × scenario, for one figure each: the scenario's first group is
    named by the scenario alone, a later group (another split, say) by ``<group>_<scenario>``,
    so that runs of different groups never share a curve."""
    first = runs.drop_duplicates("scenario").set_index("scenario")["group"]
    for (group, scenario), rows in runs.groupby(["group", "scenario"], sort=False):
        yield (scenario if first[scenario] == group else f"{group}_{scenario}"), rows


def run_figures(directory: Path, runs: pd.DataFrame, out: Path) -> list[Path]:
    """Per group × scenario: planning time of every attempt, and the ECDF of solve time."""
    written = []
    for name, rows in figure_cells(runs):
        scenario = rows["scenario"].iloc[0]
        written += time_distributions(rows, scenario, out / "figures" / f"time_{name}", name=name)
        written += success_vs_budget(rows, scenario, out / "figures" / f"success_vs_budget_{name}", name=name)
    return written


#: The query a scenario's path figure draws where its runs include it: the paper's figure query.
FIGURE_QUERY = "paper-0"


def figure_query(rows: pd.DataFrame) -> tuple[str, str] | None:
    """``(split, query id)`` a scenario's path figure draws, from its successful repetition-0
    ``rows`` with a stored path: :data:`FIGURE_QUERY` where a planner solved it (the paper's
    figure, e.g. through all three manifolds and the boxes of the geometric scenarios); else the
    ``hard`` query the most planner configurations solved (first in query order on a tie), where
    planners on the queries that differ; else the query of any split the most solved."""
    if rows.empty:
        return None
    paper = rows[rows["query_id"] == FIGURE_QUERY]
    if not paper.empty:
        return str(paper["split"].iloc[0]), FIGURE_QUERY
    hard = rows[rows["split"] == "hard"]
    pool = hard if not hard.empty else rows
    solved_by = pool.groupby(["split", "query_id"], sort=False)["config"].nunique()
    split, qid = solved_by.index[int(solved_by.to_numpy().argmax())]
    return str(split), str(qid)


def path_pictures(directory: Path, runs: pd.DataFrame, out: Path) -> list[Path]:
    """Per scenario, every planner configuration's path on the query of :func:`figure_query`, one
    panel or row per configuration; the title names the configurations that found no valid path."""
    from cmpbench.registry import make_scenario
    from cmpbench.rescore import stored_paths
    from cmpbench.results import row_key

    paths = stored_paths(directory)   # a run's paths.jsonl, or a published directory's archive
    written = []
    for scenario_id, rows in runs.groupby("scenario", sort=False):
        ok = rows[(rows["status"] == "success") & (rows["repetition"] == 0)]
        ok = ok[[row_key(r) in paths for r in ok.to_dict("records")]]
        chosen_query = figure_query(ok)
        if chosen_query is None:
            continue
        split, qid = chosen_query
        asked = rows[(rows["split"] == split) & (rows["query_id"] == qid)]
        chosen = ok[(ok["split"] == split) & (ok["query_id"] == qid)].drop_duplicates("config").to_dict("records")
        failed = sorted(set(asked["config"]) - {r["config"] for r in chosen})
        scenario = make_scenario(scenario_id)
        title = (f"{scenario_id}, {'' if split == 'test' else split + ' '}query {qid}"
                 + (f" (no valid path: {', '.join(failed)})" if failed else ""))
        for file in figure_files(out / "figures" / f"paths_{scenario_id}"):
            scenario.render([paths[row_key(r)] for r in chosen], file, title=title, labels=[r["config"] for r in chosen])
            written.append(compact_png(file) if file.suffix == ".png" else file)
    return written


def paper_comparison(directory: Path, runs: pd.DataFrame, out: Path) -> list[Path]:
    """Ours beside the paper's tables, and the training costs."""
    from cmpbench.report.paper import training_costs, write_paper_comparison

    return write_paper_comparison(runs, out, costs=training_costs())


def write_report(directory: Path, *, paper: bool = False, pictures: bool = True, html: bool = False,
                 pdf: bool = False) -> list[Path]:
    """Write ``report/`` inside ``directory``; returns the files written. ``pdf``: every figure
    also as a vector PDF, for a paper (the published reports have PNG only)."""
    token = FIGURE_FORMATS.set(("png", "pdf") if pdf else ("png",))
    try:
        return _write_report(Path(directory), paper=paper, pictures=pictures, html=html)
    finally:
        FIGURE_FORMATS.reset(token)


def _write_report(directory: Path, *, paper: bool, pictures: bool, html: bool) -> list[Path]:
    runs = read_runs(directory)
    out = directory / "report"
    (out / "figures").mkdir(parents=True, exist_ok=True)
    sections = [results_tables, failure_tables, run_figures, write_length_ratios, write_paired, write_breakeven,
                write_verdicts, write_scaling]
    if pictures:
        sections.append(path_pictures)
    if paper:
        from cmpbench.report.cntfields_compute import write_cntfields_compute

        sections += [paper_comparison, write_cntfields_compute]
    written = []
    for section in sections:
        written += section(directory, runs, out)
    if html:
        from cmpbench.report.html import write_html

        written.append(write_html(directory))
    _remove_stale(out, written)
    return written


#: What a report writes; a file of these kinds in ``report/`` that this report did not write
#: is left from an earlier one (a PDF of a ``--pdf`` report, a section since renamed) and goes.
GENERATED = {".md", ".csv", ".tex", ".png", ".pdf", ".html"}


def _remove_stale(out: Path, written: list[Path]) -> None:
    keep = {Path(f).resolve() for f in written}
    for file in [*out.glob("*"), *(out / "figures").glob("*")]:
        if file.is_file() and file.suffix in GENERATED and file.resolve() not in keep:
            file.unlink()

