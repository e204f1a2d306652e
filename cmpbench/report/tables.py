"""Summary statistics and tables: pure functions of the rows in ``runs.csv``.

Per cell (group × scenario × planner config): success rate with a Wilson 95 % interval over
every attempted run (timeouts and crashes count as failures), and time / length / margin of
the *successful* runs as mean ± std (the paper's format) and median [IQR]. The time of failed
runs is reported in its own column, never averaged in silently. Rows that were not attempts —
``skipped`` (planner does not apply) and ``invalid_query`` — are counted apart in ``n_excluded``.

``summary.csv`` has the fixed columns of :data:`SUMMARY_COLUMNS` (one ``n_<status>`` count per
status in :data:`cmpbench.types.STATUSES`, zero where none occurred), so a script reading it
never depends on which statuses a run happened to produce. Displayed numbers keep three
significant figures (two for a standard deviation), so a 5 ms planner reads ``0.00512``, not
``0.000``. A planner that ran on another set of queries than the others of its scenario in
the same group is flagged (``query_set_differs``, a † in the tables), since its numbers are
then not directly comparable with theirs.
"""
from __future__ import annotations

import math
import unicodedata

import numpy as np
import pandas as pd

from cmpbench.types import STATUSES

EXCLUDED = ("skipped", "invalid_query")
#: Attempted runs that did not succeed (every status but success and the excluded ones).
FAILURES = tuple(s for s in STATUSES if s != "success" and s not in EXCLUDED)
CELL = ["group", "scenario", "config"]
#: LaTeX holds at most 18 floats it has not placed yet ("Too many unprocessed floats" stops a
#: paper that inputs more at once): a fragment flushes them with ``\clearpage`` after every
#: this many, so that every fragment compiles in a plain ``article``.
FLOATS_PER_BARRIER = 12
TABLE_MARK = r"% cmpbench table: "
_STATS = ("mean", "std", "median", "q25", "q75")
#: The columns of ``summary.csv``, always all of them and in this order.
SUMMARY_COLUMNS = list(dict.fromkeys([
    "group", "scenario", "config", "planner",
    "n", "n_success", "success_rate_pct", "sr_ci_low_pct", "sr_ci_high_pct", "n_excluded",
    "n_queries", "n_repetitions", "query_set_differs",
    *(f"{m}_{s}" for m in ("time_s", "length", "margin") for s in _STATS),
    "failed_time_s_median", "setup_s_median",
    *(f"n_{s}" for s in STATUSES),  # n_success is already above
    "note",
]))
QUERY_FLAG = "†"
QUERY_FLAG_NOTE = (f"{QUERY_FLAG}: this planner ran on a different set of queries than the other planners of its "
                   "scenario in this table; compare its numbers with theirs with care.")


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (well-behaved at 0 % and 100 %)."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def _stats(values: pd.Series, prefix: str) -> dict:
    v = values.dropna().to_numpy(dtype=float)
    if len(v) == 0:
        return {f"{prefix}_{k}": math.nan for k in _STATS}
    return {f"{prefix}_mean": v.mean(), f"{prefix}_std": v.std(ddof=1) if len(v) > 1 else 0.0,
            f"{prefix}_median": float(np.median(v)), f"{prefix}_q25": float(np.percentile(v, 25)),
            f"{prefix}_q75": float(np.percentile(v, 75))}


def _ordered_cells(runs: pd.DataFrame) -> list[tuple]:
    """Cells grouped by group, then scenario (each in order of first appearance), then config,
    so that rows of one scenario stay together even when batches interleaved them."""
    first = {}
    for key in ("group", "scenario", "config"):
        first[key] = {v: i for i, v in enumerate(dict.fromkeys(runs[key]))}
    cells = list(dict.fromkeys(zip(runs["group"], runs["scenario"], runs["config"])))
    return sorted(cells, key=lambda c: (first["group"][c[0]], first["scenario"][c[1]], first["config"][c[2]]))


def summarize(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per cell, with the columns of :data:`SUMMARY_COLUMNS`."""
    out = []
    by_cell = runs.groupby(CELL, sort=False)
    for key in _ordered_cells(runs):
        cell = by_cell.get_group(key)
        group, scenario, config = key
        attempted = cell[~cell["status"].isin(EXCLUDED)]
        ok = attempted[attempted["status"] == "success"]
        failed = attempted[attempted["status"] != "success"]
        n, k = len(attempted), len(ok)
        lo, hi = wilson_interval(k, n)
        counts = cell["status"].value_counts()
        unknown = set(counts.index) - set(STATUSES)
        rec = {"group": group, "scenario": scenario, "config": config, "planner": cell["planner"].iloc[0],
               "n": n, "n_success": k, "success_rate_pct": 100 * k / n if n else math.nan,
               "sr_ci_low_pct": 100 * lo, "sr_ci_high_pct": 100 * hi, "n_excluded": len(cell) - n,
               "n_queries": cell["query_id"].nunique(), "n_repetitions": cell["repetition"].nunique(),
               **_stats(ok["time_s"], "time_s"), **_stats(ok["length"], "length"), **_stats(ok["margin"], "margin"),
               "failed_time_s_median": float(failed["time_s"].median()) if failed["time_s"].notna().any() else math.nan,
               "setup_s_median": float(cell["setup_s"].median()) if cell["setup_s"].notna().any() else math.nan,
               **{f"n_{s}": int(counts.get(s, 0)) for s in STATUSES},
               "note": "; ".join(filter(None, [
                   "; ".join(sorted(set(cell["reason"].dropna().astype(str))))[:200] if n == 0 else "",
                   f"unknown status {sorted(unknown)}" if unknown else ""]))}
        out.append(rec)
    summary = pd.DataFrame(out, columns=SUMMARY_COLUMNS)
    summary["query_set_differs"] = _query_set_differs(runs, summary)
    return summary


def _query_set_differs(runs: pd.DataFrame, summary: pd.DataFrame) -> list[bool]:
    """Per summary row: did this planner see another set of query ids than the others of its
    (group, scenario) — the union of their query ids? Repetitions may differ by design (sampling
    planners run each query several times); a different set of queries is what makes rows
    incomparable."""
    attempted = runs[~runs["status"].isin(EXCLUDED)]
    sets: dict[tuple, frozenset] = {key: frozenset(rows["query_id"].astype(str)) for key, rows in attempted.groupby(CELL, sort=False)}
    union: dict[tuple, frozenset] = {}
    for (group, scenario, _), queries in sets.items():
        union[(group, scenario)] = union.get((group, scenario), frozenset()) | queries
    return [bool(key in sets and sets[key] != union[key[:2]])
            for key in zip(summary["group"], summary["scenario"], summary["config"])]


def sig(value: float, digits: int = 3) -> str:
    """``value`` to ``digits`` significant figures: plain decimals between 1e-3 and 1e5,
    scientific notation (``1.9e-15``) outside, ``0`` for zero, ``–`` for NaN."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    value = float(value)
    if value == 0:
        return "0"
    if not 1e-3 <= abs(value) < 1e5:
        return f"{value:.{digits - 1}e}".replace("e-0", "e-").replace("e+0", "e").replace("e+", "e")
    magnitude = math.floor(math.log10(abs(float(f"{value:.{digits - 1}e}"))))  # after rounding: 99.96 → 100
    decimals = max(0, digits - 1 - magnitude)
    return f"{value:.{decimals}f}"


def pm(mean: float, std: float) -> str:
    """``mean ± std`` in significant figures (the paper's format), ``–`` when there is no mean."""
    return "–" if math.isnan(mean) else f"{sig(mean)} ± {sig(std, 2)}"


def _miqr(med: float, lo: float, hi: float) -> str:
    return "–" if math.isnan(med) else f"{sig(med)} [{sig(lo)}, {sig(hi)}]"


def _runs(r: dict) -> str:
    reps = f" × {r['n_repetitions']}" if r["n_repetitions"] > 1 else ""
    flag = f" {QUERY_FLAG}" if r["query_set_differs"] else ""
    return f"{r['n']} ({r['n_queries']} q{reps}){flag}" + (f" +{r['n_excluded']} excl." if r["n_excluded"] else "")


def display_table(summary: pd.DataFrame) -> pd.DataFrame:
    """The human table: the paper's columns plus median [IQR], CI, runs (queries × repetitions)
    and the failures by status."""
    rows = []
    for r in summary.to_dict("records"):
        base = {"scenario": r["scenario"], "planner": r["config"]}
        if r["n"] == 0:
            rows.append({**base, "time (s)": "–", "time median [IQR]": "–", "length": "–", "margin": "–",
                         "sr (%)": f"skipped: {r.get('note', '')}"[:60], "sr 95% CI": "–", "runs": _runs(r),
                         "failures": "–"})
            continue
        rows.append({**base,
                     "time (s)": pm(r["time_s_mean"], r["time_s_std"]),
                     "time median [IQR]": _miqr(r["time_s_median"], r["time_s_q25"], r["time_s_q75"]),
                     "length": pm(r["length_mean"], r["length_std"]),
                     "margin": pm(r["margin_mean"], r["margin_std"]),
                     "sr (%)": f"{r['success_rate_pct']:.0f}",
                     "sr 95% CI": f"[{r['sr_ci_low_pct']:.0f}, {r['sr_ci_high_pct']:.0f}]",
                     "runs": _runs(r),
                     "failures": ", ".join(f"{s} {r[f'n_{s}']}" for s in FAILURES if r[f"n_{s}"]) or "–"})
    return pd.DataFrame(rows)


def flag_note(summary: pd.DataFrame) -> str:
    """The footnote explaining the † flag, or ``""`` when no row carries it."""
    return QUERY_FLAG_NOTE if summary["query_set_differs"].any() else ""


def to_markdown(table: pd.DataFrame) -> str:
    cols = list(table.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    lines += ["| " + " | ".join(str(v).replace("|", "\\|") for v in row) + " |" for row in table.itertuples(index=False)]
    return "\n".join(lines) + "\n"


_TEX = (("\\", r"\textbackslash{}"), ("{", r"\{"), ("}", r"\}"), ("&", r"\&"), ("%", r"\%"), ("$", r"\$"),
        ("_", r"\_"), ("#", r"\#"), ("^", r"\^{}"), ("~", r"\~{}"), ("<", r"\textless{}"), (">", r"\textgreater{}"),
        ("[", "{[}"), ("]", "{]}"), ("`", ""),
        ("±", r"$\pm$"), ("–", "--"), ("—", "---"), ("≥", r"$\geq$"), ("≤", r"$\leq$"), ("×", r"$\times$"),
        ("³", r"$^3$"), ("²", r"$^2$"), ("≈", r"$\approx$"), ("→", r"$\rightarrow$"), ("·", r"$\cdot$"),
        ("ρ", r"$\rho$"), ("µ", r"$\mu$"), ("…", r"\dots{}"), ("†", r"\textdagger{}"), ("’", "'"), ("§", r"\S{}"))


def tex_escape(s: str) -> str:
    """Plain text → pdflatex-safe text (OT1/T1, no unicode package needed): specials escaped,
    the symbols our tables use spelled as LaTeX, any other non-ASCII letter reduced to ASCII."""
    s = str(s)
    for a, b in _TEX:
        s = s.replace(a, b)
    if not s.isascii():
        s = unicodedata.normalize("NFKD", s).encode("ascii", "ignore").decode()
    return s


#: Tables with more columns than this span both columns of a two-column paper (``table*``).
WIDE = 7
#: The text width of a portrait ``article`` page (10 pt, no geometry package) and the space
#: around a column, in pt: what a table part is packed to.
LINE_PT, COLUMN_SEP_PT = 345.0, 12.0
#: Widths of Computer Modern Roman 10 pt characters (pt), scaled by 0.9 for ``\small``; any
#: other character counts as :data:`OTHER_PT`.
_GLYPH_PT = {**dict.fromkeys("0123456789", 5.0), **dict.fromkeys(".,:;![]`'", 2.78), " ": 3.33, "(": 3.89,
             ")": 3.89, "-": 3.33, "–": 5.0, "=": 7.78, "+": 7.78, "%": 8.33, "±": 7.78, "×": 7.78, "≥": 7.78,
             "≤": 7.78, "<": 7.78, ">": 7.78, "/": 5.0, "_": 5.0, "†": 4.44, "*": 5.0, "|": 2.78,
             **dict(zip("abcdefghijklmnopqrstuvwxyz", (5.0, 5.56, 4.44, 5.56, 4.44, 3.06, 5.0, 5.56, 2.78, 3.06, 5.28,
                                                     2.78, 8.33, 5.56, 5.0, 5.56, 5.28, 3.92, 3.94, 3.89, 5.56, 5.28,
                                                     7.22, 5.28, 5.28, 4.44)))}
OTHER_PT, SMALL = 7.5, 0.9


def text_pt(text: str) -> float:
    r"""The width of ``text`` set in ``\small`` Computer Modern, in pt (an estimate within a few %)."""
    return SMALL * sum(_GLYPH_PT.get(ch, OTHER_PT) for ch in text)
#: Text cells and headers longer than this many characters are broken into stacked lines.
CELL_CHARS, HEADER_CHARS = 18, 12
#: Lines of ``\small`` text a table may take on the page (the rest is caption and rules).
PAGE_LINES = 38


def _lines(text: str, limit: int) -> list[str]:
    """``text`` broken into lines of at most ``limit`` characters where it can be broken:
    after a space, a comma or a semicolon and before a ``[`` (a word longer than ``limit``
    keeps its own line)."""
    pieces, piece = [], ""
    for i, ch in enumerate(text):
        if ch == "[" and piece.strip():
            pieces.append(piece)
            piece = ""
        piece += ch
        if ch in " ,;" and i + 1 < len(text) and text[i + 1] != " ":
            pieces.append(piece)
            piece = ""
    pieces.append(piece)
    lines = [""]
    for piece in pieces:
        if lines[-1] and len((lines[-1] + piece).rstrip()) > limit:
            lines.append("")
        lines[-1] += piece
    return [line.strip() for line in lines if line.strip()] or [""]


def _stacked(lines: list[str], align: str, where: str = "t") -> str:
    escaped = [tex_escape(line) for line in lines]
    if len(escaped) == 1:
        return escaped[0]
    return rf"\begin{{tabular}}[{where}]{{@{{}}{align}@{{}}}}" + r" \\ ".join(escaped) + r"\end{tabular}"


def _is_text(values: list[str]) -> bool:
    """Whether a column holds words (left-aligned) rather than numbers (right-aligned)."""
    shown = [v for v in values if v not in ("", "–", "-")]
    return sum(not v[:1].isdigit() and v[:1] not in "-+[<>.≤≥" for v in shown) * 2 > len(shown)


def _parts(widths: dict[str, float], keys: list[str]) -> list[list[str]]:
    """The columns of each part of a table: ``keys`` in every part, the others in their order,
    as many as fit :data:`LINE_PT` beside the keys (at least one per part)."""
    room = LINE_PT - sum(widths[k] for k in keys)
    parts: list[list[str]] = [[]]
    for col in (c for c in widths if c not in keys):
        if parts[-1] and sum(widths[c] for c in parts[-1]) + widths[col] > room:
            parts.append([])
        parts[-1].append(col)
    return [[*keys, *part] for part in parts]


def _row_chunks(lines: list[int], groups: list | None, first: int) -> list[list[int]]:
    """Row indices of each table down the page: at most :data:`PAGE_LINES` lines each (the
    first ``first`` fewer, for its caption), broken where a group starts if the group would
    not fit whole, inside a group only if the group alone does not fit."""
    chunks: list[list[int]] = [[]]
    used, budget = 0, PAGE_LINES - first
    for i, n in enumerate(lines):
        starts = groups is not None and (i == 0 or groups[i] != groups[i - 1])
        if starts and chunks[-1]:
            rest = sum(lines[j] for j in range(i, len(lines)) if groups[j] == groups[i]) + 1
            if used + rest > budget and rest <= PAGE_LINES:
                chunks.append([])
                used, budget = 0, PAGE_LINES
        head = 1 if groups is not None and (starts or not chunks[-1]) else 0
        if chunks[-1] and used + head + n > budget:
            chunks.append([])
            used, budget, head = 0, PAGE_LINES, 1 if groups is not None else 0
        chunks[-1].append(i)
        used += head + n
    return chunks


def _sentences(*texts: str) -> str:
    return " ".join(t if t.endswith(".") else t + "." for t in (t.strip() for t in texts) if t)


def to_latex(table: pd.DataFrame, caption: str = "", label: str = "", note: str = "",
             group_column: str | None = "scenario", keys: list[str] | None = None) -> str:
    """Booktabs tables (need ``\\usepackage{booktabs,graphicx}``) that fit a portrait page at
    ``\\small``: rows grouped by ``group_column`` (in order of first appearance), each group
    under a row naming it and one rule; cells longer than :data:`CELL_CHARS` broken into stacked lines; a table wider
    than the page split into parts side by side in the reading order, each a table of its own
    repeating the ``keys`` columns (default: the first column besides ``group_column``), and
    one longer than a page split between groups, so that none is shrunk below readable size.
    Each part is scaled down to the line width only if it still overflows. The first part
    carries the caption and the ``\\label``."""
    grouped = group_column if group_column in table.columns else None
    if grouped:
        order = {v: i for i, v in enumerate(dict.fromkeys(table[grouped]))}
        table = table.iloc[sorted(range(len(table)), key=lambda i: order[table[grouped].iloc[i]])]
    groups = list(table[grouped]) if grouped else None
    cols = [c for c in table.columns if c != grouped]
    keys = keys or cols[:1]
    values = {c: [str(v) for v in table[c]] for c in cols}
    text = {c: c in keys or _is_text(values[c]) for c in cols}
    cells = {c: [_lines(v, CELL_CHARS) for v in values[c]] for c in cols}
    heads = {c: _lines(c, HEADER_CHARS) for c in cols}
    widths = {c: max(text_pt(line) for lines in [*cells[c], heads[c]] for line in lines) + COLUMN_SEP_PT for c in cols}
    caption = caption.rstrip(".")
    body = _sentences(caption, note)
    caption_lines = math.ceil(text_pt(body) / LINE_PT) + max((len(h) for h in heads.values()), default=1)
    chunks = _row_chunks([max((len(cells[c][i]) for c in cols), default=1) for i in range(len(table))], groups,
                         caption_lines)
    pieces = [(rows, part) for rows in chunks for part in (_parts(widths, keys) if cols else [cols])]
    out = []
    for n, (rows, part) in enumerate(pieces):
        env = "table*" if len(part) > WIDE else "table"
        align = "".join("l" if text[c] else "r" for c in part)
        lines = [TABLE_MARK + r"needs \usepackage{booktabs,graphicx}", rf"\begin{{{env}}}[t]", r"\centering",
                 r"\small", r"\resizebox{\ifdim\width>\linewidth\linewidth\else\width\fi}{!}{%",
                 rf"\begin{{tabular}}{{{align}}}", r"\toprule",
                 " & ".join(_stacked(heads[c], "l" if text[c] else "r", "b") for c in part) + r" \\", r"\midrule"]
        for j, i in enumerate(rows):
            if groups is not None and (j == 0 or groups[i] != groups[rows[j - 1]]):
                if j:
                    lines.append(r"\midrule")
                more = " (continued)" if i and groups[i - 1] == groups[i] else ""
                lines.append(rf"\multicolumn{{{len(part)}}}{{@{{}}l}}{{\textit{{{tex_escape(groups[i])}}}{more}}} \\")
            lines.append(" & ".join(_stacked(cells[c][i], "l" if text[c] else "r") for c in part) + r" \\")
        lines += [r"\bottomrule", r"\end{tabular}}"]
        of = f"part {n + 1} of {len(pieces)}"
        shown = body if len(pieces) == 1 else _sentences(f"{caption} ({of})", note) if n == 0 else \
            _sentences(f"{caption} (continued, {of})")
        if shown:
            lines.append(r"\caption{" + tex_escape(shown) + "}")
        if label and n == 0:
            lines.append(r"\label{" + latex_label(label) + "}")
        lines.append(rf"\end{{{env}}}")
        out.append("\n".join(lines) + "\n")
    return "\n".join(out)


def tex_fragment(tables: list[str]) -> str:
    """The tables of one ``.tex`` file (each :func:`to_latex`'s output), with a float barrier
    (``\\clearpage``) after every :data:`FLOATS_PER_BARRIER` floats."""
    first, *floats = "\n".join(tables).split(TABLE_MARK)
    out = [first]
    for k, body in enumerate(floats):
        if k and k % FLOATS_PER_BARRIER == 0:
            out.append("\\clearpage  % cmpbench: flush the floats above (LaTeX holds at most 18)\n\n")
        out.append(TABLE_MARK + body)
    return "".join(out)


def latex_label(name: str) -> str:
    """A label LaTeX accepts anywhere: letters, digits, ``:``, ``-`` and ``.``."""
    return "".join(ch if ch.isascii() and (ch.isalnum() or ch in ":-.") else "-" for ch in name)
