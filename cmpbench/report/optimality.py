"""How far from the shortest path: ``length_ratio`` = path length / reference shortest length.

The references (``scenarios/references/<id>.json``, written by ``scripts/reference_lengths.py``,
computed in :mod:`cmpbench.references`) are joined to the rows at report time, so adding or
refining a reference needs no rerun. A ratio is ≥ 1 up to the reference's stated error; the
arm scenarios have no certified shortest path and get none.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from cmpbench.references import REFERENCE_DIR, load_references
from cmpbench.report.tables import sig, tex_fragment, to_latex, to_markdown

CELL = ["group", "scenario", "split", "config"]


def with_length_ratio(runs: pd.DataFrame, references: dict | None = None) -> pd.DataFrame:
    """``runs`` with ``reference_length`` and ``length_ratio`` columns (NaN where there is no
    reference or no successful path)."""
    references = load_references() if references is None else references
    ref = [references.get((s, sp, q), math.nan) for s, sp, q in zip(runs["scenario"], runs["split"], runs["query_id"])]
    out = runs.assign(reference_length=np.asarray(ref, dtype=float))
    ratio = out["length"] / out["reference_length"]
    return out.assign(length_ratio=ratio.where(out["status"] == "success"))


def summary(runs: pd.DataFrame) -> pd.DataFrame:
    """Per group, scenario, split and planner: median [IQR], min and max of the length ratio."""
    rows = []
    for key, g in runs.groupby(CELL, sort=False):
        r = g["length_ratio"].dropna()
        if r.empty:
            continue
        q25, med, q75 = np.percentile(r, [25, 50, 75])
        rows.append({**dict(zip(CELL, key)), "n": len(r), "length ratio median [IQR]": f"{sig(med)} [{sig(q25)}, {sig(q75)}]",
                     "min": sig(r.min()), "max": sig(r.max()), "median": med, "q25": q25, "q75": q75})
    return pd.DataFrame(rows)


def _methods() -> list[str]:
    lines = []
    for path in sorted(REFERENCE_DIR.glob("*.json")):
        body = json.loads(path.read_text())
        lines.append(f"- `{body['scenario']}`: {body['method']}; accuracy: {body['accuracy']}.")
    return lines


CAPTION = ("Length ratio = path length / reference shortest length, over successful runs with a reference "
           "(median [IQR], min, max); 1 is optimal, up to the reference's error. No reference exists for the arm.")


def write_length_ratios(directory: Path, runs: pd.DataFrame, out: Path) -> list[Path]:
    """``length_ratio_summary.csv`` and ``length_ratio.{md,tex}``. The ratio of each row is not
    written out again beside ``runs.csv`` and the references it is computed from:
    ``with_length_ratio(read_runs(directory))`` gives it."""
    joined = with_length_ratio(runs)
    files = [out / "length_ratio_summary.csv", out / "length_ratio.md", out / "length_ratio.tex"]
    table = summary(joined)
    table.to_csv(files[0], index=False)
    shown = table.drop(columns=["median", "q25", "q75"]) if len(table) else table
    md = ["# Optimality: length against the shortest path", "", CAPTION, "", "References:", ""] + _methods() + [""]
    tex = []
    for group, g in (shown.groupby("group", sort=False) if len(shown) else []):
        md += [f"## {group}", "", to_markdown(g.drop(columns=["group"])), ""]
        splits = ", ".join(dict.fromkeys(g["split"]))
        tex.append(to_latex(g.drop(columns=["group", "split"]), caption=f"{group}: length ratio to the reference "
                            f"shortest path ({splits} split)", label=f"tab:length-ratio-{group}", note=CAPTION,
                            keys=["config"]))
    files[1].write_text("\n".join(md))
    files[2].write_text(tex_fragment(tex))
    return files
