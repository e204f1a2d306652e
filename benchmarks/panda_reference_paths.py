"""Are the frozen panda-tray-v1 queries solvable? Builds the scenario's simple reference path
(retreat–carry–approach by IK continuation, the arm's self-motion pulled along) for every query
of a split and judges it with the one validator; also times the validator per unit of path
length on these paths beside cup-v1's reference paths (the judge's cost per path).

    .venv/bin/python benchmarks/panda_reference_paths.py [--split test] [--cup-queries 30]
"""
from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np
from tqdm import tqdm

from cmpbench.scenarios.panda import TrayScenario
from cmpbench.scenarios.ur5e import CupScenario
from cmpbench.validator import validate


def judge(sc, split: str, limit: int | None = None):
    """Per query: the validator's status on the reference path, its length, ``d_M`` and the
    validator's time (on a fresh scenario instance: a cold certifier cache, as a run's first)."""
    status, lengths, margins, seconds = Counter(), [], [], []
    for q in tqdm(sc.queries(split)[:limit], desc=f"{sc.id} {split}", leave=False):
        path = sc.reference_path(q)
        fresh = type(sc)()
        t0 = time.perf_counter()
        v = validate(fresh, q, path, path is not None)
        seconds.append(time.perf_counter() - t0)
        status[v.status] += 1
        if v.status == "success":
            lengths.append(v.length)
            margins.append(v.max_margin)
    return status, np.array(lengths), margins, np.array(seconds)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", default="test")
    parser.add_argument("--cup-queries", type=int, default=30, help="cup-v1 test queries timed beside it")
    args = parser.parse_args()
    rates = {}
    for sc, split, limit in ((TrayScenario(), args.split, None), (CupScenario(), "test", args.cup_queries)):
        status, lengths, margins, seconds = judge(sc, split, limit)
        n = sum(status.values())
        rates[sc.id] = seconds.sum() / lengths.sum() if status["success"] == n else float("nan")
        print(f"{sc.id} ({split}, {n} queries): {status['success']}/{n} certified by a reference path; "
              f"{dict(status)}; length median {np.median(lengths):.2f} rad, max d_M {max(margins):.2e}; "
              f"validator median {np.median(seconds):.3f} s per path, {rates[sc.id] * 1e3:.1f} ms per rad")
    print(f"judge's cost per unit length, panda-tray-v1 / cup-v1: {rates['panda-tray-v1'] / rates['cup-v1']:.2f}")


if __name__ == "__main__":
    main()
