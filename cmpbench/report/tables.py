"""Summary statistics and tables: pure functions of the rows in ``runs.csv``.

Per cell (group × scenario × planner config): success rate with a Wilson 95 % interval over
every attempted run (timeouts and crashes count as failures), and time / length / margin of
the *successful* runs as mean ± std (the paper's format) and median [IQR]. The time of failed
runs is reported in its own column, never averaged in silently. Rows that were not attempts —
``skipped`` (planner does not apply) and ``invalid_query`` — are counted apart in ``n_excluded``.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

EXCLUDED = ("skipped", "invalid_query")
CELL = ["group", "scenario", "config"]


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
        return {f"{prefix}_{k}": math.nan for k in ("mean", "std", "median", "q25", "q75")}
    return {f"{prefix}_mean": v.mean(), f"{prefix}_std": v.std(ddof=1) if len(v) > 1 else 0.0,
            f"{prefix}_median": float(np.median(v)), f"{prefix}_q25": float(np.percentile(v, 25)),
            f"{prefix}_q75": float(np.percentile(v, 75))}


def summarize(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per cell with counts, success rate + CI and the statistics above."""
    out = []
    for (group, scenario, config), cell in runs.groupby(CELL, sort=False):
        attempted = cell[~cell["status"].isin(EXCLUDED)]
        ok = attempted[attempted["status"] == "success"]
        failed = attempted[attempted["status"] != "success"]
        n, k = len(attempted), len(ok)
        lo, hi = wilson_interval(k, n)
        rec = {"group": group, "scenario": scenario, "config": config, "planner": cell["planner"].iloc[0],
               "n": n, "n_success": k, "success_rate_pct": 100 * k / n if n else math.nan,
               "sr_ci_low_pct": 100 * lo, "sr_ci_high_pct": 100 * hi, "n_excluded": len(cell) - n,
               "n_queries": cell["query_id"].nunique(), "n_repetitions": cell["repetition"].nunique(),
               **_stats(ok["time_s"], "time_s"), **_stats(ok["length"], "length"), **_stats(ok["margin"], "margin"),
               "failed_time_s_median": float(failed["time_s"].median()) if failed["time_s"].notna().any() else math.nan,
               "setup_s_median": float(cell["setup_s"].median()) if cell["setup_s"].notna().any() else math.nan}
        for status, count in cell["status"].value_counts().items():
            rec[f"n_{status}"] = int(count)
        if n == 0:
            rec["note"] = "; ".join(sorted(set(cell["reason"].dropna().astype(str))))[:200]
        out.append(rec)
    return pd.DataFrame(out)


def _pm(mean: float, std: float, digits: int) -> str:
    return "–" if math.isnan(mean) else f"{mean:.{digits}f} ± {std:.{digits}f}"


def _miqr(med: float, lo: float, hi: float, digits: int) -> str:
    return "–" if math.isnan(med) else f"{med:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def display_table(summary: pd.DataFrame) -> pd.DataFrame:
    """The human table: the paper's columns plus median [IQR], CI and n."""
    rows = []
    for r in summary.to_dict("records"):
        if r["n"] == 0:
            rows.append({"scenario": r["scenario"], "planner": r["config"], "time (s)": "–", "time median [IQR]": "–",
                         "length": "–", "margin": "–", "sr (%)": f"skipped: {r.get('note', '')}"[:60],
                         "sr 95% CI": "–", "n": 0})
            continue
        rows.append({
            "scenario": r["scenario"], "planner": r["config"],
            "time (s)": _pm(r["time_s_mean"], r["time_s_std"], 3),
            "time median [IQR]": _miqr(r["time_s_median"], r["time_s_q25"], r["time_s_q75"], 3),
            "length": _pm(r["length_mean"], r["length_std"], 2),
            "margin": _pm(r["margin_mean"], r["margin_std"], 3),
            "sr (%)": f"{r['success_rate_pct']:.0f}",
            "sr 95% CI": f"[{r['sr_ci_low_pct']:.0f}, {r['sr_ci_high_pct']:.0f}]",
            "n": f"{r['n']}" + (f" (+{r['n_excluded']} excl.)" if r["n_excluded"] else ""),
            "failures": ", ".join(f"{s} {int(r[f'n_{s}'])}" for s in ("invalid_path", "no_solution", "timeout", "crash")
                                  if r.get(f"n_{s}", 0) and not math.isnan(r.get(f"n_{s}", 0))) or "–",
        })
    return pd.DataFrame(rows)


def to_markdown(table: pd.DataFrame) -> str:
    cols = list(table.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    lines += ["| " + " | ".join(str(v) for v in row) + " |" for row in table.itertuples(index=False)]
    return "\n".join(lines) + "\n"


def _tex_escape(s: str) -> str:
    for a, b in (("\\", r"\textbackslash{}"), ("&", r"\&"), ("%", r"\%"), ("_", r"\_"), ("#", r"\#"),
                 ("±", r"$\pm$"), ("–", "--"), ("[", "{[}"), ("]", "{]}")):
        s = s.replace(a, b)
    return s


def to_latex(table: pd.DataFrame, caption: str = "", label: str = "") -> str:
    """A booktabs table (needs ``\\usepackage{booktabs}``), with no pandas styling dependency."""
    cols = list(table.columns)
    lines = [r"\begin{table}[t]", r"\centering", r"\small", r"\begin{tabular}{" + "l" * 2 + "r" * (len(cols) - 2) + "}",
             r"\toprule", " & ".join(_tex_escape(c) for c in cols) + r" \\", r"\midrule"]
    lines += [" & ".join(_tex_escape(str(v)) for v in row) + r" \\" for row in table.itertuples(index=False)]
    lines += [r"\bottomrule", r"\end{tabular}"]
    if caption:
        lines.append(r"\caption{" + _tex_escape(caption) + "}")
    if label:
        lines.append(r"\label{" + label + "}")
    lines.append(r"\end{table}")
    return "\n".join(lines) + "\n"
