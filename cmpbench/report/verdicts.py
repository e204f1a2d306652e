"""What certifying every segment changed: per planner configuration and scenario, how many
returned paths the former sampled check accepted and the certified validator rejects.

The validator records both verdicts in each row: ``status`` (the judge: every segment between
consecutive waypoints proven valid) and ``sampled_status`` (the former check on states every
``resolution``, kept as a diagnostic). A path can only lose by certification — whatever fails at
a sample fails on its segment — so ``certified_only`` is expected to be 0; it is counted rather
than assumed.
"""
from __future__ import annotations

from pathlib import Path

import pandas as pd

from cmpbench.report.tables import CELL, to_markdown

COLUMNS = CELL + ["paths", "sampled_success", "certified_success", "rejected_by_certification", "certified_only"]


def verdict_changes(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per cell with a returned path: the counts of :data:`COLUMNS`."""
    judged = runs[runs["status"].isin(["success", "invalid_path"]) & runs["sampled_status"].notna()]
    rows = []
    for cell, g in judged.groupby(CELL, sort=False):
        sampled, certified = g["sampled_status"] == "success", g["status"] == "success"
        rows.append(dict(zip(CELL, cell), paths=len(g), sampled_success=int(sampled.sum()),
                         certified_success=int(certified.sum()), rejected_by_certification=int((sampled & ~certified).sum()),
                         certified_only=int((certified & ~sampled).sum())))
    return pd.DataFrame(rows, columns=COLUMNS)


def write_verdicts(directory: Path, runs: pd.DataFrame, out: Path) -> list[Path]:
    """``verdicts.csv`` and ``verdicts.md``; nothing for runs judged before ``sampled_status`` existed."""
    if "sampled_status" not in runs.columns:
        return []
    table = verdict_changes(runs)
    files = [out / "verdicts.csv", out / "verdicts.md"]
    table.to_csv(files[0], index=False)
    total = int(table["rejected_by_certification"].sum())
    files[1].write_text("\n".join([
        "# Certified vs sampled verdicts", "",
        "Per planner configuration and scenario, the returned paths (`success` or `invalid_path`), how many the "
        "former sampled check (states every `resolution`) accepted, how many the certified validator (every segment "
        f"proven) accepts, and the difference: {total} path(s) in all pass at every sample but not along their "
        "segments.", "", to_markdown(table), ""]))
    return files
