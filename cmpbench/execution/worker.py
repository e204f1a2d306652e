"""The child side of a shard: set up one planner on one scenario, then plan and validate queries
as the parent sends them.

The planner and the validator get *separate* scenario instances, so nothing a planner does to
its scenario (caches, monkey-patching, a pybullet state it leaves behind) can change how its
paths are judged. The worker announces :class:`Solved` the moment ``solve`` returns, so the
parent's hard timeout covers planning only, never validation. Returned waypoints are moved to
the scenario's waypoint grid (:mod:`cmpbench.grid`: the coarse one, or the fine one where the
judge refuses the coarse) *before* they are judged, and exactly the
judged array is sent back to be stored, so re-judging a stored path repeats the verdict bit for
bit, from ``paths.jsonl`` or from the compact archive. It ignores SIGINT: only the
parent decides how a run stops, so an interrupted query gets no row at all.
"""
from __future__ import annotations

import dataclasses
import os
import pickle
import signal
import sys
import time
import traceback

from cmpbench.execution.messages import Ready, RowReady, SetupFailed, Solved, Task
from cmpbench.types import Budget, CmpbenchError, PlanResult


def one_line(err: BaseException) -> str:
    last = traceback.extract_tb(err.__traceback__)[-1:] if err.__traceback__ else []
    where = f" (at {os.path.basename(last[0].filename)}:{last[0].lineno})" if last else ""
    return f"{type(err).__name__}: {err}".replace("\n", " ")[:400] + where


def _unusable(result) -> str | None:
    """Why what ``solve`` returned cannot be judged or sent back to be stored (not why its path
    is invalid: the validator says that), or None. A one-line reason for a ``crash`` row."""
    if not isinstance(result, PlanResult):
        return (f"solve returned {type(result).__module__}.{type(result).__qualname__}, not a cmpbench.PlanResult; "
                "return PlanResult(waypoints, claimed_solved, extras)")
    solved = result.claimed_solved
    if not (isinstance(solved, bool) or type(solved).__name__ == "bool_"):      # numpy's bool too
        return f"solve returned claimed_solved={solved!r} ({type(solved).__name__}); give True or False"
    if not isinstance(result.extras, dict):
        return f"solve returned extras of type {type(result.extras).__name__}; give a dict"
    try:
        pickle.dumps(result.extras)
        if result.waypoints is not None:
            import numpy as np

            np.asarray(result.waypoints, dtype=np.float64)
    except Exception as err:
        return (f"solve returned a PlanResult that cannot be judged and stored ({type(err).__name__}: {err}); "
                "give waypoints as a [T, m] array of numbers and extras of numbers, strings, lists and dicts")
    return None


def _warm_up(judge, queries: dict) -> None:
    """Judge one standing-still path (a query's start, twice, for a goal at the start) and discard
    the verdict: the judge's compiled kernels are built, or loaded from numba's cache, at the
    worker's start (its ``worker_start_s``), so that no row's ``validate_s`` carries a compile
    (20-25 s for an arm's certified check in a fresh clone). A judge that raises here raises on
    the rows too, where each gets a ``crash`` row with the reason."""
    import numpy as np

    from cmpbench.validator import validate

    query = next(iter(queries.values()), None)
    if query is None:
        return
    still = np.stack([query.start, query.start])
    try:
        validate(judge, dataclasses.replace(query, goal=query.start.copy()), still)
    except Exception:
        pass


def _set_up(shard, device: str):
    """(planner, judge scenario, queries by id, Ready) or a :class:`SetupFailed`."""
    from cmpbench.planner import recording_checkpoints
    from cmpbench.registry import import_target

    try:
        scenario_cls = import_target(shard.scenario_target)
        planner_scenario, judge = scenario_cls(), scenario_cls()
        planner = import_target(shard.config.target)(**shard.config.params)
        ok, reason = planner.supports(planner_scenario)
        if not ok:
            return SetupFailed("unsupported", reason or "planner does not support this scenario")
        t0 = time.perf_counter()
        with recording_checkpoints() as checkpoints:
            planner.setup(planner_scenario, seed=shard.seed, device=device)
        setup_s = time.perf_counter() - t0
        seen = tuple(sorted(planner.training_query_ids())) if planner.learned else ()
        queries = {q.id: q for q in judge.queries(shard.split)}
        _warm_up(judge, queries)
    except CmpbenchError as err:  # bad input the user can fix: setup_error rows
        return SetupFailed("bad_input", str(err).replace("\n", " "))
    except Exception as err:  # a bug: crash rows; the batch goes on
        return SetupFailed("error", f"setup failed: {one_line(err)}")
    return planner, judge, queries, Ready(setup_s, seen, dict(checkpoints))


def worker_main(conn, shard, threads: int, device: str, sys_path: list[str] | None = None) -> None:
    """Serve one shard. ``sys_path``: the parent's import path now (the forkserver's is the one
    it had when it started), so that the worker imports every planner the parent can."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys_path is not None:
        sys.path[:] = list(dict.fromkeys([*sys_path, *sys.path]))
    os.environ["OMP_NUM_THREADS"] = os.environ["MKL_NUM_THREADS"] = str(threads)
    import numpy as np
    import torch

    from cmpbench.validator import check_query, judge_on_grid

    torch.set_num_threads(threads)
    torch.set_flush_denormal(True)
    got = _set_up(shard, device)
    if isinstance(got, SetupFailed):
        conn.send(got)
        return
    planner, judge, queries, ready = got
    conn.send(ready)
    budget = Budget(time_s=shard.config.budget_s, max_iterations=shard.config.max_iterations)
    cuda = device.startswith("cuda")
    while True:
        task: Task | None = conn.recv()
        if task is None:
            return
        query = queries[task.query_id].with_seed(task.seed)
        bad = check_query(judge, query)
        if bad:
            conn.send(Solved(None))
            conn.send(RowReady({"status": "invalid_query", "reason": bad}, None))
            continue
        if cuda:
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        try:   # the planner gets its own copy of the query: whatever it does to it, the judge's stays
            result, raised = planner.solve(dataclasses.replace(query, start=query.start.copy(),
                                                               goal=query.goal.copy()), budget), None
        except Exception as err:
            result, raised = None, err
        if cuda:
            torch.cuda.synchronize()
        time_s = time.perf_counter() - t0
        conn.send(Solved(time_s))
        problem = f"solve raised {one_line(raised)}" if raised is not None else _unusable(result)
        if problem:
            conn.send(RowReady({"status": "crash", "reason": problem, "time_s": time_s}, None))
            continue
        t1 = time.perf_counter()
        try:   # the judged path is the stored one
            waypoints, verdict = judge_on_grid(judge, query, result.waypoints, result.claimed_solved)
        except Exception as err:   # a bug of the scenario's checks, not of the planner: a row, not a dead worker
            conn.send(RowReady({"status": "crash", "reason": f"the validator raised {one_line(err)}",
                                "time_s": time_s}, None))
            continue
        row = {**verdict.as_row(), "time_s": time_s, "validate_s": time.perf_counter() - t1,
               "claimed_solved": bool(result.claimed_solved), "planner_extras": result.extras}
        own = result.extras.get("reason")
        if verdict.status == "no_solution" and isinstance(own, str) and own:
            row["reason"] = f"{verdict.reason}: {own}"        # the planner's own words: why it stopped
        if time_s > budget.time_s:
            row["status"], row["reason"] = "timeout", f"solve took {time_s:.3g} s > budget {budget.time_s:g} s"
        waypoints = None if waypoints is None else np.asarray(waypoints, dtype=np.float64)
        conn.send(RowReady(row, waypoints))
