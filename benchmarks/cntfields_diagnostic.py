"""Does C-NTFields' planning rule plan the arms when its field is right?

For every query of a split, a travel-time field that is right by construction
(:mod:`cmpbench.planners.cntfields.path_field`): a certified path of the query (*the witness*,
a stored path some planner found and the judge accepted in a published suite), pushed away from
the obstacles on the manifold (:func:`clearance_band`), densified to α/5, with ``T`` the travel
time along it under the labels' speed and ``S`` the labels' exact ``S*``. Then exactly the loop
that ``cntfields`` runs (:func:`bidirectional_descent`, tangential steps, no projection; the
scenario's ``cntfields`` α, r_g and iteration cap; the deadline of its suite budget) and the
same judge (:func:`cmpbench.validate`). It is a diagnostic, not a planner row: the field is
built from a solution of the very query it plans.

Every attempt is classified: ``success``; ``collision`` (a trail state or a judged segment
meets an obstacle), ``off_manifold`` (drift past the tolerance), ``uncertified`` (a segment the
judge could neither prove nor refute), ``stall`` (both ends stopped: ∇⊥T vanishes or S ≈ 0),
``oscillation`` (the iteration cap with the ends moving but their gap along the band no
longer shrinking),
``iteration_cap``; and ``no_witness`` / ``band_rejected`` when no field could be built (the band
itself failed the judge: then the witness is used unpushed and the row says so).

Rows go to ``--out`` (default ``planners/cntfields/diagnostic.csv``), one per query, appended
and flushed; queries already there are skipped, so an interrupted run resumes.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/cntfields_diagnostic.py \\
        --scenario cup-v1 --scenario panda-tray-v1 --scenario dual-ur5e-box-v1
"""
from __future__ import annotations

import argparse
import csv
import os
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from cmpbench import make_scenario, validate
from cmpbench.planners.cntfields.config import config_for
from cmpbench.planners.cntfields.data import speed_labels
from cmpbench.planners.cntfields.loop import bidirectional_descent
from cmpbench.planners.cntfields.path_field import PathField, clearance_band
from cmpbench.rescore import stored_paths
from cmpbench.results import read_runs
from cmpbench.validator import densify

ROOT = Path(__file__).resolve().parent.parent
#: Witness sources, in order of preference: the published suites that plan these scenarios, and
#: within them the planners whose paths are tried first (any other accepted path after them).
SUITES = ("paper", "manipulation")
PREFERRED = ("cbirrt", "cbirrt[shortcut_iterations=0]", "compnetx", "ompl-rrtconnect[space=atlas]")
FIELDS = ["scenario", "split", "query_id", "outcome", "witness", "witness_length", "band_length", "band_clearance_m",
          "band_status", "claimed", "status", "reason", "failure_kind", "iterations", "final_gap", "max_margin",
          "trail_clearance_m", "band_s", "loop_s", "push_gradient", "max_iterations"]
#: The gap between the ends along the band "no longer shrinks" when over the last ``WINDOW``
#: steps it fell by less than one step length α although the ends moved more than that.
WINDOW = 50
#: Clearances are reported up to this (m): beyond it the exact distance is not worth pybullet's time.
CLEARANCE_CAP = 0.15


def witnesses(scenario_id: str, split: str) -> dict[str, tuple[str, np.ndarray]]:
    """``{query id: (config, path)}``: an accepted stored path per query of a published suite."""
    found: dict[str, tuple[str, np.ndarray]] = {}
    for suite in SUITES:
        directory = ROOT / "results" / suite
        if not (directory / "runs.csv").exists():
            continue
        runs = read_runs(directory)
        ok = runs[(runs.scenario == scenario_id) & (runs.split == split) & (runs.status == "success")]
        if ok.empty:
            continue
        paths = stored_paths(directory)
        rank = {c: i for i, c in enumerate(PREFERRED)}
        for row in sorted(ok.itertuples(), key=lambda r: (rank.get(r.config, len(rank)), str(r.repetition))):
            key = (row.config, row.scenario, row.split, str(row.query_id), str(row.repetition))
            if row.query_id not in found and key in paths:
                found[row.query_id] = (row.config, paths[key])
    return found


class RecordingField:
    """The field, also keeping the ends' positions at every call (the loop's trails) and their
    gap along the band (the travel time between their nearest band points)."""

    def __init__(self, field: PathField) -> None:
        self.field, self.starts, self.goals, self.band_gaps = field, [], [], []

    def __call__(self, q0, q_t):
        self.starts.append(q0[0].copy())
        self.goals.append(q_t[0].copy())
        self.band_gaps.append(abs(self.field.nearest(q0[0])[1] - self.field.nearest(q_t[0])[1]))
        return self.field(q0, q_t)


def classify(scenario, result, verdict, recorder: RecordingField, alpha: float) -> str:
    if verdict.status == "success":
        return "success"
    if result.claimed_solved:
        reason = verdict.reason
        if "manifold" in reason or "tolerance" in reason:
            return "off_manifold"
        return "uncertified" if "certified" in reason else "collision"
    kind = result.extras.get("failure_kind", "iteration_cap")
    if kind == "iteration_cap" and len(recorder.starts) > WINDOW:
        a, b = np.array(recorder.starts[-WINDOW:]), np.array(recorder.goals[-WINDOW:])
        gap_drop = recorder.band_gaps[-WINDOW] - recorder.band_gaps[-1]
        moved = np.linalg.norm(np.diff(a, axis=0), axis=1).sum() + np.linalg.norm(np.diff(b, axis=0), axis=1).sum()
        if gap_drop < alpha < moved:
            return "oscillation"
    return kind


def diagnose(scenario, query, witness, *, config, budget_s: float, target: float, tangent: bool) -> dict:
    name, path = witness
    t0 = time.perf_counter()
    band = clearance_band(scenario, path, target=target, tangent_differences=tangent)
    band_verdict = validate(scenario, query, densify(band, config.alpha / 5))
    band_status = band_verdict.status
    if band_status != "success":      # keep the certified witness itself
        band = np.asarray(path, dtype=np.float64)
    speed = lambda q: speed_labels(scenario, q, config)     # noqa: E731
    field = RecordingField(PathField(scenario, band, speed, spacing=config.alpha / 5, sigma=config.alpha))
    band_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    result = bidirectional_descent(scenario, query.start[None], query.goal[None], field, alpha=config.alpha,
                                   goal_radius=config.goal_radius, max_iterations=config.max_iterations,
                                   deadline=time.perf_counter() + 0.95 * budget_s)[0]
    loop_s = time.perf_counter() - t0
    verdict = validate(scenario, query, result.waypoints, result.claimed_solved)
    trail = np.concatenate([np.array(field.starts), np.array(field.goals)]) if field.starts else band[:1]
    inner = band[1:-1] if len(band) > 2 else band
    return {"outcome": classify(scenario, result, verdict, field, config.alpha), "witness": name,
            "witness_length": float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()),
            "band_length": float(np.linalg.norm(np.diff(band, axis=0), axis=1).sum()),
            "band_clearance_m": float(scenario.obstacle_distance(inner, CLEARANCE_CAP).min()),
            "band_status": band_status if band_status == "success" else f"rejected: {band_verdict.reason}",
            "claimed": result.claimed_solved, "status": verdict.status, "reason": verdict.reason,
            "failure_kind": result.extras.get("failure_kind", ""), "iterations": result.extras.get("iterations"),
            "final_gap": result.extras.get("final_gap"), "max_margin": verdict.max_margin,
            "trail_clearance_m": float(scenario.obstacle_distance(trail, CLEARANCE_CAP).min()),
            "band_s": round(band_s, 3), "loop_s": round(loop_s, 3),
            "push_gradient": "tangent" if tangent else "ambient", "max_iterations": config.max_iterations}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", action="append", required=True)
    parser.add_argument("--split", default="test")
    parser.add_argument("--budget", type=float, default=20.0, help="seconds per query (the loop's deadline)")
    parser.add_argument("--target", type=float, default=0.08, help="clearance the band is pushed toward (m)")
    parser.add_argument("--tangent-differences", action="store_true",
                        help="take the band's clearance gradient along a tangent basis (about 3x cheaper on the arms)")
    parser.add_argument("--max-iterations", type=int,
                        help="override cntfields' iteration cap (to test whether the cap is what fails)")
    parser.add_argument("--queries", help="only these query ids, comma-separated (e.g. the failures of a run "
                        "to try again with --max-iterations)")
    parser.add_argument("--out", type=Path, default=ROOT / "planners" / "cntfields" / "diagnostic.csv")
    args = parser.parse_args()
    only = set(args.queries.split(",")) if args.queries else None
    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "1")))
    done = set()
    if args.out.exists():
        with args.out.open() as f:
            done = {(r["scenario"], r["split"], r["query_id"]) for r in csv.DictReader(f)}
    new = not args.out.exists()
    with args.out.open("a", newline="") as f:
        writer = csv.DictWriter(f, FIELDS)
        if new:
            writer.writeheader()
        for sid in args.scenario:
            scenario = make_scenario(sid)
            config = config_for(sid, "cntfields")
            if args.max_iterations:
                config = config.replace(max_iterations=args.max_iterations)
            found = witnesses(sid, args.split)
            todo = [q for q in scenario.queries(args.split)
                    if (sid, args.split, q.id) not in done and (only is None or q.id in only)]
            for query in tqdm(todo, desc=sid, unit="query"):
                row = {"scenario": sid, "split": args.split, "query_id": query.id}
                if query.id in found:
                    row.update(diagnose(scenario, query, found[query.id], config=config, budget_s=args.budget,
                                        target=args.target, tangent=args.tangent_differences))
                else:
                    row["outcome"] = "no_witness"
                writer.writerow(row)
                f.flush()


if __name__ == "__main__":
    main()
