"""Paired comparisons of two planners on the same queries.

Means with their spread hide how often one planner beat another on the *same* query. Here two
planner configurations are compared on the queries both attempted (same scenario, split and
query id):

* **success**: wins / ties / losses (A solved and B not / both or neither / B solved and A not),
  and McNemar's exact test — a two-sided binomial test of the discordant pairs against 1/2
  (McNemar 1947; the exact form for small counts, e.g. Fagerland et al. 2013);
* **time** and **length**, on the queries both solved: wins / ties / losses (A faster or
  shorter), the Wilcoxon signed-rank test on the paired differences (two-sided, scipy), and the
  median of the paired ratios A / B.

A planner that ran several repetitions of a query (sampling planners, different seeds) enters
as one pair per query: it solved the query if it solved at least half its repetitions, and its
time and length are the medians over its successful repetitions. Rows a planner could not
attempt (``skipped``, ``invalid_query``) are not pairs.
"""
from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from cmpbench.report.tables import EXCLUDED, sig, tex_fragment, to_latex, to_markdown
from cmpbench.types import CmpbenchError

KEY = ["scenario", "split", "query_id"]
#: Relative difference below which two times or lengths are a tie (identical deterministic paths).
TIE_RTOL = 1e-9


def per_query(runs: pd.DataFrame, config: str) -> pd.DataFrame:
    """One row per attempted query of ``config``: ``solved``, ``time_s``, ``length`` (medians
    over its successful repetitions) indexed by scenario, split and query id."""
    rows = runs[(runs["config"] == config) & ~runs["status"].isin(EXCLUDED)]
    ok = rows["status"] == "success"
    out = rows.assign(ok=ok).groupby(KEY, sort=False).agg(solved=("ok", "mean"))
    out["solved"] = out["solved"] >= 0.5
    medians = rows[ok].groupby(KEY, sort=False)[["time_s", "length"]].median()
    return out.join(medians)


def mcnemar_exact(a_only: int, b_only: int) -> float:
    """Two-sided exact McNemar p-value from the discordant pair counts."""
    n = a_only + b_only
    return 1.0 if n == 0 else float(stats.binomtest(a_only, n, 0.5).pvalue)


def wilcoxon_p(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p-value of the paired differences (1 where all tie)."""
    diff = np.asarray(a, float) - np.asarray(b, float)
    diff = diff[np.abs(diff) > TIE_RTOL * np.maximum(np.abs(a), np.abs(b))]
    return 1.0 if len(diff) == 0 else float(stats.wilcoxon(diff).pvalue)


def _wtl(a: np.ndarray, b: np.ndarray) -> tuple[int, int, int]:
    """(A smaller, tie, B smaller)."""
    tie = np.abs(a - b) <= TIE_RTOL * np.maximum(np.abs(a), np.abs(b))
    return int(((a < b) & ~tie).sum()), int(tie.sum()), int(((a > b) & ~tie).sum())


def compare(runs: pd.DataFrame, a: str, b: str) -> list[dict]:
    """Paired statistics of configs ``a`` and ``b``, one dict per (scenario, split) both ran."""
    pa, pb = per_query(runs, a), per_query(runs, b)
    both = pa.add_suffix("_a").join(pb.add_suffix("_b"), how="inner")
    out = []
    for (scenario, split), g in both.groupby(level=["scenario", "split"], sort=False):
        sa, sb = g["solved_a"].to_numpy(), g["solved_b"].to_numpy()
        rec = {"scenario": scenario, "split": split, "A": a, "B": b, "pairs": len(g),
               "success_wins": int((sa & ~sb).sum()), "success_ties": int((sa == sb).sum()),
               "success_losses": int((~sa & sb).sum())}
        rec["success_p"] = mcnemar_exact(rec["success_wins"], rec["success_losses"])
        solved = g[sa & sb]
        rec["both_solved"] = len(solved)
        for metric in ("time_s", "length"):
            x, y = solved[f"{metric}_a"].to_numpy(float), solved[f"{metric}_b"].to_numpy(float)
            w, t, l_ = _wtl(x, y) if len(x) else (0, 0, 0)
            name = metric.removesuffix("_s")
            rec.update({f"{name}_wins": w, f"{name}_ties": t, f"{name}_losses": l_,
                        f"{name}_p": wilcoxon_p(x, y) if len(x) else math.nan,
                        f"{name}_median_ratio": float(np.median(x / y)) if len(x) else math.nan})
        out.append(rec)
    return out


def paper_time_ratio(scenario: str, a_planner: str, a_params: dict, b_planner: str, b_params: dict) -> float:
    """The paper's mean-time ratio A / B on ``scenario`` where both map to a paper row, else NaN."""
    from cmpbench.report.paper import PLANNERS, SCENARIOS, paper_tables

    names = {v: k for k, v in SCENARIOS.items()}
    if scenario not in names:
        return math.nan
    rows = paper_tables()
    rows = rows[rows["scenario"] == names[scenario]]

    def time_of(pid, params):
        hit = [r["time_mean_s"] for r in rows.to_dict("records") if PLANNERS[r["planner"]](pid, params)]
        return hit[0] if hit else math.nan
    ta, tb = time_of(a_planner, a_params), time_of(b_planner, b_params)
    return ta / tb if tb else math.nan


def _wtl_text(r: dict, name: str) -> str:
    return f"{r[f'{name}_wins']}/{r[f'{name}_ties']}/{r[f'{name}_losses']}"


def _p(p: float) -> str:
    return "–" if math.isnan(p) else ("<0.001" if p < 1e-3 else f"{p:.3f}")


def display(records: list[dict]) -> pd.DataFrame:
    """The human table of :func:`compare` records (W/T/L = A better / tie / B better)."""
    return pd.DataFrame([{
        "scenario": r["scenario"], "split": r["split"], "A": r["A"], "B": r["B"], "pairs": r["pairs"],
        "success W/T/L": _wtl_text(r, "success"), "McNemar p": _p(r["success_p"]), "both solved": r["both_solved"],
        "time W/T/L": _wtl_text(r, "time"), "time p": _p(r["time_p"]),
        "time A/B median": sig(r["time_median_ratio"], 2),
        "paper time A/B": sig(r.get("paper_time_ratio", math.nan), 2),
        "length W/T/L": _wtl_text(r, "length"), "length p": _p(r["length_p"]),
        "length A/B median": sig(r["length_median_ratio"], 3)} for r in records])


def with_paper_ratio(runs: pd.DataFrame, records: list[dict]) -> list[dict]:
    """Add the paper's time ratio A / B to each record where both map to a paper row."""
    params = dict(zip(runs["config"], runs["params"].fillna("{}")))
    planner = dict(zip(runs["config"], runs["planner"]))
    for r in records:
        r["paper_time_ratio"] = paper_time_ratio(r["scenario"], planner[r["A"]], json.loads(params[r["A"]]),
                                                 planner[r["B"]], json.loads(params[r["B"]]))
    return records


def all_pairs(runs: pd.DataFrame) -> list[dict]:
    """:func:`compare` for every pair of configurations that share a scenario."""
    records = []
    for _, rows in runs.groupby("scenario", sort=False):
        for a, b in itertools.combinations(list(dict.fromkeys(rows["config"])), 2):
            records += compare(rows, a, b)
    return with_paper_ratio(runs, records)


CAPTION = ("Paired comparisons on the queries both planners attempted. W/T/L: A better / tie / B better "
           "(success: A solved and B not; time, length: on the queries both solved). p: McNemar's exact test "
           "(success), Wilcoxon signed-rank (time, length), two-sided. A/B median: median of the paired ratios; "
           "paper time A/B: the paper's ratio of mean times.")


def write_paired(directory: Path, runs: pd.DataFrame, out: Path) -> list[Path]:
    """``paired.csv``, ``paired.md``, ``paired.tex``: every pair of planners per scenario and split."""
    records = all_pairs(runs)
    files = [out / "paired.csv", out / "paired.md", out / "paired.tex"]
    pd.DataFrame(records).to_csv(files[0], index=False)
    table = display(records) if records else pd.DataFrame()
    md = ["# Paired comparisons", "", CAPTION, ""]
    tex = []
    for (scenario, split), g in (table.groupby(["scenario", "split"], sort=False) if records else []):
        md += [f"## {scenario} ({split})", "", to_markdown(g.drop(columns=["scenario", "split"])), ""]
        shown = g.drop(columns=["scenario", "split"]).assign(A="A = " + g["A"])   # rows under their A, one rule each
        tex.append(to_latex(shown, caption=f"{scenario} ({split}): paired comparisons",
                            label=f"tab:paired-{scenario}-{split}", note=CAPTION, group_column="A"))
    files[1].write_text("\n".join(md))
    files[2].write_text(tex_fragment(tex))
    return files


def compare_text(directory: Path, a: str, b: str) -> str:
    """What ``cmpbench compare DIR A B`` prints: the Markdown table of :func:`compare`."""
    from cmpbench.results import read_runs

    runs = read_runs(Path(directory))
    known = set(runs["config"])
    for c in (a, b):
        if c not in known:
            raise CmpbenchError(f"no rows for planner {c!r} in {directory}/runs.csv; use one of: "
                                f"{', '.join(sorted(known))}")
    records = with_paper_ratio(runs, compare(runs, a, b))
    if not records:
        return f"{a} and {b} attempted no query in common\n"
    return CAPTION + "\n\n" + to_markdown(display(records))
