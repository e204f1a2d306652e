"""One HTML page of a results directory: ``report/index.html``.

Nothing is fetched from the network when the page is viewed. The styles, the script and the
data of the runs are inside the file; the figures (``figures/*.png``) and the CSV files
(``../runs.csv``, ``*.csv``) are linked by relative paths, so the page works from ``file://``
or any web server as long as it stays in its results directory, and a republished report does
not carry every figure and table a second time (the page stays a few MB for thousands of runs).

The page shows every Markdown file the report wrote (``report/*.md``: the results tables, the
paper comparison and any section added later) with its tables sortable and filterable, every
figure in ``report/figures/``, all runs (a table the script builds from the embedded data), and
a drill-down: for one query of a scenario, each planner's status, time, length, margin and
reason, with its path drawn from at most :data:`MAX_POINTS` of its waypoints (point scenarios:
projected onto the manifold's two main directions, over samples of the manifold; arms: joint
angles from start to goal). Drawn coordinates are integers on a grid of 1/:data:`DRAW_STEPS` of
the scenario's drawing (``origin + k * step``), each path's as differences along it: a tenth of
the size of decimals, and about a pixel of the drill-down's 210-pixel panels.
"""
from __future__ import annotations

import html
import json
import math
import os
import re
from pathlib import Path
from urllib.parse import quote

import numpy as np
import pandas as pd

from cmpbench.results import read_runs, row_key

ASSETS = Path(__file__).resolve().parent / "assets"
#: Markdown files shown first, in this order; any other ``report/*.md`` follows by name.
FIRST = ("tables.md", "paper_comparison.md")
MAX_POINTS = 32       # waypoints kept per drawn path (evenly spaced, start and goal included)
DRAW_STEPS = 256      # drawing grid: steps across the largest extent of a scenario's drawing
CLOUD_POINTS = 500    # manifold samples under each projected path


# ----------------------------------------------------------------------------- Markdown
def _image(match: re.Match, base: Path | None) -> str:
    """``![alt](file)``: a PNG beside the Markdown (which is beside the page), linked; anything
    else stays its alt text."""
    alt, target = match.group(1), match.group(2)
    file = (base / target) if base is not None and "://" not in target else None
    if file is not None and file.suffix == ".png" and file.exists():
        return f'<img class="inline" alt="{html.escape(alt)}" src="{_href(file, base)}">'
    return html.escape(alt)


def _inline(text: str, base: Path | None = None) -> str:
    """Inline Markdown: images (linked), links (relative ones kept, others as text), code, bold."""
    pieces = re.split(r"(!\[[^\]]*\]\([^)]*\))", text)
    out = []
    for k, piece in enumerate(pieces):
        if k % 2:
            out.append(_image(re.match(r"!\[([^\]]*)\]\(([^)]*)\)", piece), base))
            continue
        piece = html.escape(piece, quote=False)
        piece = re.sub(r"\[([^\]]+)\]\(([^)\s:]+)\)", r'<a href="\2">\1</a>', piece)  # relative links only
        piece = re.sub(r"\[([^\]]+)\]\(([^)]+)\)", r"\1 (\2)", piece)
        piece = re.sub(r"`([^`]+)`", r"<code>\1</code>", piece)
        out.append(re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", piece))
    return "".join(out)


def _cells(line: str) -> list[str]:
    parts = re.split(r"(?<!\\)\|", line.strip().strip("|"))
    return [p.strip().replace("\\|", "|") for p in parts]


def _table(lines: list[str]) -> str:
    head, body = _cells(lines[0]), [_cells(line) for line in lines[2:]]
    rows = "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in row) + "</tr>" for row in body)
    ths = "".join(f"<th>{_inline(c)}</th>" for c in head)
    return f'<div class="tablewrap"><table class="data"><thead><tr>{ths}</tr></thead><tbody>{rows}</tbody></table></div>'


def markdown_to_html(text: str, base: Path | None = None) -> str:
    """The Markdown the report writes — headings, pipe tables, lists, paragraphs — as HTML;
    headings move one level down (the page's title is its only ``h1``); images relative to
    ``base`` (the page's directory) are linked."""
    out, lines, i = [], text.splitlines(), 0
    while i < len(lines):
        line = lines[i]
        if not line.strip():
            i += 1
        elif m := re.match(r"(#{1,5})\s+(.*)", line):
            level = len(m.group(1)) + 1
            out.append(f"<h{level}>{_inline(m.group(2))}</h{level}>")
            i += 1
        elif line.lstrip().startswith("|"):
            block = []
            while i < len(lines) and lines[i].lstrip().startswith("|"):
                block.append(lines[i])
                i += 1
            out.append(_table(block) if len(block) >= 2 else f"<p>{_inline(block[0])}</p>")
        elif re.match(r"\s*[-*] ", line):
            items = []
            while i < len(lines) and re.match(r"\s*[-*] ", lines[i]):
                items.append(f"<li>{_inline(lines[i].split(maxsplit=1)[1])}</li>")
                i += 1
            out.append("<ul>" + "".join(items) + "</ul>")
        else:
            para = []
            while i < len(lines) and lines[i].strip() and not re.match(r"(#{1,5}\s|\s*\||\s*[-*] )", lines[i]):
                para.append(lines[i].strip())
                i += 1
            out.append(f"<p>{_inline(' '.join(para), base)}</p>")
    return "\n".join(out)


# ----------------------------------------------------------------------------- pieces
def _href(file: Path, page_dir: Path) -> str:
    """``file`` relative to the page's directory, as an escaped URL (``/`` separators)."""
    return html.escape(quote(Path(os.path.relpath(file, page_dir)).as_posix()))


def _figures(figures: Path) -> str:
    from cmpbench.report import FIGURE_CAPTIONS

    blocks = []
    for file in sorted(figures.glob("*.png")):
        caption = next((c for prefix, c in FIGURE_CAPTIONS.items() if file.name.startswith(prefix)), "")
        pdf = file.with_suffix(".pdf")
        also = f' (<a href="{_href(pdf, figures.parent)}">PDF</a>)' if pdf.exists() else ""
        blocks.append(f'<figure><img alt="{html.escape(file.stem)}" src="{_href(file, figures.parent)}">'
                      f"<figcaption><strong>{html.escape(file.stem)}</strong> {html.escape(caption)}{also}"
                      f"</figcaption></figure>")
    return "\n".join(blocks) or "<p>No figures.</p>"


def _downloads(directory: Path, report: Path) -> str:
    links = [f'<a download href="{_href(file, report)}">{html.escape(file.name)}</a>'
             for file in [directory / "runs.csv", *sorted(report.glob("*.csv"))] if file.exists()]
    return '<p class="downloads">Data (CSV files beside this page): ' + " ".join(links) + "</p>"


def _num(v) -> float | None:
    """A number for the page's data, to 4 significant figures (``None`` for a missing one)."""
    return None if v is None or not math.isfinite(float(v)) else float(f"{float(v):.4g}")


RUN_COLUMNS = ["group", "scenario", "planner", "query_id", "repetition", "status", "time_s", "length", "margin", "reason"]


def _runs_table() -> str:
    """The table of every run, filled by the page's script from the drill-down data (each run
    once, not twice); a click on a row opens its query in the drill-down."""
    head = "".join(f"<th>{c}</th>" for c in RUN_COLUMNS)
    return (f'<noscript><p>The table of all runs needs JavaScript; <code>runs.csv</code> beside this page has them.'
            f'</p></noscript><div class="tablewrap"><table class="data" id="runs-table"><thead><tr>{head}</tr></thead>'
            f"<tbody></tbody></table></div>")


def _thin(path: np.ndarray) -> np.ndarray:
    idx = np.unique(np.linspace(0, len(path) - 1, min(len(path), MAX_POINTS)).round().astype(int))
    return np.asarray(path, float)[idx]


def _drill_data(directory: Path, runs: pd.DataFrame) -> dict:
    """Per scenario and query: every run's outcome, and repetition 0's valid paths for drawing."""
    queries: dict = {}
    for r in runs.to_dict("records"):
        queries.setdefault(r["scenario"], {}).setdefault(str(r["query_id"]), []).append(
            [r["group"], r["config"], int(r["repetition"]), r["status"], _num(r["time_s"]), _num(r["length"]), _num(r["margin"]),
             "" if not isinstance(r["reason"], str) else r["reason"][:300]])
    from cmpbench.rescore import stored_paths

    stored = stored_paths(directory)          # paths.jsonl of a run, or a published directory's archive
    paths: dict = {}
    ok = runs[(runs["status"] == "success") & (runs["repetition"] == 0)]
    for scenario_id, rows in ok.groupby("scenario", sort=False):
        found = [(r, stored[row_key(r)]) for r in rows.to_dict("records") if row_key(r) in stored]
        if not found:
            continue
        projected = found[0][1].shape[1] == 3
        project, cloud = _projection(scenario_id) if projected else (None, np.zeros((0, found[0][1].shape[1])))
        drawn = [(r, _thin(p) if project is None else _thin(p) @ project) for r, p in found]
        values = np.concatenate([cloud, *(d for _, d in drawn)])
        origin = float(values.min())
        step = max(float(values.max()) - origin, 1e-12) / DRAW_STEPS
        info = {"kind": "projected" if projected else "joints", "dim": values.shape[1], "origin": origin, "step": step,
                "cloud": _draw_grid(cloud, origin, step).ravel().tolist(), "paths": {}}
        for r, d in drawn:
            k = _draw_grid(d, origin, step)
            info["paths"].setdefault(str(r["query_id"]), {})[r["config"]] = np.diff(k, axis=0, prepend=0).ravel().tolist()
        paths[scenario_id] = info
    return {"queries": queries, "paths": paths}


def _draw_grid(points: np.ndarray, origin: float, step: float) -> np.ndarray:
    """Drawn coordinates as integers ``k`` with ``points ≈ origin + k * step``."""
    return np.rint((np.asarray(points, float) - origin) / step).astype(np.int64)


def _projection(scenario_id: str) -> tuple[np.ndarray, np.ndarray]:
    """The manifold's two main directions (PCA of samples on it) and the projected samples."""
    from cmpbench.registry import make_scenario

    cloud = make_scenario(scenario_id).sample_on_manifold(CLOUD_POINTS, np.random.default_rng(0))
    centred = cloud - cloud.mean(axis=0)
    axes = np.linalg.svd(centred, full_matrices=False)[2][:2].T       # [3, 2]
    axes *= np.sign(axes[np.abs(axes).argmax(axis=0), [0, 1]])        # a fixed sign: deterministic pictures
    return axes, cloud @ axes


def _header(directory: Path, runs: pd.DataFrame) -> str:
    manifest = directory / "manifest.json"
    facts = [f"{len(runs)} runs", f"{runs['scenario'].nunique()} scenarios", f"{runs['config'].nunique()} planner configurations"]
    if manifest.exists():
        batch = json.loads(manifest.read_text())["batches"][-1]
        machine = batch.get("machine", {})
        facts += [f"{machine.get('cpu', '?')}, {machine.get('cores', '?')} cores, GPU: {machine.get('gpu') or 'none'}",
                  f"commit {(batch.get('git_sha') or '')[:10]}"]
    return " · ".join(html.escape(str(f)) for f in facts)


def write_html(directory: Path) -> Path:
    """Write ``directory/report/index.html`` from the report already written there and the runs."""
    directory = Path(directory)
    runs = read_runs(directory)
    report = directory / "report"
    sections = []
    for md in sorted(report.glob("*.md"), key=lambda f: (FIRST.index(f.name) if f.name in FIRST else len(FIRST), f.name)):
        sections.append((md.stem, markdown_to_html(md.read_text(), base=report)))
    sections += [("figures", "<h2>Figures</h2>" + _figures(report / "figures")),
                 ("drilldown", '<h2>Per-query drill-down</h2><p>Pick a scenario and a query (or click a run below): '
                               'every planner\'s runs on it, and each valid path.</p><div class="filters">'
                               '<select id="dd-scenario" aria-label="scenario"></select>'
                               '<select id="dd-query" aria-label="query"></select></div>'
                               '<div id="dd-runs"></div><div id="dd-picture" class="panels"></div>'),
                 ("runs", "<h2>All runs</h2>" + _downloads(directory, report) + _runs_table())]
    nav = "".join(f'<a href="#{html.escape(sid)}">{html.escape(sid.replace("_", " "))}</a>' for sid, _ in sections)
    data = json.dumps(_drill_data(directory, runs), separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    page = (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f'<meta name="viewport" content="width=device-width, initial-scale=1">'
            f"<title>cmpbench results: {html.escape(directory.name)}</title>"
            f"<style>{(ASSETS / 'page.css').read_text()}</style></head><body>"
            f"<header><h1>cmpbench results: {html.escape(directory.name)}</h1><p>{_header(directory, runs)}</p></header>"
            f"<nav>{nav}</nav><main>"
            + "".join(f'<section id="{html.escape(sid)}">{body}</section>' for sid, body in sections)
            + f'</main><script type="application/json" id="cmpbench-data">{data}</script>'
            f"<script>{(ASSETS / 'page.js').read_text()}</script></body></html>\n")
    out = report / "index.html"
    out.write_text(page)
    return out
