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


#: Tables with more columns than this are scaled to the text width and span both columns.
WIDE = 7


def to_latex(table: pd.DataFrame, caption: str = "", label: str = "", note: str = "",
             group_column: str | None = "scenario") -> str:
    """A booktabs table (needs ``\\usepackage{booktabs,graphicx}``), with a ``\\label``; wide
    tables become ``table*`` scaled to ``\\textwidth``. Rows are separated by a rule where
    ``group_column`` changes value, and that value is printed only on its first row."""
    cols = list(table.columns)
    wide = len(cols) > WIDE
    env = "table*" if wide else "table"
    lines = [r"% cmpbench table: needs \usepackage{booktabs,graphicx}", rf"\begin{{{env}}}[t]", r"\centering", r"\small"]
    if wide:
        lines.append(r"\resizebox{\textwidth}{!}{%")
    lines += [r"\begin{tabular}{" + "l" * min(2, len(cols)) + "r" * max(0, len(cols) - 2) + "}",
              r"\toprule", " & ".join(tex_escape(c) for c in cols) + r" \\", r"\midrule"]
    previous = None
    for row in table.to_dict("records"):
        values = [str(row[c]) for c in cols]
        if group_column in row:
            if previous is not None and row[group_column] != previous:
                lines.append(r"\midrule")
            if row[group_column] == previous:
                values[cols.index(group_column)] = ""
            previous = row[group_column]
        lines.append(" & ".join(tex_escape(v) for v in values) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}" + ("}" if wide else "")]
    text = " ".join(x if x.endswith(".") else x + "." for x in (caption, note) if x)
    if text:
        lines.append(r"\caption{" + tex_escape(text) + "}")
    if label:
        lines.append(r"\label{" + latex_label(label) + "}")
    lines.append(rf"\end{{{env}}}")
    return "\n".join(lines) + "\n"


def latex_label(name: str) -> str:
    """A label LaTeX accepts anywhere: letters, digits, ``:``, ``-`` and ``.``."""
    return "".join(ch if ch.isascii() and (ch.isalnum() or ch in ":-.") else "-" for ch in name)
