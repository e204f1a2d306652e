"""What a republish of every published suite adds to the repository (the goal: at most 10 MB).

A republish replaces ``results/<suite>/`` with a rerun's files. This script makes one without
planning again, in a throwaway clone of the repository at HEAD: for every suite under
``results/``, the committed runs get new times (each ``time_s`` scaled by a log-normal factor of
5 %, as a rerun's differ, so that ``runs.csv``, every table and every figure come out new), the
stored paths are archived as published (a rerun in which every planner plans as before, as the
seeded planners do: their archive files come out byte for byte the same) or, with
``--rejudge``, judged again as the runner now judges them, on the coarse waypoint grid first
(a republish in which every path changes), and the report is written by the current report code exactly as ``make publish-suite`` writes it
(``--paper`` for the paper suite, ``--html``). One commit; ``git count-objects -vH`` before and
after gives the growth in loose objects (what the commit adds), then ``git gc`` the packed growth.

For comparison it prints what the published files weigh as new blobs (each file zlib-compressed
at git's loose-object level), which is what a republish in the former formats added.

    python benchmarks/republish_weight.py [--suite paper ...] [--rejudge] [--keep DIR] [--source REPO]

``--rejudge --keep DIR`` then ``--source DIR`` measures the republish after one in today's
formats: what a rerun adds once the published archives are already in them.
"""
from __future__ import annotations

import argparse
import dataclasses
import shutil
import subprocess
import sys
import tempfile
import zlib
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from cmpbench.report import write_report
from cmpbench.rescore import ARCHIVE, planned_rows, read_paths_archive, write_archive
from cmpbench.validator import Validation, judge_on_grid

REPO = Path(__file__).resolve().parent.parent


def git(clone: Path, *args: str) -> str:
    return subprocess.run(["git", *args], cwd=clone, check=True, capture_output=True, text=True).stdout


def count_objects(clone: Path) -> dict[str, int]:
    """``git count-objects -v`` in bytes: loose (``size``) and packed (``size-pack``)."""
    fields = dict(line.split(": ") for line in git(clone, "count-objects", "-v").splitlines())
    return {"loose": int(fields["size"]) * 1024, "packed": int(fields["size-pack"]) * 1024}


def as_new_blobs(directory: Path) -> int:
    """The bytes git stores for every file under ``directory`` as new loose objects (zlib level 1)."""
    return sum(len(zlib.compress(f.read_bytes(), 1)) for f in directory.rglob("*") if f.is_file())


def republish(suite_dir: Path, rng: np.random.Generator, rejudge: bool) -> None:
    runs = pd.read_csv(suite_dir / "runs.csv", dtype={"query_id": str}, keep_default_na=False, low_memory=False)
    times = pd.to_numeric(runs["time_s"], errors="coerce")
    runs["time_s"] = (times * np.exp(rng.normal(0.0, 0.05, len(runs)))).map(lambda t: "" if np.isnan(t) else repr(t))
    paths = read_paths_archive(suite_dir)
    if rejudge:
        paths = on_todays_grid(runs, paths, suite_dir.name)
    runs.to_csv(suite_dir / "runs.csv", index=False)
    shutil.rmtree(suite_dir / ARCHIVE)
    write_archive(paths, suite_dir / ARCHIVE)
    for stale in ("report", "benchmark.db"):
        target = suite_dir / stale
        shutil.rmtree(target) if target.is_dir() else target.unlink(missing_ok=True)
    write_report(suite_dir, paper=suite_dir.name == "paper", html=True)


def on_todays_grid(runs: pd.DataFrame, paths: dict, name: str) -> dict:
    """Every planned row's path judged again as the runner now judges it
    (:func:`cmpbench.validator.judge_on_grid`: on the coarse grid first), the stored path and the
    row's metrics replaced by that judgement's. A verdict that differs from the published one
    stops the measurement: it would not be a republish of the same results."""
    out = dict(paths)
    judged = [f.name for f in dataclasses.fields(Validation) if f.name not in ("status", "reason")]
    runs[judged] = runs[judged].astype(object)
    for i, row, key, scenario, query in tqdm(list(planned_rows(runs, paths)), desc=f"{name}: judge on today's grid",
                                              leave=False):
        if scenario is None:
            continue
        stored, verdict = judge_on_grid(scenario, query, paths[key])
        if verdict.status != row["status"]:
            raise SystemExit(f"{'/'.join(key)}: published {row['status']}, judged on today's grid {verdict.status}")
        out[key] = stored
        for column in judged:
            runs.iat[i, runs.columns.get_loc(column)] = getattr(verdict, column)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", action="append", help="only this suite under results/ (repeatable)")
    ap.add_argument("--keep", type=Path, help="clone into this (new) directory and keep it")
    ap.add_argument("--source", type=Path, default=REPO,
                    help="the repository to clone (default this one; a kept clone measures the republish after it)")
    ap.add_argument("--rejudge", action="store_true",
                    help="judge every stored path again as the runner now does (the coarse grid first): a "
                         "republish whose paths all change; without it the paths come out as published")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp()) if args.keep is None else args.keep
    clone = work / "clone" if args.keep is None else work
    try:
        subprocess.run(["git", "clone", "--quiet", str(args.source), str(clone)], check=True)
        suites = args.suite or sorted(p.name for p in (clone / "results").iterdir() if (p / "runs.csv").exists())
        former = sum(as_new_blobs(clone / "results" / s) for s in suites)
        before = count_objects(clone)
        rng = np.random.default_rng(0)
        for suite in tqdm(suites, desc="republish"):
            republish(clone / "results" / suite, rng, args.rejudge)
        git(clone, "add", "-A", "results")
        git(clone, "-c", "user.name=weight", "-c", "user.email=weight@localhost", "commit", "-q", "-m", "republish")
        after = count_objects(clone)
        files = {s: as_new_blobs(clone / "results" / s) for s in suites}
        git(clone, "gc", "-q")
        packed = count_objects(clone)
        print(f"suites: {', '.join(suites)}")
        print(f"former formats, the published files as new blobs: {former / 1e6:.2f} MB")
        print("this republish, its files as new blobs: " + ", ".join(f"{s} {b / 1e6:.2f}" for s, b in files.items())
              + f" = {sum(files.values()) / 1e6:.2f} MB")
        print(f"git count-objects -v: loose {before['loose'] / 1e6:.2f} -> {after['loose'] / 1e6:.2f} MB "
              f"(+{(after['loose'] - before['loose']) / 1e6:.2f} MB); after git gc, packed "
              f"{before['packed'] / 1e6:.2f} -> {packed['packed'] / 1e6:.2f} MB "
              f"(+{(packed['packed'] + packed['loose'] - before['packed'] - before['loose']) / 1e6:.2f} MB)")
    finally:
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
