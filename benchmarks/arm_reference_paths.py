"""Are an arm scenario's frozen queries solvable? Builds the scenario's own simple reference path
(cup-v1: retreat–transfer–approach by IK continuation; door-v1: the kept IK branch along the arc;
panda-tray-v1: retreat–carry–approach with the arm's self-motion pulled along; dual-ur5e-box-v1:
lift, carry over the wall, lower) for every query of the splits and judges it with the one
validator; prints the verdicts, the median length and the largest ``d_M`` at the waypoints and on
the densified paths. A certificate of solvability, not a planner.

    .venv/bin/python benchmarks/arm_reference_paths.py [--scenario cup-v1 --scenario door-v1] [--split test --split hard]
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
    parser.add_argument("--scenario", action="append", help="arm scenario id (repeatable; default cup-v1 and door-v1)")
    parser.add_argument("--split", action="append", help="query split (repeatable; default test)")
    args = parser.parse_args()
    for scenario_id in args.scenario or ["cup-v1", "door-v1"]:
        sc = make_scenario(scenario_id)
        for split in args.split or ["test"]:
            t0 = time.perf_counter()
            status, lengths, at_waypoints, densified = Counter(), [], 0.0, 0.0
            for q in tqdm(sc.queries(split), desc=f"{scenario_id} {split}", leave=False, disable=None):
                path = sc.reference_path(q)
                v = validate(sc, q, path, path is not None)
                status[v.status] += 1
                if v.status == "success":
                    lengths.append(v.length)
                    at_waypoints = max(at_waypoints, float(sc.manifold_distance(path).max()))
                    densified = max(densified, v.max_margin)
            n = sum(status.values())
            print(f"{scenario_id} ({split}, {n} queries, {time.perf_counter() - t0:.1f} s): {status['success']}/{n} "
                  f"certified by a reference path; {dict(status)}; length median "
                  f"{np.median(lengths) if lengths else float('nan'):.2f} rad; max d_M {at_waypoints:.2e} at the "
                  f"waypoints, {densified:.2e} on the densified paths")


if __name__ == "__main__":
    main()
