"""Single-query C-NTFields planning with the torch field against the compiled (numba) field.

For each scenario the ``cntfields`` planner loads its committed checkpoint once; then every
query of a train-split slice is solved one at a time (``solve``, ``--budget`` s) with the torch
forward pass (``training._torch_field``, float32) and with the compiled kernels
(``_compiled_field.compiled_field``, float64, what ``model_field`` returns on the CPU), the two
alternating query by query so that load on the machine hits both alike; each query's time is
the best of ``--repeat`` solves. Prints the per-query times, their ratio, one field call
(``N = 1``), and whether the two fields reach the same iteration counts and validator verdicts
(float64 against float32 may change a marginal trajectory). One torch thread, as the planner
plans.

    .venv/bin/python benchmarks/cntfields_field_speed.py [--scenario geometric-v1 door-v1] [--repeat 3]
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from cmpbench import Budget, make_planner, make_scenario, validate
from cmpbench.planners.cntfields._compiled_field import compiled_field
from cmpbench.planners.cntfields.training import _torch_field


def field_call_us(field, q0: np.ndarray, qT: np.ndarray, n: int = 300) -> float:
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(n):
            field(q0, qT)
        best = min(best, time.perf_counter() - t0)
    return 1e6 * best / n


def compare(scenario_id: str, start: int, stop: int, budget_s: float, repeat: int) -> None:
    sc = make_scenario(scenario_id)
    planner = make_planner("cntfields")
    planner.setup(sc, seed=0)
    fields = {"torch": _torch_field(planner.model, "cpu"), "compiled": compiled_field(planner.model)}
    queries = sc.queries("train")[start:stop]
    times = {name: [] for name in fields}
    outcome = {name: [] for name in fields}
    for i, q in enumerate(queries):
        order = list(fields) if i % 2 == 0 else list(fields)[::-1]
        best = dict.fromkeys(fields, np.inf)
        for _ in range(repeat):
            for name in order:
                planner.field = fields[name]
                t0 = time.perf_counter()
                res = planner.solve(q, Budget(time_s=budget_s))
                best[name] = min(best[name], time.perf_counter() - t0)
        for name in fields:   # deterministic: one more solve for the verdict, outside the timing
            planner.field = fields[name]
            res = planner.solve(q, Budget(time_s=budget_s))
            ok = validate(sc, q, res.waypoints, res.claimed_solved).status == "success"
            outcome[name].append((res.extras["iterations"], ok))
            times[name].append(best[name])
    t_torch, t_comp = np.mean(times["torch"]), np.mean(times["compiled"])
    its = {name: np.array([o[0] for o in outcome[name]]) for name in fields}
    ok = {name: np.array([o[1] for o in outcome[name]]) for name in fields}
    differ = np.flatnonzero((its["torch"] != its["compiled"]) | (ok["torch"] != ok["compiled"]))
    q0, qT = queries[0].start[None], queries[0].goal[None]
    f_torch, f_comp = field_call_us(fields["torch"], q0, qT), field_call_us(fields["compiled"], q0, qT)
    print(f"{scenario_id}: train queries [{start}:{stop}], best of {repeat}, {budget_s:g} s budget")
    print(f"  per query   torch {1e3 * t_torch:8.1f} ms   compiled {1e3 * t_comp:8.1f} ms   {t_torch / t_comp:5.1f}× faster")
    print(f"  field call  torch {f_torch:8.1f} µs   compiled {f_comp:8.1f} µs   {f_torch / f_comp:5.1f}× faster (N = 1)")
    print(f"  success     torch {ok['torch'].sum()}/{len(queries)}   compiled {ok['compiled'].sum()}/{len(queries)}; "
          f"mean iterations torch {its['torch'].mean():.1f}, compiled {its['compiled'].mean():.1f}")
    print(f"  queries whose iterations or verdict differ: {len(differ)}/{len(queries)}"
          + "".join(f"\n    {queries[k].id}: torch {its['torch'][k]} it {'ok' if ok['torch'][k] else 'fail'}, "
                    f"compiled {its['compiled'][k]} it {'ok' if ok['compiled'][k] else 'fail'}" for k in differ))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", nargs="+", default=["geometric-v1", "door-v1"])
    ap.add_argument("--start", type=int, default=30)
    ap.add_argument("--stop", type=int, default=46)
    ap.add_argument("--budget", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(1)
    for sid in args.scenario:
        compare(sid, args.start, args.stop, args.budget, args.repeat)


if __name__ == "__main__":
    main()
