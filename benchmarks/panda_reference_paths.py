"""Are the frozen panda-tray-v1 queries solvable? Builds the scenario's simple reference path
(retreat–carry–approach by IK continuation, the arm's self-motion pulled along) for every query
of the splits and judges it with the one validator (benchmarks/panda_checks.py times the judge).

    .venv/bin/python benchmarks/panda_reference_paths.py [--split test --split hard ...]
"""
from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np
from tqdm import tqdm

from cmpbench.registry import make_scenario
from cmpbench.validator import validate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", action="append", help="query split (repeatable; default test)")
    args = parser.parse_args()
    sc = make_scenario("panda-tray-v1")
    for split in args.split or ["test"]:
        t0 = time.perf_counter()
        status, lengths, margins = Counter(), [], []
        for q in tqdm(sc.queries(split), desc=split, leave=False, disable=None):
            path = sc.reference_path(q)
            v = validate(sc, q, path, path is not None)
            status[v.status] += 1
            if v.status == "success":
                lengths.append(v.length)
                margins.append(v.max_margin)
        n = sum(status.values())
        print(f"{sc.id} ({split}, {n} queries, {time.perf_counter() - t0:.1f} s): {status['success']}/{n} certified "
              f"by a reference path; {dict(status)}; length median {np.median(lengths):.2f} rad, "
              f"max d_M {max(margins):.2e}")


if __name__ == "__main__":
    main()
