"""Dials: success and planning time against a scenario family's dial, with confidence intervals.

The families of OMPL's constrained-planning demos (Kingston, Moll & Kavraki, IJRR 2019) carry
their dials in their ids. Rows of one series (the other dials, the version and the split fixed)
at two or more values of a dial give, per planner configuration:

* **length** (``chain-l{L}-w{W}-e{E}-v{V}``, ambient dimension ``3L``; ``W = 0`` is the wall-free
  dial): ``scaling.md`` / ``scaling.csv`` / ``scaling.tex`` and ``figures/scaling_<series>``;
* **extra equations** (``chain-l{L}-…-e{E}``, codimension ``L + E``) and **maze size**
  (``torus-maze-n{n}``): the same tables and figures, without a growth fit.

Statistics (every attempt counts; a timeout or failure is an unsolved attempt):

* **success** with its Wilson 95 % interval;
* **time to solve**: quartiles over *all* attempts, an unsolved one counting as slower than any
  solve (``> budget``), so the median is defined where at least half solve and does not drop
  when the hard queries fail (a median over the successes alone would);
* **growth exponent** ``k`` of ``median time ∝ dim^k``: the least-squares slope of log median
  time to solve on log dimension over the dimensions whose median falls on a solve (over half
  solved; :data:`MIN_FIT_POINTS` or more; two points fit any line), with a 95 % bootstrap
  interval: :data:`BOOTSTRAP` resamples of the queries (with replacement, each dimension's
  on its own, a query with all its attempts), the fit redone on each. A resampled median that
  falls on an unsolved attempt takes the budget (a lower bound on it); the share of such
  resamples is reported (``censored``);
* **largest dimension solved at ≥ 50 %** (of the dimensions run).

``scaling_exponents.csv`` holds the fits; ``scaling_training.csv`` the data-generation and
training time of each learned planner's committed chain checkpoint, and the report names the
sizes without one and why (``untrained.csv`` beside the checkpoints).
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pandas as pd

from cmpbench.report.tables import EXCLUDED, sig, to_latex, to_markdown, wilson_interval

CHAIN_ID = re.compile(r"^chain-l(?P<links>\d+)-w(?P<walls>\d+)-e(?P<extra>\d+)-v(?P<version>\d+)$")
TORUS_ID = re.compile(r"^torus-maze-n(?P<cells>\d+)-v(?P<version>\d+)$")
#: A dimension with at least this success rate (%) counts as solved (the largest one solved).
SOLVED_PCT = 50.0
#: Fewest dimensions a growth exponent is fitted on.
MIN_FIT_POINTS = 3
#: Bootstrap resamples of the growth exponent, and their seed (the report is deterministic).
BOOTSTRAP, BOOTSTRAP_SEED = 2000, 0
LEARNED = ("cntfields", "pntfields", "compnetx")
#: Stands in for an unsolved attempt's time in quantiles (above any time); a quantile that
#: interpolates towards it (at least a 1e-10 share of it) falls on an unsolved attempt: inf.
_UNSOLVED = 1e300
_ON_UNSOLVED = _UNSOLVED * 1e-10
FIGURE_CAPTION = ("Median time to solve against the dial (every attempt; an unsolved one counts as slower than any "
                  "solve), its bars the interquartile range (to the top where fewer than three quarters solve), only "
                  "where at least half solve; below, success with its Wilson 95 % interval.")


# ------------------------------------------------------------------------------ the series
def chain_rows(runs: pd.DataFrame) -> pd.DataFrame:
    """The attempted rows on chain scenarios, with ``links``, ``walls``, ``extra``, ``version``,
    ``dim`` (3L) and ``codim`` (L + E)."""
    return _dial_rows(runs, CHAIN_ID).assign(dim=lambda r: 3 * r["links"], codim=lambda r: r["links"] + r["extra"])


def _dial_rows(runs: pd.DataFrame, pattern: re.Pattern) -> pd.DataFrame:
    dials = runs["scenario"].astype(str).str.extract(pattern)
    keep = dials.iloc[:, 0].notna() & ~runs["status"].isin(EXCLUDED)
    rows = runs[keep].copy()
    for col in dials.columns:
        rows[col] = dials.loc[keep, col].astype(int)
    return rows


def series(rows: pd.DataFrame):
    """``(name, rows)`` per chain length series: (walls, extra, version, split) with two or more
    lengths."""
    yield from _series(rows, ["walls", "extra", "version", "split"], "links",
                       lambda w, e, v: f"chain-w{w}-e{e}-v{v}")


def _series(rows: pd.DataFrame, keys: list[str], dial: str, name):
    for key, g in rows.groupby(keys, sort=True):
        if g[dial].nunique() >= 2:
            *dials, split = key
            yield name(*dials) + ("" if split == "test" else f"-{split}"), g


def time_quartiles(times: np.ndarray, solved: np.ndarray) -> np.ndarray:
    """Quartiles of the time to solve, ``[3]``: ``inf`` where a quartile falls on (or between a
    solve and) an unsolved attempt — with an even count and exactly half solved, the median too."""
    x = np.where(solved, times, _UNSOLVED)
    q = np.percentile(x, [25, 50, 75])
    return np.where(q >= _ON_UNSOLVED, np.inf, q)


def per_dimension(rows: pd.DataFrame, dial: str = "dim") -> pd.DataFrame:
    """One row per configuration × dial value: attempts, successes, success rate with its Wilson
    interval, quartiles of the time to solve, the budget."""
    out = []
    for (config, x), g in rows.groupby(["config", dial], sort=False):
        solved = (g["status"] == "success").to_numpy()
        q = time_quartiles(g["time_s"].fillna(np.inf).to_numpy(float), solved)
        lo, hi = wilson_interval(int(solved.sum()), len(g))
        out.append({"config": config, "planner": g["planner"].iloc[0], dial: x,
                    **({"links": int(g["links"].iloc[0])} if "links" in g and dial == "dim" else {}),
                    "n": len(g), "n_success": int(solved.sum()), "success_rate_pct": 100 * solved.mean(),
                    "sr_ci_low_pct": 100 * lo, "sr_ci_high_pct": 100 * hi,
                    "n_queries": g["query_id"].nunique(), "n_repetitions": g["repetition"].nunique(),
                    "budget_s": float(g["budget_s"].max()), "time_s_q25": q[0], "time_s_median": q[1],
                    "time_s_q75": q[2]})
    table = pd.DataFrame(out)
    order = {c: i for i, c in enumerate(dict.fromkeys(rows["config"]))}
    return table.sort_values(["config", dial], key=lambda s: s.map(order) if s.name == "config" else s,
                             ignore_index=True)


# ----------------------------------------------------------------------------- growth
def _slope(x: np.ndarray, y: np.ndarray) -> float:
    """Least-squares slopes of ``y [..., P]`` on ``x [P]``."""
    xc = x - x.mean()
    return ((y - y.mean(-1, keepdims=True)) * xc).sum(-1) / (xc * xc).sum()


def _resampled_medians(g: pd.DataFrame, budget: float, rng: np.random.Generator) -> tuple[np.ndarray, int]:
    """:data:`BOOTSTRAP` medians of the time to solve, the queries resampled with replacement
    (a query with all its attempts); an unsolved median takes the ``budget``. Also how many did."""
    by_query = [q for _, q in g.groupby("query_id", sort=True)]
    times = [np.where(q["status"] == "success", q["time_s"].fillna(np.inf), _UNSOLVED) for q in by_query]
    pick = rng.integers(0, len(times), size=(BOOTSTRAP, len(times)))
    if len({len(t) for t in times}) == 1:
        samples = np.stack(times)[pick].reshape(BOOTSTRAP, -1)
        med = np.median(samples, axis=1)
    else:
        med = np.array([np.median(np.concatenate([times[i] for i in row])) for row in pick])
    censored = med >= _ON_UNSOLVED
    return np.where(censored, budget, med), int(censored.sum())


def growth_exponent(table: pd.DataFrame, rows: pd.DataFrame | None = None) -> dict:
    """The fit of one configuration's rows of :func:`per_dimension`: ``exponent`` (slope of log
    median time to solve on log dimension), ``r2``, the dimensions used, the 95 % bootstrap
    interval over ``rows``' queries where ``rows`` (the attempts) are given, the largest
    dimension with ≥ 50 % success, or a ``note`` saying why there is no fit."""
    good = table[table["success_rate_pct"] >= SOLVED_PCT]
    fit = good[good["time_s_median"].gt(0) & np.isfinite(good["time_s_median"])]
    dims = fit["dim"].to_numpy(float)
    rec = {"points": len(fit), "dim_min": int(dims.min()) if len(dims) else None,
           "dim_max": int(dims.max()) if len(dims) else None, "exponent": math.nan, "ci_low": math.nan,
           "ci_high": math.nan, "r2": math.nan, "censored_pct": math.nan,
           "largest_dim_50": int(good["dim"].max()) if len(good) else None, "note": ""}
    if len(fit) < MIN_FIT_POINTS:
        rec["note"] = (f"n/a: {len(fit)} dimension(s) whose median falls on a solve (over half solved) "
                       f"of {len(table)} run, {MIN_FIT_POINTS} needed")
        return rec
    x, y = np.log(dims), np.log(fit["time_s_median"].to_numpy(float))
    slope = float(_slope(x, y))
    resid = y - (slope * (x - x.mean()) + y.mean())
    spread = float(((y - y.mean()) ** 2).sum())
    rec.update(exponent=slope, r2=1 - float((resid ** 2).sum()) / spread if spread > 0 else 1.0)
    if rows is not None:
        rng = np.random.default_rng(BOOTSTRAP_SEED)
        medians, censored = [], 0
        for dim in fit["dim"]:
            g = rows[rows["dim"] == dim]
            med, cut = _resampled_medians(g, float(g["budget_s"].max()), rng)
            medians.append(med)
            censored += cut
        slopes = _slope(x, np.log(np.maximum(np.stack(medians, axis=1), 1e-300)))
        rec.update(ci_low=float(np.percentile(slopes, 2.5)), ci_high=float(np.percentile(slopes, 97.5)),
                   censored_pct=100 * censored / (BOOTSTRAP * len(fit)))
    gaps = sorted(int(d) for d in set(table["dim"]) - set(fit["dim"]) if dims.min() < d < dims.max())
    if gaps:   # the fit spans dimensions where the planner mostly failed: say so beside the number
        rec["note"] = f"fit skips dim {', '.join(map(str, gaps))} (half or fewer solved)"
    return rec


def exponents(table: pd.DataFrame, rows: pd.DataFrame | None = None) -> pd.DataFrame:
    out = [{"config": config, **growth_exponent(g, None if rows is None else rows[rows["config"] == config])}
           for config, g in table.groupby("config", sort=False)]
    return pd.DataFrame(out, columns=["config", "exponent", "ci_low", "ci_high", "r2", "points", "dim_min", "dim_max",
                                      "largest_dim_50", "censored_pct", "note"])


# ------------------------------------------------------------------------------ display
def _time(v: float, budget: float) -> str:
    return f"> {budget:g}" if math.isinf(v) else sig(v)


def display(table: pd.DataFrame, dial: str = "dim") -> pd.DataFrame:
    """The human table: one block of rows per configuration."""
    def when(r):
        if math.isinf(r["time_s_median"]):
            return f"> {r['budget_s']:g}"
        return (f"{sig(r['time_s_median'])} [{_time(r['time_s_q25'], r['budget_s'])}, "
                f"{_time(r['time_s_q75'], r['budget_s'])}]")

    return pd.DataFrame([{"planner": r["config"], **({"L": r["links"]} if "links" in r else {}), dial: r[dial],
                          "success (%) [95 % CI]": f"{r['success_rate_pct']:.0f} [{r['sr_ci_low_pct']:.0f}, "
                                                   f"{r['sr_ci_high_pct']:.0f}]",
                          "runs": f"{r['n']} ({r['n_queries']} q × {r['n_repetitions']})",
                          "time to solve, median [IQR] (s)": when(r)} for r in table.to_dict("records")])


def _largest(r: dict) -> str:
    return "none" if pd.isna(r["largest_dim_50"]) else str(int(r["largest_dim_50"]))


def _exponent_text(r: dict) -> str:
    largest = f"largest dim with ≥ 50 % success: {_largest(r)}"
    if math.isnan(r["exponent"]):
        return f"{r['note']}; {largest}"
    ci = "" if math.isnan(r["ci_low"]) else f" [{r['ci_low']:.2f}, {r['ci_high']:.2f}]"
    return (f"k = {r['exponent']:.2f}{ci} (R² {r['r2']:.2f}) over dim {int(r['dim_min'])}–{int(r['dim_max'])}, "
            f"{r['points']} dimensions" + (f", {r['censored_pct']:.0f} % of resampled medians censored"
                                           if r["censored_pct"] > 0 else "")
            + (f"; {r['note']}" if r["note"] else "") + f"; {largest}")


def summary(fit: pd.DataFrame) -> pd.DataFrame:
    """Per configuration: the largest dimension solved at ≥ 50 % and the exponent with its interval."""
    return pd.DataFrame([{"planner": r["config"],
                          "largest dim ≥ 50 %": _largest(r),
                          "exponent k [95 % CI]": r["note"] if math.isnan(r["exponent"]) else
                          f"{r['exponent']:.2f}" + ("" if math.isnan(r["ci_low"]) else
                                                    f" [{r['ci_low']:.2f}, {r['ci_high']:.2f}]"),
                          "dims fitted": "–" if math.isnan(r["exponent"]) else
                          f"{int(r['dim_min'])}–{int(r['dim_max'])}" + (" (gaps)" if r["note"] else "")}
                         for r in fit.to_dict("records")])


def dial_figure(table: pd.DataFrame, name: str, stem: Path, dial: str, xlabel: str, *, log: bool) -> list[Path]:
    """Median time to solve with IQR bars (top) over success with Wilson bars (bottom); each
    configuration's points nudged sideways so that bars do not hide each other."""
    from cmpbench.report.figures import legend_outside, plt, save

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(3.6, 4.6), sharex=True, height_ratios=(3, 2))
    configs = list(dict.fromkeys(table["config"]))
    budget = float(table["budget_s"].max())
    for k, config in enumerate(configs):
        g = table[table["config"] == config]
        color, nudge = f"C{k % 10}", (k - (len(configs) - 1) / 2) * 0.025
        x = g[dial].to_numpy(float) * (np.exp(nudge) if log else 1.0) + (0.0 if log else nudge * 8)
        med = g["time_s_median"].to_numpy(float)
        shown = np.isfinite(med)            # unsolved medians break the line instead of bridging it
        q25, q75 = g["time_s_q25"].to_numpy(float), g["time_s_q75"].to_numpy(float)
        with np.errstate(invalid="ignore"):
            bars = [np.where(shown, med - q25, np.nan), np.where(shown, np.where(np.isfinite(q75), q75, budget) - med, np.nan)]
        top.errorbar(x, np.where(shown, med, np.nan), yerr=[np.maximum(b, 0) for b in bars], color=color, lw=1.0,
                     marker="o", ms=3, capsize=2, label=config)
        sr = g["success_rate_pct"].to_numpy(float)
        bars = [np.maximum(sr - g["sr_ci_low_pct"].to_numpy(float), 0), np.maximum(g["sr_ci_high_pct"].to_numpy(float) - sr, 0)]
        bottom.errorbar(x, sr, yerr=bars, color=color, lw=1.0, marker="o", ms=3, capsize=2)
    values = sorted(table[dial].unique())
    if log:
        top.set_xscale("log")
    if table["time_s_median"].map(np.isfinite).any():
        top.set_yscale("log")
        top.axhline(budget, color="0.5", lw=0.8, ls="--")
    else:   # nothing to draw on a log axis
        top.text(0.5, 0.5, "no dial value with half the attempts solved", transform=top.transAxes, ha="center",
                 fontsize=8)
    top.set_ylabel("time to solve (s)")
    top.set_title(f"{name}: time and success against {xlabel}", fontsize=8)
    top.grid(True, which="both", alpha=0.3)
    legend_outside(top)
    bottom.set_xticks(values, [str(v) for v in values], fontsize=7)
    bottom.minorticks_off()
    bottom.set_ylim(-3, 103)
    bottom.set_xlabel(xlabel)
    bottom.set_ylabel("success (%)")
    bottom.grid(True, alpha=0.3)
    return save(fig, stem)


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
def _budgets(table: pd.DataFrame) -> str:
    return ", ".join(f"{b:g}" for b in sorted(table["budget_s"].unique()))


def _other_dials(runs: pd.DataFrame):
    """``(name, rows, dial, label)`` of the dials without a growth fit: the chain's extra
    equations at one length, the torus maze's size."""
    chains = chain_rows(runs)
    for name, g in _series(chains, ["links", "walls", "version", "split"], "extra",
                           lambda L, w, v: f"chain-l{L}-w{w}-v{v}-extras"):
        yield name, g, "codim", "codimension L + E (extra equations E)"
    mazes = _dial_rows(runs, TORUS_ID)
    for name, g in _series(mazes, ["version", "split"], "cells", lambda v: f"torus-maze-v{v}"):
        yield name, g, "cells", "maze size n (n × n cells)"


def write_scaling(directory: Path, runs: pd.DataFrame, out: Path) -> list[Path]:
    """The dials section (see the module docstring); nothing when no series has two dial values."""
    rows = chain_rows(runs)
    found, others = list(series(rows)), list(_other_dials(runs))
    if not found and not others:
        return []
    files = [out / "scaling.md", out / "scaling.csv", out / "scaling.tex", out / "scaling_exponents.csv",
             out / "scaling_training.csv"]
    md = ["# Dials: dimension, codimension, maze size", "",
          "Success over every attempt with its Wilson 95 % interval; time to solve as median [IQR] over every "
          "attempt, an unsolved one counting as slower than any solve (`> budget`). Growth exponent k: "
          "least-squares slope of log median time to solve on log dimension over the dimensions whose median "
          f"falls on a solve (over half solved; {MIN_FIT_POINTS} or more needed), with a 95 % bootstrap "
          f"interval over queries ({BOOTSTRAP} resamples).", ""]
    tables, fits, tex = [], [], []
    trained, reasons = training_times(), untrained_reasons()
    for name, g in found:
        table = per_dimension(g)
        fit = exponents(table, g)
        tables.append(table.assign(series=name))
        fits.append(fit.assign(series=name))
        walls = int(g["walls"].iloc[0])
        title = "wall-free chain" if walls == 0 else f"chain with {walls} walls"
        files += dial_figure(table, name, out / "figures" / f"scaling_{name}", "dim", "ambient dimension 3L", log=True)
        md += [f"## {name}: {title}, length dial", "", f"![{name}](figures/scaling_{name}.png)", "",
               f"{FIGURE_CAPTION} Budget per query: {_budgets(table)} s.", "", to_markdown(summary(fit)), "",
               to_markdown(display(table)), "", "Growth exponents:", ""]
        md += [f"- `{r['config']}`: {_exponent_text(r)}" for r in fit.to_dict("records")] + [""]
        md += ["Learned planners:", ""] + (learned_coverage(g, trained, reasons) or ["- none in these rows."]) + [""]
        tex.append(to_latex(display(table), caption=f"{name} ({title}): success and time to solve against ambient "
                            f"dimension (budget {_budgets(table)} s per query)", label=f"tab:scaling-{name}",
                            group_column="planner"))
        tex.append(to_latex(summary(fit), caption=f"{name}: largest dimension solved at ≥ 50 % and growth exponent "
                            "k of median time to solve, time ∝ dim^k (95 % bootstrap interval over queries)",
                            label=f"tab:scaling-exponents-{name}", group_column=None))
    for name, g, dial, label in others:
        table = per_dimension(g, dial)
        tables.append(table.assign(series=name))
        files += dial_figure(table, name, out / "figures" / f"scaling_{name}", dial, label, log=False)
        md += [f"## {name}: {label}", "", f"![{name}](figures/scaling_{name}.png)", "",
               f"{FIGURE_CAPTION} Budget per query: {_budgets(table)} s.", "", to_markdown(display(table, dial)), ""]
        tex.append(to_latex(display(table, dial), caption=f"{name}: success and time to solve against {label} "
                            f"(budget {_budgets(table)} s per query)", label=f"tab:scaling-{name}",
                            group_column="planner"))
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
    (pd.concat(fits, ignore_index=True) if fits else exponents(pd.DataFrame(columns=["config"]))).to_csv(files[3],
                                                                                                     index=False)
    chain_trained.to_csv(files[4], index=False)
    files[0].write_text("\n".join(md))
    files[2].write_text("\n".join(tex))
    return files
