"""The child side of a shard: set up one planner on one scenario, then plan and validate queries
as the parent sends them.

The planner and the validator get *separate* scenario instances, so nothing a planner does to
its scenario (caches, monkey-patching, a pybullet state it leaves behind) can change how its
paths are judged. The worker announces ``solved`` the moment ``solve`` returns, so the parent's
hard timeout covers planning only, never validation.
"""
from __future__ import annotations

import os
import time
import traceback

from cmpbench.types import Budget


def _one_line(err: BaseException) -> str:
    last = traceback.extract_tb(err.__traceback__)[-1:] if err.__traceback__ else []
    where = f" (at {os.path.basename(last[0].filename)}:{last[0].lineno})" if last else ""
    return f"{type(err).__name__}: {err}".replace("\n", " ")[:400] + where


def worker_main(conn, shard, threads: int, device: str) -> None:
    os.environ["OMP_NUM_THREADS"] = os.environ["MKL_NUM_THREADS"] = str(threads)
    import numpy as np
    import torch

    from cmpbench.registry import import_target
    from cmpbench.validator import check_query, validate

    torch.set_num_threads(threads)
    torch.set_flush_denormal(True)
    try:
        scenario_cls = import_target(shard.scenario_target)
        planner_scenario, judge = scenario_cls(), scenario_cls()
        planner = import_target(shard.config.target)(**shard.config.params)
        ok, reason = planner.supports(planner_scenario)
        if not ok:
            conn.send(("unsupported", reason or "planner does not support this scenario"))
            return
        t0 = time.perf_counter()
        planner.setup(planner_scenario, seed=shard.seed, device=device)
        setup_s = time.perf_counter() - t0
        seen = sorted(planner.training_query_ids()) if planner.learned else []
        queries = {q.id: q for q in judge.queries(shard.split)}
    except Exception as err:  # reported as rows by the parent; the batch goes on
        conn.send(("setup_error", _one_line(err)))
        return
    conn.send(("ready", setup_s, seen))
    budget = Budget(time_s=shard.config.budget_s)
    cuda = device.startswith("cuda")
    while True:
        task = conn.recv()
        if task is None:
            return
        query_id, seed = task
        query = queries[query_id].with_seed(seed)
        bad = check_query(judge, query)
        if bad:
            conn.send(("solved", None))
            conn.send(("row", {"status": "invalid_query", "reason": bad}, None))
            continue
        if cuda:
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        try:
            result = planner.solve(query, budget)
            error = None
        except Exception as err:
            result, error = None, _one_line(err)
        if cuda:
            torch.cuda.synchronize()
        time_s = time.perf_counter() - t0
        conn.send(("solved", time_s))
        if error is not None:
            conn.send(("row", {"status": "crash", "reason": f"solve raised {error}", "time_s": time_s}, None))
            continue
        t1 = time.perf_counter()
        verdict = validate(judge, query, result.waypoints, result.claimed_solved)
        row = {**verdict.as_row(), "time_s": time_s, "validate_s": time.perf_counter() - t1,
               "claimed_solved": bool(result.claimed_solved), "planner_extras": result.extras}
        if time_s > budget.time_s:
            row["status"], row["reason"] = "timeout", f"solve took {time_s:.3g} s > budget {budget.time_s:g} s"
        waypoints = None if result.waypoints is None else np.asarray(result.waypoints, dtype=np.float64)
        conn.send(("row", row, waypoints))
