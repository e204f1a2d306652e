"""The ``cntfields_compute`` section: C-NTFields' held-out success and fit against training compute.

Its data is the sweep of ``benchmarks/cntfields_compute.py`` (every run a complete cpu recipe
with only the epochs changed, scored on held-out *train* queries), committed beside the planner
as ``planners/cntfields/compute.csv``; the section is empty where that file is absent. The axis
is pair passes (pairs through one training step), the unit that does not depend on the
machine. The committed checkpoint (the full recipe, trained by ``cmpbench train``) is a star on
its network's curve; P-NTFields' published arm training (10 000 epochs of 6 batches of 10 000
pairs) is the black line. The C-NTFields paper gives its training in hours
(2.5 h geometric, 4.5 h manipulator, on an RTX 3090), not in pair passes.

Where the curve stays flat at 0 %, the fit says whether more compute would help: the median
predicted speed on the free manifold over that near obstacles (the *contrast*) must approach the
labels' before the field can steer around an obstacle, and its trend in log–log gives the pair
passes at which it would get there (:func:`contrast_trend`).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

import cmpbench.planners
from cmpbench.report.figures import plt, save
from cmpbench.report.tables import to_markdown

COMPUTE_CSV = Path(cmpbench.planners.__file__).resolve().parent / "cntfields" / "compute.csv"
#: The long runs' milestones (``benchmarks/cntfields_long.py``), one folder per scenario.
LONG_RUNS = COMPUTE_CSV.parent / "long_run"
PNTFIELDS_PAIR_PASSES = 10_000 * 6 * 10_000


def contrast_trend(rows: pd.DataFrame) -> tuple[float, float] | None:
    """``(exponent k, pair passes at which contrast = label contrast)`` from a least-squares line
    through ``log contrast`` against ``log pair passes`` over the runs' upper half (the trend
    at the end of the curve, not its warm-up); None with fewer than 3 points or no growth."""
    rows = rows.dropna(subset=["contrast"]).sort_values("pair_passes")
    rows = rows.iloc[len(rows) // 2:] if len(rows) >= 6 else rows
    if len(rows) < 3:
        return None
    x, y = np.log(rows["pair_passes"].to_numpy(float)), np.log(rows["contrast"].to_numpy(float))
    k, c = np.polyfit(x, y, 1)
    target = float(rows["label_contrast"].iloc[-1])
    if k <= 0:
        return float(k), math.inf
    return float(k), float(math.exp((math.log(target) - c) / k))


def long_run_rows(sweep: pd.DataFrame, folder: Path = LONG_RUNS) -> pd.DataFrame:
    """The long runs' milestones as rows of the sweep's table (network ``wide, long run``): one
    run measured at each doubling, on the sweep's held-out queries, so the null baseline's rate
    is the sweep's for that scenario."""
    frames = []
    for file in sorted(folder.glob("*/milestones.csv")):
        m = pd.read_csv(file)
        null = sweep.loc[sweep["scenario"] == m["scenario"].iloc[0], "euclid_tangent_success"]
        frames.append(pd.DataFrame({
            "scenario": m["scenario"], "network": "wide, long run", "variant": "long run",
            "n_parameters": m["n_parameters"], "pair_passes": m["pair_passes"], "heldout": m["heldout"],
            "heldout_success": m["heldout_success_current"],
            "euclid_tangent_success": null.iloc[0] if len(null) else float("nan"),
            "contrast": m["contrast"], "label_contrast": m["label_contrast"], "loss_beta1": m["loss_beta1"],
            "training_s": m["training_s"]}))
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=sweep.columns)


def write_cntfields_compute(directory: Path, runs: pd.DataFrame, out: Path, table: Path = COMPUTE_CSV,
                            long_runs: Path = LONG_RUNS) -> list[Path]:
    if not table.exists():
        return []
    data = pd.read_csv(table)
    data = data[data["variant"].fillna("recipe").isin(["recipe", "committed"])] if "variant" in data else data
    data = pd.concat([data, long_run_rows(data, long_runs)], ignore_index=True)
    written = save_compute_figure(data, out / "figures" / "cntfields_compute")
    lines = ["# C-NTFields: held-out success against training compute", "",
             "Each row is one complete training with the scenario's cpu recipe, only the epochs changed "
             "(`benchmarks/cntfields_compute.py`), selected on the first 30 train queries and scored on the other "
             "train queries (never on test queries), one seed. *contrast*: median predicted speed where S* ≥ 0.95 over "
             "that where S* < 0.1, on fresh samples; the labels' contrast is in brackets. *loss (β = 1)*: eq. 13 "
             "against the final labels on the same fresh samples. Training seconds are wall time on a shared "
             "2-core CPU, one torch thread, with other jobs running (each run's checkpoint records whether its "
             "step was compiled: `compile_step`). The *long run* rows are one training of the wide network on "
             "10 000 configurations and 100 000 pairs (`benchmarks/cntfields_long.py`), measured at each doubling "
             "of its pair passes.", ""]
    table_rows = []
    for r in data.sort_values(["scenario", "network", "pair_passes"]).to_dict("records"):
        committed = " (committed checkpoint)" if r.get("variant") == "committed" else ""
        table_rows.append({"scenario": r["scenario"], "network": f"{r['network']} ({r['n_parameters']:,} parameters)",
                           "pair passes": f"{r['pair_passes']:.3g}{committed}",
                           "held-out success": f"{round(r['heldout_success'] * r['heldout'])}/{r['heldout']}",
                           "euclid-tangent": "–" if pd.isna(r["euclid_tangent_success"]) else
                           f"{round(r['euclid_tangent_success'] * r['heldout'])}/{r['heldout']}",
                           "contrast": f"{r['contrast']:.2f} ({r['label_contrast']:.0f})",
                           "loss (β = 1)": f"{r['loss_beta1']:.3f}", "training (s)": f"{r['training_s']:.0f}"})
    lines += [to_markdown(pd.DataFrame(table_rows)), ""]
    for (scenario, network), rows in data.groupby(["scenario", "network"]):
        trend = contrast_trend(rows)
        if trend is None or rows["heldout_success"].max() > rows["euclid_tangent_success"].max():
            continue                      # only where success has not left the null baseline yet
        k, reach = trend
        where = ("never" if not math.isfinite(reach)
                 else f"at {reach:.2g} pair passes ({reach / rows['pair_passes'].max():.2g}× the largest run; "
                      f"P-NTFields' arm training: {PNTFIELDS_PAIR_PASSES:.2g})")
        lines.append(f"* {scenario}, {network} (success still at the null baseline's): contrast grows as "
                     f"(pair passes)^{k:.2f}; at that rate it reaches the labels' {where}.")
    lines += ["", "![compute](figures/cntfields_compute.png)", ""]
    md = out / "cntfields_compute.md"
    md.write_text("\n".join(lines))
    return written + [md]


def save_compute_figure(data: pd.DataFrame, stem: Path) -> list[Path]:
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(7.0, 2.8), sharex=True)
    for (scenario, network), rows in data.groupby(["scenario", "network"]):
        rows = rows.sort_values("pair_passes")
        style = dict(c=f"C{sorted(data['scenario'].unique()).index(scenario)}",
                     ls={"cpu": "-", "wide": "--"}.get(network, "-."),
                     marker={"cpu": "o", "wide": "s"}.get(network, "^"), ms=3)
        label = f"{scenario}, {network}"
        ax.plot(rows["pair_passes"], 100 * rows["heldout_success"], label=label, **style)
        bx.plot(rows["pair_passes"], rows["contrast"], label=label, **style)
        if "variant" in rows:
            mine = rows[rows["variant"] == "committed"]
            ax.plot(mine["pair_passes"], 100 * mine["heldout_success"], "*", c=style["c"], ms=8)
            bx.plot(mine["pair_passes"], mine["contrast"], "*", c=style["c"], ms=8)
    for scenario, rows in data.groupby("scenario"):
        c = f"C{sorted(data['scenario'].unique()).index(scenario)}"
        ax.axhline(100 * rows["euclid_tangent_success"].iloc[0], c=c, ls=":", lw=0.8)
        bx.axhline(rows["label_contrast"].iloc[0], c=c, ls=":", lw=0.8)
    for a in (ax, bx):
        a.set_xscale("log")
        a.axvline(PNTFIELDS_PAIR_PASSES, c="k", lw=0.8)
        a.set_xlabel("training pair passes")
    ax.text(PNTFIELDS_PAIR_PASSES, 50, "P-NTFields\narm code", fontsize=6, ha="right", va="center")
    ax.set_ylabel("held-out train success (%)")
    ax.set_ylim(-3, 103)
    bx.set_yscale("log")
    bx.set_ylabel("speed contrast (labels dotted)")
    ax.legend(fontsize=6, loc="upper left")
    fig.tight_layout()
    return save(fig, stem)
