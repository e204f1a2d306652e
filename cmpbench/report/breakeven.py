"""What learning costs before it pays: the break-even number of queries of each learned planner.

A learned planner pays once (expert or training data, then training) and then plans each
query faster — or not. Beside the fastest classical (not learned) planner that is *at least as
successful* on the same scenario and split, the break-even number of queries is

    N* = (data generation s + training s) / (classical mean time − learned mean time)

(mean times over successful runs, as in the results tables). It is ``never`` where the learned
planner is not faster than that classical planner or solves nothing; where no classical planner
is as successful, the learned planner wins on success, which no number of queries turns into
time, and N* is left empty with that note. The paper's numbers give the same table from its
reported times, success rates and costs (its Tables and training times).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd

from cmpbench.report.paper import CHECKPOINTS, PAPER_NAME, SCENARIOS, SCENARIO_GROUP, _find, paper_costs, paper_tables
from cmpbench.report.tables import EXCLUDED, sig, tex_fragment, to_latex, to_markdown

LEARNED_PAPER = ("C-NTFields", "P-NTFields", "CoMPNetX")
CLASSICAL_PAPER = ("CBiRRT", "HM")


def checkpoint_cost(planner: str, scenario: str, checkpoints: Path = CHECKPOINTS) -> float:
    """Data generation + training seconds recorded in ``planner``'s checkpoint for ``scenario``
    (NaN where there is none)."""
    meta_file = checkpoints / planner / f"{scenario}.json"
    if not meta_file.is_file():
        return math.nan
    meta = json.loads(meta_file.read_text())
    data_s = _find(meta, "data_generation_s")
    data_s = _find(meta.get("expert", {}), "generation_s") if data_s is None else data_s
    train_s = _find(meta, "training_s")
    return math.nan if train_s is None else (data_s or 0.0) + train_s


def break_even(cost: float, learned_time: float, learned_sr: float,
               classical: list[tuple[str, float, float]]) -> dict:
    """The comparator and N* for one learned planner. ``classical``: ``(name, success %, mean
    time)``. Returns ``comparator``, its success and time, ``saved_s`` and ``break_even``
    (a number of queries, ``"never"``, or ``""`` with a ``note``)."""
    as_good = [c for c in classical if c[1] >= learned_sr and not math.isnan(c[2])]
    if learned_sr == 0 or math.isnan(learned_time):
        return {"comparator": "", "comparator_sr": math.nan, "comparator_time_s": math.nan, "saved_s": math.nan,
                "break_even": "never", "note": "solves no query"}
    if not as_good:
        return {"comparator": "", "comparator_sr": math.nan, "comparator_time_s": math.nan, "saved_s": math.nan,
                "break_even": "", "note": "more successful than every classical planner"}
    name, sr, t = min(as_good, key=lambda c: c[2])
    saved = t - learned_time
    rec = {"comparator": name, "comparator_sr": sr, "comparator_time_s": t, "saved_s": saved}
    if saved <= 0 or math.isnan(cost):
        return {**rec, "break_even": "never" if saved <= 0 else "", "note": "not faster" if saved <= 0 else "no cost recorded"}
    return {**rec, "break_even": cost / saved, "note": ""}


def _is_learned(planner_id: str) -> bool:
    """Whether the registered planner trains (a planner no longer registered counts as classical)."""
    from cmpbench.registry import planners
    from cmpbench.types import CmpbenchError

    try:
        return bool(getattr(planners.resolve(planner_id), "learned", False))
    except (CmpbenchError, ImportError, AttributeError):
        return False


def ours(runs: pd.DataFrame, checkpoints: Path = CHECKPOINTS) -> list[dict]:
    """One record per learned configuration, scenario and split in ``runs``."""
    runs = runs[~runs["status"].isin(EXCLUDED)]
    learned = {pid: _is_learned(pid) for pid in runs["planner"].unique()}
    out = []
    for (scenario, split), rows in runs.groupby(["scenario", "split"], sort=False):
        stats = {}
        for config, g in rows.groupby("config", sort=False):
            ok = g["status"] == "success"
            stats[config] = (g["planner"].iloc[0], 100.0 * ok.mean(), float(g.loc[ok, "time_s"].mean()) if ok.any() else math.nan)
        classical = [(c, sr, t) for c, (pid, sr, t) in stats.items() if not learned[pid]]
        for config, (pid, sr, t) in stats.items():
            if not learned[pid]:
                continue
            cost = checkpoint_cost(pid, scenario, checkpoints)
            out.append({"planner": config, "scenario": scenario, "split": split, "cost_s": cost,
                        "success_pct": sr, "time_s": t, **break_even(cost, t, sr, classical)})
    return out


def paper() -> list[dict]:
    """The same from the paper's tables and training costs (its costs are per scenario group)."""
    tables, costs = paper_tables(), paper_costs()
    cost = {(r["planner"], r["scenario_group"]): r["data_generation_s"] + r["training_s"] for r in costs.to_dict("records")}
    out = []
    for name, rows in tables.groupby("scenario", sort=False):
        scenario = SCENARIOS[name]
        classical = [(r["planner"], r["success_rate_pct"], r["time_mean_s"]) for r in rows.to_dict("records")
                     if r["planner"] in CLASSICAL_PAPER]
        for r in rows.to_dict("records"):
            if r["planner"] not in LEARNED_PAPER:
                continue
            c = cost.get((r["planner"], SCENARIO_GROUP[scenario]), math.nan)
            out.append({"planner": r["planner"], "scenario": scenario, "cost_s": c, "success_pct": r["success_rate_pct"],
                        "time_s": r["time_mean_s"], **break_even(c, r["time_mean_s"], r["success_rate_pct"], classical)})
    return out


def _queries(v) -> str:
    return v if isinstance(v, str) else f"{v:,.0f}"


def side_by_side(our: list[dict], theirs: list[dict]) -> pd.DataFrame:
    """Our test-split records beside the paper's for the same planner and scenario."""
    names = {v: k for k, v in PAPER_NAME.items()}
    paper_by = {(names.get(p["planner"]), p["scenario"]): p for p in theirs}
    rows = []
    for r in our:
        p = paper_by.get((r["planner"], r["scenario"]), {}) if r["split"] == "test" else {}
        rows.append({
            "planner": r["planner"], "scenario": r["scenario"], "split": r["split"],
            "cost (s)": sig(r["cost_s"], 3), "sr (%)": f"{r['success_pct']:.0f}", "time (s)": sig(r["time_s"], 2),
            "best classical at >= sr": r["comparator"] or "–",
            "its sr (%)": "–" if math.isnan(r["comparator_sr"]) else f"{r['comparator_sr']:.0f}",
            "its time (s)": sig(r["comparator_time_s"], 2), "break-even (queries)": _queries(r["break_even"]) or "–",
            "note": r["note"],
            "paper cost (s)": sig(p.get("cost_s", math.nan), 3), "paper sr (%)": _fmt_pct(p.get("success_pct")),
            "paper time (s)": sig(p.get("time_s", math.nan), 2), "paper classical": p.get("comparator") or "–",
            "paper break-even": (_queries(p["break_even"]) or p["note"]) if p else "–"})
    return pd.DataFrame(rows)


def _fmt_pct(v) -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.0f}"


def cumulative_figure(records: list[dict], file_stem: Path) -> list[Path]:
    """Cumulative time (training included) against the number of queries solved: each learned
    planner (solid) beside its classical comparator (dashed), one panel per scenario and split."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from cmpbench.report.figures import save

    shown = [r for r in records if r["comparator"] and not math.isnan(r["cost_s"]) and not math.isnan(r["time_s"])]
    panels = list(dict.fromkeys((r["scenario"], r["split"]) for r in shown))
    if not panels:
        return []
    cols = min(3, len(panels))
    rows = math.ceil(len(panels) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), squeeze=False)
    for ax, (scenario, split) in zip(axes.flat, panels):
        mine = [r for r in shown if (r["scenario"], r["split"]) == (scenario, split)]
        top = max([r["break_even"] for r in mine if not isinstance(r["break_even"], str)] + [1e3]) * 10
        n = np.logspace(0, math.log10(top), 200)
        for i, r in enumerate(mine):
            ax.plot(n, r["cost_s"] + n * r["time_s"], color=f"C{i}", label=f"{r['planner']} (incl. training)")
            ax.plot(n, n * r["comparator_time_s"], color=f"C{i}", ls="--", label=f"{r['comparator']}")
            if not isinstance(r["break_even"], str):
                ax.axvline(r["break_even"], color=f"C{i}", lw=0.6, ls=":")
        ax.set(xscale="log", yscale="log", xlabel="queries solved", ylabel="cumulative time (s)", title=f"{scenario} ({split})")
        ax.legend(fontsize=6)
    for ax in list(axes.flat)[len(panels):]:
        ax.axis("off")
    fig.tight_layout()
    return save(fig, file_stem)


CAPTION = ("Break-even number of queries: (data generation + training time) / (classical mean time - learned mean "
           "time), against the fastest classical planner with at least the learned planner's success rate; times are "
           "means over successful runs. never: not faster, or solves nothing. The paper's columns apply the same "
           "rule to its reported times, success rates and costs (per scenario group).")


def write_breakeven(directory: Path, runs: pd.DataFrame, out: Path) -> list[Path]:
    """``breakeven.csv``, ``.md``, ``.tex`` and ``figures/breakeven.{png,pdf}``."""
    records = ours(runs)
    files = [out / "breakeven.csv", out / "breakeven.md", out / "breakeven.tex"]
    pd.DataFrame(records).to_csv(files[0], index=False)
    if not records:
        files[1].write_text("# What learning costs before it pays\n\nNo learned planner in these results.\n")
        files[2].write_text("")
        return files
    table = side_by_side(records, paper())
    files[1].write_text("\n".join(["# What learning costs before it pays", "", CAPTION, "", to_markdown(table), "",
                                   "![cumulative time](figures/breakeven.png)", ""]))
    tex = []
    for split, g in table.groupby("split", sort=False):
        # One table per split, by scenario; the paper's columns only where it reports numbers.
        shown = g.drop(columns=["note", "split"])
        shown = shown[[c for c in shown.columns if not (c.startswith("paper") and shown[c].eq("–").all())]]
        tex.append(to_latex(shown, caption=f"What learning costs before it pays ({split} split)",
                            label="tab:breakeven" if not tex else f"tab:breakeven-{split}", note=CAPTION,
                            keys=["planner"]))
    files[2].write_text(tex_fragment(tex))
    return files + cumulative_figure(records, out / "figures" / "breakeven")
