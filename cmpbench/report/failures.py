"""Why the field planners fail: counts of failure kinds per planner configuration and scenario.

A failed attempt is counted once, under the judge's word where there is one:

* ``invalid_path`` (the planner claimed a path the validator rejected): the validator's reason —
  ``collision``, ``off_manifold``, ``out_of_bounds``, ``endpoint`` (a path end too far from the
  query's), ``uncertified`` (a segment the scenario could not prove valid), ``non_finite``;
* ``no_solution``: the planner's own ``failure_kind`` extra, read from its trajectory
  (:func:`cmpbench.planners.cntfields.loop.failure_kind`: ``collision``, ``off_manifold``, ``stall``,
  ``iteration_cap``, ``time_budget``, ``non_finite``); ``unspecified`` if it gave none;
* ``timeout`` and ``crash`` as themselves.

Only planners that report a ``failure_kind`` somewhere in the runs are tabulated (the
gradient-step planners); a sampling planner's "no path in the budget" has no finer cause.
"""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from cmpbench.report.tables import CELL, EXCLUDED

#: The columns of ``failures.csv`` after the cell and ``n``/``n_failed``, always all, in this order.
KINDS = ("collision", "off_manifold", "stall", "iteration_cap", "time_budget", "out_of_bounds", "endpoint",
         "uncertified", "non_finite", "timeout", "crash", "unspecified")
#: Fragments of the validator's reasons (``cmpbench.validator.validate``) → kind.
_VALIDATOR_REASONS = (("in collision", "collision"), ("leaves the manifold", "off_manifold"),
                      ("out of bounds", "out_of_bounds"), ("from the query's", "endpoint"),
                      ("could not be certified", "uncertified"), ("cannot certify", "uncertified"),
                      ("NaN or inf", "non_finite"))


def _extras(cell) -> dict:
    if isinstance(cell, dict):
        return cell
    try:
        value = json.loads(cell) if isinstance(cell, str) and cell else {}
    except json.JSONDecodeError:
        return {}
    return value if isinstance(value, dict) else {}


def failure_of(row: dict) -> str | None:
    """The failure kind of one ``runs.csv`` row; ``None`` for a success or a non-attempt."""
    status = row["status"]
    if status == "success" or status in EXCLUDED:
        return None
    if status in ("timeout", "crash"):
        return status
    if status == "invalid_path":
        reason = str(row.get("reason") or "")
        return next((kind for fragment, kind in _VALIDATOR_REASONS if fragment in reason), "unspecified")
    kind = _extras(row.get("planner_extras")).get("failure_kind")
    return kind if kind in KINDS else "unspecified"


def failure_counts(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per (group, scenario, config) of a planner that reports failure kinds: attempts
    ``n``, failures ``n_failed`` and one count per kind of :data:`KINDS`."""
    columns = [*CELL, "n", "n_failed", *KINDS]
    if runs.empty:
        return pd.DataFrame(columns=columns)
    reports = runs["planner_extras"].map(lambda c: "failure_kind" in _extras(c))
    field_planners = set(runs.loc[reports, "planner"])
    rows = []
    for (group, scenario, config), cell in runs[runs["planner"].isin(field_planners)].groupby(CELL, sort=False):
        kinds = [failure_of(r) for r in cell.to_dict("records")]
        attempts = [k for k, status in zip(kinds, cell["status"]) if status not in EXCLUDED]
        counts = {k: sum(1 for x in attempts if x == k) for k in KINDS}
        rows.append({"group": group, "scenario": scenario, "config": config, "n": len(attempts),
                     "n_failed": sum(1 for x in attempts if x is not None), **counts})
    return pd.DataFrame(rows, columns=columns)


def failure_tables(directory: Path, runs: pd.DataFrame, out: Path) -> list[Path]:
    """The report section: ``failures.csv`` (every kind) and ``failures.md`` (the kinds that
    occurred); nothing if no planner in the runs reports failure kinds."""
    table = failure_counts(runs)
    if table.empty:
        return []
    csv, md = Path(out) / "failures.csv", Path(out) / "failures.md"
    table.to_csv(csv, index=False)
    shown = [*CELL, "n", "n_failed", *(k for k in KINDS if table[k].sum() > 0)]
    lines = ["# Failures of the gradient-step planners", "",
             "Each failed attempt once: the validator's reason for a claimed path it rejected, the planner's "
             "own `failure_kind` (read from its trajectory) for no solution. `stall`: both ends stopped "
             "(in a slow region, or where ∇⊥T vanishes); `iteration_cap`: still moving when the steps ran out.", "",
             "| " + " | ".join(shown) + " |", "|" + "---|" * len(shown)]
    lines += ["| " + " | ".join(str(v) for v in row) + " |" for row in table[shown].itertuples(index=False)]
    md.write_text("\n".join(lines) + "\n")
    return [csv, md]
