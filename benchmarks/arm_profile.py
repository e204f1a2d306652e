"""Where an arm planner's time goes, per planner and arm scenario, and how today's code compares
with another checkout of cmpbench (a git worktree of an earlier commit) in the same run.

For each scenario × planner config it plans the first ``--queries`` test queries with the
suites' seeds (``derive_seed``, repetition 0), one torch / OpenMP / numba thread, and splits each
solve into the scenario calls it made — the certified edge check (``certify_segments``),
``project``, ``is_valid``, the compiled ConstrainedExtend walk (``walk``, where the checkout has
one), ``F`` and ``∂F/∂q`` — each timed at the outermost call only (a certify that calls
``is_valid`` counts once), the rest being the planner's own code. It also counts pybullet's
calls (``getClosestPoints``, ``resetJointStatesMultiDof``) and times the judge (``validate``, on a
scenario of its own as a benchmark worker's judge is) on each returned path, outside the solve.

With ``--baseline DIR`` two worker processes run the same cases, one importing cmpbench from
``DIR`` and one from this checkout, alternating case by case for ``--rounds`` rounds; the table
gives each side's medians and their ratio (baseline / current), which is what a loaded,
shared machine can measure.

    git worktree add build/baseline HEAD        # before changing anything
    .venv/bin/python benchmarks/arm_profile.py --baseline build/baseline \\
        --scenarios cup-v1 --planners 'cbirrt[shortcut_iterations=0]' --queries 20
    .venv/bin/python benchmarks/arm_profile.py --queries 10        # every arm scenario and planner, this checkout
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

SCENARIOS = ["cup-v1", "door-v1", "panda-tray-v1", "dual-ur5e-box-v1"]
PLANNERS = ["cbirrt", "cbirrt[shortcut_iterations=0]", "ompl-rrtconnect[space=projected]",
            "ompl-rrtconnect[space=atlas]", "compnetx"]
#: The suites' budgets: the paper's cup and door groups give 20 s, the manipulation suite 30 s.
BUDGET_S = {"cup-v1": 20.0, "door-v1": 20.0, "panda-tray-v1": 30.0, "dual-ur5e-box-v1": 30.0}
#: Scenario methods timed per solve (outermost call only).
TIMED = ("certify_segments", "project", "is_valid", "collision_free", "walk", "constraint", "constraint_jacobian")
PYBULLET = ("getClosestPoints", "resetJointStatesMultiDof")


# ------------------------------------------------------------------------------ the worker
class _Timers:
    """Wraps the scenario's methods (on the instance) and pybullet's calls with timers and counters."""

    def __init__(self, sc) -> None:
        import pybullet

        self.seconds = {k: 0.0 for k in TIMED}
        self.calls = {k: 0 for k in TIMED + PYBULLET}
        self._depth = 0
        for name in TIMED:
            if hasattr(sc, name):
                setattr(sc, name, self._timed(name, getattr(sc, name)))
        for name in PYBULLET:
            setattr(pybullet, name, self._counted(name, getattr(pybullet, name)))

    def _timed(self, name, fn):
        def run(*args, **kwargs):
            self.calls[name] += 1
            if self._depth:
                return fn(*args, **kwargs)
            self._depth += 1
            t = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds[name] += time.perf_counter() - t
                self._depth -= 1
        return run

    def _counted(self, name, fn):
        def run(*args, **kwargs):
            self.calls[name] += 1
            return fn(*args, **kwargs)
        return run

    def take(self) -> dict:
        out = {"seconds": dict(self.seconds), "calls": dict(self.calls)}
        self.seconds = dict.fromkeys(self.seconds, 0.0)
        self.calls = dict.fromkeys(self.calls, 0)
        return out


def _worker() -> None:
    """Read one JSON case per line on stdin, answer one JSON line of per-query records."""
    import numpy as np
    import torch

    from cmpbench import Budget, make_planner, make_scenario, validate
    from cmpbench.suite import derive_seed, parse_planner_spec

    torch.set_num_threads(1)
    scenarios, judges, timers = {}, {}, {}
    for line in sys.stdin:
        case = json.loads(line)
        sid = case["scenario"]
        if sid not in scenarios:            # the planner's and the judge's, as a benchmark worker has them
            scenarios[sid], judges[sid] = make_scenario(sid), make_scenario(sid)
            timers[sid] = _Timers(scenarios[sid])
        sc, judge, timer = scenarios[sid], judges[sid], timers[sid]
        spec = parse_planner_spec(case["planner"])
        planner = make_planner(spec["id"], **spec.get("params", {}))
        planner.setup(sc, seed=derive_seed(0, sid, 0))
        records = []
        for query in sc.queries("test")[: case["queries"]]:
            query = query.with_seed(derive_seed(0, sid, 0, query.id))
            if hasattr(sc, "_motion") and sc._motion is not None:
                sc._motion.forget()
            timer.take()
            t = time.perf_counter()
            result = planner.solve(query, Budget(time_s=case["budget_s"]))
            solve_s = time.perf_counter() - t
            inside = timer.take()
            t = time.perf_counter()
            verdict = validate(judge, query, result.waypoints, result.claimed_solved)
            judge_s = time.perf_counter() - t
            first = result.extras.get("first_solution_s", solve_s) if result.claimed_solved else solve_s
            records.append({"query": query.id, "status": verdict.status, "solve_s": solve_s, "first_s": first,
                            "judge_s": judge_s, "waypoints": 0 if result.waypoints is None else len(result.waypoints),
                            **{f"{k}_s": v for k, v in inside["seconds"].items()},
                            **{f"{k}_n": v for k, v in inside["calls"].items()}})
        print(json.dumps({"records": records, "numpy": np.__version__}), flush=True)


# ------------------------------------------------------------------------------ the driver
class _Side:
    def __init__(self, label: str, tree: Path | None) -> None:
        env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
        if tree is not None:
            env["PYTHONPATH"] = str(tree.resolve()) + os.pathsep + env.get("PYTHONPATH", "")
        self.label = label
        self.proc = subprocess.Popen([sys.executable, __file__, "--worker"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     env=env, text=True, cwd=str(tree.resolve()) if tree is not None else None)

    def run(self, case: dict) -> list[dict]:
        self.proc.stdin.write(json.dumps(case) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"the {self.label} worker died on {case}")
        return json.loads(line)["records"]

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait()


def _median(records: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in records) if records else float("nan")


def _summary(records: list[dict]) -> dict:
    solve = sum(r["solve_s"] for r in records)
    share = {k: sum(r[f"{k}_s"] for r in records) / solve if solve else float("nan") for k in TIMED}
    return {"n": len(records), "ok": sum(r["status"] == "success" for r in records),
            "first": _median(records, "first_s"), "solve": _median(records, "solve_s"),
            "judge": _median(records, "judge_s"), "share": share,
            "calls": {k: sum(r[f"{k}_n"] for r in records) for k in TIMED + PYBULLET}}


def _print_case(case: dict, results: dict[str, list[dict]]) -> None:
    print(f"\n{case['scenario']}  {case['planner']}  ({case['queries']} test queries, budget {case['budget_s']:g} s)")
    sums = {label: _summary(recs) for label, recs in results.items()}
    for label, s in sums.items():
        shares = "  ".join(f"{k} {100 * v:.0f}%" for k, v in s["share"].items() if v == v and v > 0.005)
        calls = "  ".join(f"{k} {v}" for k, v in s["calls"].items() if v)
        print(f"  {label:9s} valid {s['ok']}/{s['n']}  median first solution {1e3 * s['first']:8.1f} ms  "
              f"solve {1e3 * s['solve']:8.1f} ms  judge {1e3 * s['judge']:7.1f} ms")
        print(f"  {'':9s} share of solve time: {shares}")
        print(f"  {'':9s} calls: {calls}")
    if len(sums) == 2:
        (_, old), (_, new) = sums.items()
        print(f"  ratio baseline / current: first solution {old['first'] / new['first']:.2f}x, "
              f"solve {old['solve'] / new['solve']:.2f}x, judge {old['judge'] / new['judge']:.2f}x")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenarios", nargs="+", default=SCENARIOS)
    parser.add_argument("--planners", nargs="+", default=PLANNERS, metavar="CONFIG")
    parser.add_argument("--queries", type=int, default=10)
    parser.add_argument("--budget", type=float, help="seconds per query (default: the suites')")
    parser.add_argument("--baseline", type=Path, help="another checkout to compare with, in the same run")
    parser.add_argument("--rounds", type=int, default=1, help="with --baseline: alternations per case")
    parser.add_argument("--json", type=Path, help="also write every record here")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        _worker()
        return
    sides = [_Side("current", None)]
    if args.baseline:
        if not (args.baseline / "cmpbench" / "__init__.py").is_file():
            parser.error(f"--baseline {args.baseline}: no cmpbench/ there (make one with `git worktree add DIR COMMIT`)")
        sides.insert(0, _Side("baseline", args.baseline))
    everything = []
    try:
        for sid in args.scenarios:
            for planner in args.planners:
                case = {"scenario": sid, "planner": planner, "queries": args.queries,
                        "budget_s": args.budget or BUDGET_S.get(sid, 20.0)}
                results = {side.label: [] for side in sides}
                for _ in range(args.rounds if args.baseline else 1):
                    for side in sides:
                        results[side.label] += side.run(case)
                _print_case(case, results)
                everything.append({**case, "results": results})
    finally:
        for side in sides:
            side.close()
    if args.json:
        args.json.write_text(json.dumps(everything, indent=1))


if __name__ == "__main__":
    main()
