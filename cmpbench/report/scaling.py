"""Scaling: success and planning time against ambient dimension on the implicit chain.

The chain of OMPL's ``ConstrainedPlanningImplicitChain`` demo (Kingston, Moll & Kavraki, IJRR
2019) has ``L`` balls in R³, so its ambient dimension is ``3L``; scenario ids carry the dials
(``chain-l{L}-w{W}-e{E}-v1``). Rows of one series (same walls, extras and split) at two or more
lengths give, per planner configuration:

* ``scaling.md`` / ``scaling.csv`` / ``scaling.tex``: success rate over all attempts (failures
  and timeouts included) and the median [IQR] time of the successful attempts, per dimension;
* ``figures/scaling_<series>``: median time to success against dimension (log–log, hollow
  markers where fewer than half of the attempts succeeded) over success against dimension;
* ``scaling_exponents.csv``: the growth exponent ``k`` of ``time ∝ dim^k``, the least-squares
  slope of log median time against log dimension over the dimensions where the configuration
  succeeded in at least half of its attempts. It needs :data:`MIN_FIT_POINTS` such dimensions
  (two points fit any line exactly, so they would test nothing); otherwise it is ``n/a`` with
  the reason. The median time is over successes only, so the exponent describes the solved
  runs and must be read together with the success column;
* ``scaling_training.csv``: the data-generation and training time each learned planner's
  committed checkpoint records, per chain size, and where the learned planners stop and why:
  a size without a checkpoint is named, with the reason recorded in ``untrained.csv`` beside
  the checkpoints (what was tried) when there is one.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pandas as pd

from cmpbench.report.tables import EXCLUDED, sig, to_latex, to_markdown

CHAIN_ID = re.compile(r"^chain-l(?P<links>\d+)-w(?P<walls>\d+)-e(?P<extra>\d+)-v\d+$")
#: Dimensions with ≥ this success rate (%) enter the growth fit.
FIT_MIN_SUCCESS_PCT = 50.0
#: Fewest dimensions a growth exponent is fitted on.
MIN_FIT_POINTS = 3
LEARNED = ("cntfields", "pntfields", "compnetx")
FIGURE_CAPTION = ("Median planning time of the successful attempts against the chain's ambient dimension 3L "
                  "(log–log; a hollow marker: fewer than half of the attempts succeeded), and the success rate "
                  "over all attempts below.")


def chain_rows(runs: pd.DataFrame) -> pd.DataFrame:
    """The attempted rows on chain scenarios, with ``links``, ``walls``, ``extra`` and ``dim``."""
    dials = runs["scenario"].astype(str).str.extract(CHAIN_ID)
    keep = dials["links"].notna() & ~runs["status"].isin(EXCLUDED)
    rows = runs[keep].copy()
    for col in ("links", "walls", "extra"):
        rows[col] = dials.loc[keep, col].astype(int)
    rows["dim"] = 3 * rows["links"]
    return rows


def series(rows: pd.DataFrame):
    """``(name, rows)`` per (walls, extra, split) with at least two chain lengths."""
    for (walls, extra, split), g in rows.groupby(["walls", "extra", "split"], sort=True):
        if g["links"].nunique() >= 2:
            yield f"chain-w{walls}-e{extra}" + ("" if split == "test" else f"-{split}"), g


def per_dimension(rows: pd.DataFrame) -> pd.DataFrame:
    """One row per configuration × dimension: attempts, successes, success rate, time quartiles."""
    out = []
    for (config, dim), g in rows.groupby(["config", "dim"], sort=False):
        ok = g.loc[g["status"] == "success", "time_s"].dropna().to_numpy(float)
        q = np.percentile(ok, [25, 50, 75]) if len(ok) else [math.nan] * 3
        out.append({"config": config, "planner": g["planner"].iloc[0], "links": int(g["links"].iloc[0]), "dim": dim,
                    "n": len(g), "n_success": len(ok), "success_rate_pct": 100 * len(ok) / len(g),
                    "n_queries": g["query_id"].nunique(), "n_repetitions": g["repetition"].nunique(),
                    "budget_s": float(g["budget_s"].max()), "time_s_q25": q[0], "time_s_median": q[1],
                    "time_s_q75": q[2]})
    table = pd.DataFrame(out)
    order = {c: i for i, c in enumerate(dict.fromkeys(rows["config"]))}
    return table.sort_values(["config", "dim"], key=lambda s: s.map(order) if s.name == "config" else s,
                             ignore_index=True)


def growth_exponent(table: pd.DataFrame) -> dict:
    """The fit of one configuration's rows of :func:`per_dimension`: ``exponent`` (slope of log
    median time on log dimension), ``r2``, the dimensions used, or ``note`` saying why not."""
    fit = table[(table["success_rate_pct"] >= FIT_MIN_SUCCESS_PCT) & table["time_s_median"].gt(0)]
    dims = fit["dim"].to_numpy(float)
    rec = {"points": len(fit), "dim_min": int(dims.min()) if len(dims) else None,
           "dim_max": int(dims.max()) if len(dims) else None, "exponent": math.nan, "r2": math.nan, "note": ""}
    if len(fit) < MIN_FIT_POINTS:
        rec["note"] = (f"n/a: {len(fit)} dimension(s) with ≥ {FIT_MIN_SUCCESS_PCT:.0f} % success "
                       f"of {len(table)} run, {MIN_FIT_POINTS} needed")
        return rec
    x, y = np.log(dims), np.log(fit["time_s_median"].to_numpy(float))
    slope, intercept = np.polyfit(x, y, 1)
    resid = y - (slope * x + intercept)
    spread = float(((y - y.mean()) ** 2).sum())
    rec.update(exponent=float(slope), r2=1 - float((resid ** 2).sum()) / spread if spread > 0 else 1.0)
    gaps = sorted(int(d) for d in set(table["dim"]) - set(fit["dim"]) if dims.min() < d < dims.max())
    if gaps:   # the fit spans dimensions where the planner mostly failed: say so beside the number
        rec["note"] = f"fit skips dim {', '.join(map(str, gaps))} (below {FIT_MIN_SUCCESS_PCT:.0f} % success)"
    return rec


def exponents(table: pd.DataFrame) -> pd.DataFrame:
    rows = [{"config": config, **growth_exponent(g)} for config, g in table.groupby("config", sort=False)]
    return pd.DataFrame(rows, columns=["config", "exponent", "r2", "points", "dim_min", "dim_max", "note"])


def scaling_figure(table: pd.DataFrame, name: str, stem: Path) -> list[Path]:
    from cmpbench.report.figures import legend_outside, plt, save

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(3.6, 4.4), sharex=True, height_ratios=(3, 2))
    for k, (config, g) in enumerate(table.groupby("config", sort=False)):
        color, solid = f"C{k % 10}", g["success_rate_pct"] >= FIT_MIN_SUCCESS_PCT
        timed = g[g["time_s_median"].notna()]
        top.plot(timed["dim"], timed["time_s_median"], color=color, lw=1.2, label=config)
        top.scatter(timed["dim"], timed["time_s_median"], s=16, color=color,
                    facecolors=[color if s else "none" for s in solid[timed.index]])
        bottom.plot(g["dim"], g["success_rate_pct"], color=color, lw=1.2, marker="o", ms=3)
    dims = sorted(table["dim"].unique())
    top.set_xscale("log")
    if table["time_s_median"].notna().any():
        top.set_yscale("log")
    else:   # nothing to draw on a log axis
        top.text(0.5, 0.5, "no successful attempt", transform=top.transAxes, ha="center", fontsize=8)
    top.set_ylabel("median time to success (s)")
    top.set_title(f"{name}: planning time against dimension", fontsize=8)
    top.grid(True, which="both", alpha=0.3)
    legend_outside(top)
    bottom.set_xticks(dims, [str(d) for d in dims], fontsize=7)
    bottom.minorticks_off()
    bottom.set_ylim(-3, 103)
    bottom.set_xlabel("ambient dimension 3L")
    bottom.set_ylabel("success (%)")
    bottom.grid(True, alpha=0.3)
    return save(fig, stem)


def display(table: pd.DataFrame) -> pd.DataFrame:
    """The human table: one block of rows per configuration."""
    def miqr(r):
        return "–" if math.isnan(r["time_s_median"]) else \
            f"{sig(r['time_s_median'])} [{sig(r['time_s_q25'])}, {sig(r['time_s_q75'])}]"

    return pd.DataFrame([{"planner": r["config"], "L": r["links"], "dim": r["dim"],
                          "success (%)": f"{r['success_rate_pct']:.0f}",
                          "runs": f"{r['n']} ({r['n_queries']} q × {r['n_repetitions']})",
                          "median time [IQR] (s)": miqr(r)} for r in table.to_dict("records")])


def _exponent_text(r: dict) -> str:
    if math.isnan(r["exponent"]):
        return r["note"]
    return (f"k = {r['exponent']:.2f} (R² {r['r2']:.2f}) over dim {int(r['dim_min'])}–{int(r['dim_max'])}, "
            f"{r['points']} dimensions" + (f"; {r['note']}" if r["note"] else ""))


# ----------------------------------------------------------------------------- learned planners
def training_times(checkpoints: Path | None = None) -> pd.DataFrame:
    """Data-generation and training seconds of every committed chain checkpoint."""
    from cmpbench.report.paper import CHECKPOINTS, training_costs

    costs = training_costs(checkpoints or CHECKPOINTS)
    rows = []
    for r in costs.to_dict("records") if len(costs) else []:
        m = CHAIN_ID.match(str(r["scenario"]))
        if not m:
            continue
        num = {k: (float(r[f"ours {k} (s)"]) if r[f"ours {k} (s)"] != "–" else math.nan)
               for k in ("data generation", "training")}
        rows.append({"planner": r["planner"], "scenario": r["scenario"], "links": int(m["links"]),
                     "walls": int(m["walls"]), "extra": int(m["extra"]), "dim": 3 * int(m["links"]),
                     "data_generation_s": num["data generation"], "training_s": num["training"]})
    return pd.DataFrame(rows, columns=["planner", "scenario", "links", "walls", "extra", "dim", "data_generation_s",
                                       "training_s"])


def untrained_reasons(checkpoints: Path | None = None) -> dict[tuple[str, str], str]:
    """``(planner, scenario) → why no checkpoint``, from ``untrained.csv`` beside the checkpoints."""
    from cmpbench.report.paper import CHECKPOINTS

    file = (checkpoints or CHECKPOINTS) / "untrained.csv"
    if not file.is_file():
        return {}
    return {(r["planner"], r["scenario"]): r["reason"] for r in pd.read_csv(file).to_dict("records")}


def learned_coverage(rows: pd.DataFrame, trained: pd.DataFrame, reasons: dict) -> list[str]:
    """Per learned planner, the chain sizes of the series it ran on and where it stops, and why."""
    scenarios = rows.drop_duplicates("scenario").sort_values("links")[["scenario", "links"]].to_records(index=False)
    lines = []
    for planner in LEARNED:
        have = set(trained.loc[trained["planner"] == planner, "scenario"])
        ran = set(rows.loc[rows["planner"] == planner, "scenario"])
        noted = {s for p, s in reasons if p == planner}
        if not (have | ran | noted) & set(rows["scenario"]):
            continue
        done = [int(L) for s, L in scenarios if s in ran]
        missing = [(s, int(L)) for s, L in scenarios if s not in ran]
        text = f"- `{planner}` ran at L ∈ {{{', '.join(map(str, done)) or '–'}}}"
        why: dict[str, list[int]] = {}
        for s, L in missing:
            reason = reasons.get((planner, s)) or ("checkpoint committed, but these results have no rows of it"
                                                   if s in have else "no committed checkpoint")
            why.setdefault(reason, []).append(L)
        for reason, sizes in why.items():
            text += f"; not at L ∈ {{{', '.join(map(str, sizes))}}}: {reason}"
        lines.append(text + ".")
    return lines


# ----------------------------------------------------------------------------- section
def write_scaling(directory: Path, runs: pd.DataFrame, out: Path) -> list[Path]:
    """The scaling section (see the module docstring); nothing when no chain series has two lengths."""
    rows = chain_rows(runs)
    found = list(series(rows))
    if not found:
        return []
    files = [out / "scaling.md", out / "scaling.csv", out / "scaling.tex", out / "scaling_exponents.csv",
             out / "scaling_training.csv"]
    trained = training_times()
    reasons = untrained_reasons()
    md = ["# Scaling with dimension", "",
          "The implicit chain (OMPL's `ConstrainedPlanningImplicitChain` problem) at several lengths L: ambient "
          "dimension 3L. Success over every attempt (timeouts and failures included); time is the median [IQR] of "
          f"the successful attempts. Growth exponent k: least-squares slope of log median time on log dimension "
          f"over the dimensions with ≥ {FIT_MIN_SUCCESS_PCT:.0f} % success ({MIN_FIT_POINTS} or more needed).", ""]
    tables, fits, tex = [], [], []
    for name, g in found:
        table = per_dimension(g)
        fit = exponents(table)
        tables.append(table.assign(series=name))
        fits.append(fit.assign(series=name))
        files += scaling_figure(table, name, out / "figures" / f"scaling_{name}")
        budgets = ", ".join(f"{b:g}" for b in sorted(table["budget_s"].unique()))
        md += [f"## {name}", "", f"![{name}](figures/scaling_{name}.png)", "",
               f"{FIGURE_CAPTION} Budget per query: {budgets} s.", "", to_markdown(display(table)), "", "Growth exponents:", ""]
        md += [f"- `{r['config']}`: {_exponent_text(r)}" for r in fit.to_dict("records")] + [""]
        md += ["Learned planners:", ""] + (learned_coverage(g, trained, reasons) or ["- none in these rows."]) + [""]
        tex.append(to_latex(display(table), caption=f"{name}: success and median planning time [IQR] against "
                            f"ambient dimension (budget {budgets} s per query)", label=f"tab:scaling-{name}",
                            group_column="planner"))
        shown = fit.assign(k=[r["note"] if math.isnan(r["exponent"]) else f"{r['exponent']:.2f}"
                              for r in fit.to_dict("records")],
                           dims=["–" if math.isnan(r["exponent"]) else f"{int(r['dim_min'])}–{int(r['dim_max'])}"
                                 + (" (gaps)" if r["note"] else "") for r in fit.to_dict("records")])
        tex.append(to_latex(shown[["config", "k", "dims"]].rename(columns={"config": "planner", "k": "exponent k",
                                                                           "dims": "dimensions fitted"}),
                            caption=f"{name}: growth exponent k of median time to success, time ∝ dim^k",
                            label=f"tab:scaling-exponents-{name}", group_column=None))
    chain_trained = trained[trained["scenario"].isin(rows["scenario"])]
    md += ["## Training time of the learned planners", ""]
    if len(chain_trained):
        shown = chain_trained.assign(**{"data generation (s)": chain_trained["data_generation_s"].map(sig),
                                        "training (s)": chain_trained["training_s"].map(sig)})
        md += ["From each committed checkpoint's metadata (CPU training).", "",
               to_markdown(shown[["planner", "scenario", "dim", "data generation (s)", "training (s)"]]), ""]
    else:
        md += ["No committed checkpoint of a learned planner for these chain scenarios.", ""]
    pd.concat(tables, ignore_index=True).to_csv(files[1], index=False)
    pd.concat(fits, ignore_index=True).to_csv(files[3], index=False)
    chain_trained.to_csv(files[4], index=False)
    files[0].write_text("\n".join(md))
    files[2].write_text("\n".join(tex))
    return files
