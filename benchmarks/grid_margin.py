"""How coarse the waypoint grid may be: re-judge the published paths moved onto coarser grids.

For each candidate margin ``b`` (``--bits``), every stored path of the published suites is moved
onto the grid whose step is the largest power of two with ``sqrt(m) * h <= 2**-b * min(tolerance,
goal_radius, resolution)`` (:func:`cmpbench.grid.grid_step` with margin ``b``) and judged
again; a verdict that differs from the published one is a path the grid itself would have failed
(or passed). The fine grid's ``MARGIN_BITS`` is the coarsest margin at which none does; the
coarse grid's ``COARSE_BITS`` (tried first, the fine grid where the judge refuses the coarse one)
the coarsest at which no refused path is accepted (``--bits 2,4``: at ``2**-2`` two of the
paper suite's refused OMPL paths on cup-v1 are accepted, at ``2**-4`` none of any suite's).

Results are appended per suite, scenario and margin to ``--out`` (JSON lines), so a killed run
continues where it stopped. About ten minutes of one core for the four published suites.

    python benchmarks/grid_margin.py [--bits 8,10,12] [--suite paper ...] [--out build/grid_margin.jsonl]
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from tqdm import tqdm

from cmpbench.grid import grid_step, snap
from cmpbench.registry import make_scenario
from cmpbench.rescore import read_paths_archive
from cmpbench.results import read_runs, row_key
from cmpbench.validator import validate

RESULTS = Path(__file__).resolve().parent.parent / "results"


def rejudge(runs, paths, scenario, bits: int) -> dict:
    """Published verdicts of ``scenario``'s stored paths against those of the paths on the grid of margin ``bits``."""
    queries, changed, n, worst, accepted = {}, [], 0, 0.0, 0
    step = float(grid_step(scenario, bits)[0])
    for row in runs.to_dict("records"):
        key = row_key(row)
        if row["status"] not in ("success", "invalid_path") or key not in paths:
            continue
        if row["split"] not in queries:
            queries[row["split"]] = {q.id: q for q in scenario.queries(row["split"])}
        verdict = validate(scenario, queries[row["split"]][str(row["query_id"])], snap(paths[key], scenario, bits))
        n += 1
        worst = max(worst, abs(verdict.length - float(row["length"])) / max(float(row["length"]), 1e-12))
        if verdict.status != row["status"]:
            changed.append(f"{'/'.join(key)}: {row['status']} -> {verdict.status} ({verdict.reason[:120]})")
            accepted += row["status"] == "invalid_path"
    return {"step": step, "paths": n, "changed": len(changed), "accepted": accepted, "max_relative_length_change": worst,
            "examples": changed[:10]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bits", default="8,10,12", help="margins to try, comma-separated")
    ap.add_argument("--suite", action="append", help="a suite under results/ (repeatable; default all)")
    ap.add_argument("--out", type=Path, default=Path("build/grid_margin.jsonl"))
    args = ap.parse_args()
    bits = [int(b) for b in args.bits.split(",")]
    suites = args.suite or sorted(p.name for p in RESULTS.iterdir() if (p / "runs.csv").exists())
    done = set()
    if args.out.exists():
        done = {(r["suite"], r["scenario"], r["bits"]) for r in map(json.loads, args.out.read_text().splitlines())}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    for suite in suites:
        runs, paths = read_runs(RESULTS / suite), read_paths_archive(RESULTS / suite)
        for sid, rows in tqdm(list(runs.groupby("scenario")), desc=suite):
            todo = [b for b in bits if (suite, sid, b) not in done]
            scenario = make_scenario(sid) if todo else None
            for b in todo:
                t0 = time.perf_counter()
                record = {"suite": suite, "scenario": sid, "bits": b, **rejudge(rows, paths, scenario, b),
                          "seconds": round(time.perf_counter() - t0, 1)}
                with args.out.open("a") as f:
                    f.write(json.dumps(record) + "\n")
    records = [json.loads(line) for line in args.out.read_text().splitlines()]
    for b in bits:
        mine = [r for r in records if r["bits"] == b and r["suite"] in suites]
        print(f"margin 2**-{b}: {sum(r['changed'] for r in mine)} of {sum(r['paths'] for r in mine)} verdicts change, "
              f"{sum(r.get('accepted', 0) for r in mine)} of them refused paths accepted")
        for r in mine:
            for line in r["examples"]:
                print("   ", line)


if __name__ == "__main__":
    main()
