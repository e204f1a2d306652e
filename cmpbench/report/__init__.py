"""Reports: tables (Markdown, LaTeX, CSV) and figures (PNG, PDF) from a results directory.

Everything here is a function of ``runs.csv`` (and ``paths.jsonl`` for path pictures), so a
report can be rebuilt at any time, on any machine, without planning again.
"""
from __future__ import annotations

from pathlib import Path

from cmpbench.report.figures import success_vs_budget, time_distributions
from cmpbench.report.tables import display_table, summarize, to_latex, to_markdown
from cmpbench.results import read_runs

__all__ = ["write_report", "summarize", "display_table"]


def _path_pictures(directory: Path, runs, out: Path, n_queries: int = 2) -> list[Path]:
    """Per scenario, the successful paths of every planner on the same few queries (those that
    the most planners solved), as PNG and PDF: the paper's "paths of each planner" figures."""
    from cmpbench.registry import make_scenario
    from cmpbench.results import read_paths, row_key

    paths = read_paths(directory)
    written = []
    for scenario_id, rows in runs.groupby("scenario", sort=False):
        ok = rows[(rows["status"] == "success") & (rows["repetition"] == 0)]
        if ok.empty:
            continue
        solved_by = ok.groupby("query_id", sort=False)["config"].nunique().sort_values(ascending=False, kind="stable")
        chosen, labels = [], []
        for qid in solved_by.index[:n_queries]:
            for rec in ok[ok["query_id"] == qid].to_dict("records"):
                if row_key(rec) in paths:
                    chosen.append(paths[row_key(rec)])
                    labels.append(f"{rec['config']} / {qid}")
        if not chosen:
            continue
        scenario = make_scenario(scenario_id)
        for suffix in (".png", ".pdf"):
            file = out / f"paths_{scenario_id}{suffix}"
            scenario.render(chosen, file, title=f"{scenario_id}: paths of each planner", labels=labels)
            written.append(file)
    return written


def write_report(directory: Path, *, paper: bool = False, pictures: bool = True) -> list[Path]:
    """Write ``report/`` inside ``directory``; returns the files written."""
    directory = Path(directory)
    runs = read_runs(directory)
    out = directory / "report"
    (out / "figures").mkdir(parents=True, exist_ok=True)
    summary = summarize(runs)
    table = display_table(summary)
    written = [out / "summary.csv", out / "tables.md", out / "tables.tex"]
    summary.to_csv(written[0], index=False)
    md = ["# Results", "", f"{len(runs)} rows from `runs.csv`; time/length/margin over successful runs "
          "(mean ± std, median [IQR]); success rate over all attempted runs with a Wilson 95 % interval.", ""]
    tex = []
    for group, g in table.groupby(summary["group"], sort=False):
        md += [f"## {group}", "", to_markdown(g), ""]
        tex.append(to_latex(g, caption=f"{group}: planning results", label=f"tab:{group}"))
    written[1].write_text("\n".join(md))
    written[2].write_text("\n".join(tex))
    for scenario in runs["scenario"].unique():
        written += time_distributions(runs, scenario, out / "figures" / f"time_{scenario}")
        written += success_vs_budget(runs, scenario, out / "figures" / f"success_vs_budget_{scenario}")
    if pictures:
        written += _path_pictures(directory, runs, out / "figures")
    if paper:
        from cmpbench.report.paper import training_costs, write_paper_comparison

        written += write_paper_comparison(runs, out, costs=training_costs())
    return written
