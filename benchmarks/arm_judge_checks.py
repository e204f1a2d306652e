"""An arm scenario's judge: is its certified segment check sound, and what does it cost?

1. Certified versus dense: random short segments from states near the obstacles (the scenario
   test module's own generator: train endpoints, reference-path states, its planted contacts),
   each certified and, where certified, checked densely
   (:func:`cmpbench.testing.dense_segments_free`: states 1e-4 rad apart); a certified segment the dense check rejects is a false accept.
2. The judge's cost per unit of path length: ``validate`` on the reference paths of the first test
   queries, beside cup-v1's, in the same process (the state caches cleared before each path; the
   best of three), as seconds per radian of joint-space path length.
3. The same on planners' paths (``--stored``): the successful stored paths of the given planners
   in a published directory (``results/manipulation``), beside the same planners' cup-v1 paths in
   ``results/paper``, in the same process.

    .venv/bin/python benchmarks/arm_judge_checks.py --scenario panda-tray-v1 [--segments 1200] [--max-length 0.005] \
        [--paths 10] [--stored results/manipulation --planners cbirrt ompl-rrtconnect-atlas]
"""
from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from cmpbench.registry import make_scenario
from cmpbench.rescore import stored_paths
from cmpbench.results import read_runs, row_key
from cmpbench.testing import dense_segments_free
from cmpbench.validator import validate

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
#: The test module whose ``short_segments`` (segments near the scenario's obstacles) a scenario uses.
TEST_MODULES = {"panda-tray-v1": "test_panda", "dual-ur5e-box-v1": "test_dual_ur5e"}


def certified_vs_dense(scenario_id: str, n: int, max_length: float) -> None:
    tests = importlib.import_module(TEST_MODULES[scenario_id])
    sc = make_scenario(scenario_id)
    a, b = tests.short_segments(sc, n, np.random.default_rng(17), max_length)
    t = time.perf_counter()
    chunks = np.array_split(np.arange(n), max(1, n // 100))
    certified = np.concatenate([[not r for r in sc.certify_segments(a[c], b[c])]
                                for c in tqdm(chunks, desc="certified", disable=None)]).astype(bool)
    t_cert = time.perf_counter() - t
    dense = np.zeros(n, dtype=bool)
    t = time.perf_counter()
    accepted = np.flatnonzero(certified)
    for c in tqdm(np.array_split(accepted, max(1, len(accepted) // 50)), desc="dense 1e-4 rad", disable=None):
        dense[c] = dense_segments_free(sc, a[c], b[c])
    t_dense = time.perf_counter() - t
    false_accepts = int((certified & ~dense).sum())
    print(f"{scenario_id}: certified vs dense on {n} segments ≤ {max_length} rad: {int(certified.sum())} certified, "
          f"{n - int(certified.sum())} refused, false accepts {false_accepts} "
          f"(certified {t_cert:.1f} s, dense on the certified {t_dense:.1f} s)")


def judge_cost(scenario_id: str, n_paths: int) -> None:
    out = {}
    for sid in ("cup-v1", scenario_id):
        sc = make_scenario(sid)
        per_rad, lengths = [], []
        for q in sc.queries("test")[:n_paths]:
            path = sc.reference_path(q)
            if path is None:
                continue
            times = []
            for _ in range(3):
                sc.motion_certifier.forget()
                t = time.perf_counter()
                v = validate(sc, q, path)
                times.append(time.perf_counter() - t)
            assert v.status == "success", (sid, q.id, v.reason)
            per_rad.append(min(times) / v.length)
            lengths.append(v.length)
        out[sid] = float(np.median(per_rad))
        print(f"{sid}: validate on {len(per_rad)} reference paths (median length {np.median(lengths):.2f} rad): "
              f"median {1e3 * np.median(per_rad):.2f} ms per rad of path, mean {1e3 * np.mean(per_rad):.2f} ms/rad")
    print(f"{scenario_id} / cup-v1 (medians): {out[scenario_id] / out['cup-v1']:.2f}")


def stored_cost(scenario_id: str, directory: Path, configs: list[str], n_paths: int) -> None:
    """Median seconds per radian of ``validate`` on each config's first ``n_paths`` successful
    stored paths of ``scenario_id`` and of cup-v1 (``results/paper``)."""
    sources = {"cup-v1": ROOT / "results" / "paper", scenario_id: directory}
    cost = {}
    for sid, source in sources.items():
        runs, paths = read_runs(source), stored_paths(source)
        sc = make_scenario(sid)
        queries = {q.id: q for q in sc.queries("test")}
        for config in configs:
            rows = runs[(runs.scenario == sid) & (runs.config == config) & (runs.split == "test")
                        & (runs.status == "success")].head(n_paths)
            per_rad = []
            for row in tqdm(rows.to_dict("records"), desc=f"{sid} {config}", disable=None):
                path = paths[row_key(row)]
                times = []
                for _ in range(3):
                    sc.motion_certifier.forget()
                    t = time.perf_counter()
                    v = validate(sc, queries[str(row["query_id"])], path)
                    times.append(time.perf_counter() - t)
                assert v.status == "success", (sid, config, row["query_id"], v.reason)
                per_rad.append(min(times) / v.length)
            cost[sid, config] = float(np.median(per_rad)) if per_rad else float("nan")
            print(f"{sid} {config}: validate on {len(per_rad)} stored paths: median {1e3 * cost[sid, config]:.2f} ms/rad")
    for config in configs:
        print(f"{scenario_id} / cup-v1, {config} (medians): {cost[scenario_id, config] / cost['cup-v1', config]:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", required=True, choices=sorted(TEST_MODULES))
    parser.add_argument("--segments", type=int, default=1200)
    parser.add_argument("--max-length", type=float, default=0.005)
    parser.add_argument("--paths", type=int, default=10)
    parser.add_argument("--stored", type=Path, help="a published directory: time the judge on its planners' paths only")
    parser.add_argument("--planners", nargs="+", default=["cbirrt", "ompl-rrtconnect-atlas"], metavar="CONFIG")
    args = parser.parse_args()
    if args.stored:
        stored_cost(args.scenario, args.stored, args.planners, args.paths)
        return
    certified_vs_dense(args.scenario, args.segments, args.max_length)
    judge_cost(args.scenario, args.paths)


if __name__ == "__main__":
    main()
