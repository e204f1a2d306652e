"""Are the frozen UR5e test queries solvable? Builds each scenario's simple reference path
(cup: retreat–transfer–approach by IK continuation; door: the kept IK branch along the arc)
for every test query and judges it with the one validator.

    .venv/bin/python benchmarks/ur5e_reference_paths.py [--split test]
"""
from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np

from cmpbench.validator import validate
from cmpbench.scenarios.ur5e import CupScenario, DoorScenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", default="test")
    args = parser.parse_args()
    for cls in (CupScenario, DoorScenario):
        sc = cls()
        t0 = time.perf_counter()
        status, lengths, margins = Counter(), [], []
        for q in sc.queries(args.split):
            path = sc.reference_path(q)
            v = validate(sc, q, path, path is not None)
            status[v.status] += 1
            if v.status == "success":
                lengths.append(v.length)
                margins.append(v.max_margin)
        n = sum(status.values())
        print(f"{sc.id} ({args.split}, {n} queries, {time.perf_counter() - t0:.1f} s): "
              f"{status['success']}/{n} certified by a reference path; {dict(status)}; "
              f"length median {np.median(lengths):.2f} rad, max d_M {max(margins):.2e}")


if __name__ == "__main__":
    main()
