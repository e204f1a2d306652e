"""The planner conformance kit: a planner checked the way a benchmark will run and judge it.

The interface checks (attributes, parameters, ``supports``) run here; everything the planner does
on queries runs in the runner's worker (:class:`cmpbench.execution.shard.ShardRunner`), so a
``solve`` that hangs is killed at the hard timeout, one that crashes or returns something other
than a :class:`cmpbench.PlanResult` costs a row, and each path is moved to the waypoint grid and
judged by the validator exactly as in a suite. Each query is planned twice with its seed (the
second pass checks that the seed alone decides the path), and ``cbirrt`` plans the same queries
once: a planner that finds no valid path on queries ``cbirrt`` solves is not ready to benchmark.
"""
from __future__ import annotations

import json

import numpy as np

from cmpbench.planner import Planner
from cmpbench.registry import make_planner, make_scenario, planners, scenarios
from cmpbench.scenario import Scenario
from cmpbench.testing import CheckResult, run_checks
from cmpbench.types import CmpbenchError

#: Statuses of a query the planner finished by itself (anything else is a crash, a kill or refusal).
FINISHED = ("success", "invalid_path", "no_solution")
#: How many failing queries a check's line names.
SHOWN = 2
_reference_rows: dict[tuple, dict[str, dict]] = {}    # (planner, scenario, queries, budget, seed) -> rows by query


def subject(planner, scenario) -> str:
    pid = planner if isinstance(planner, str) else type(planner).id
    sid = scenario if isinstance(scenario, str) else scenario.id
    return f"planner {pid!r} on {sid!r}"


def _target(obj, kind: str) -> str:
    """``module:Class`` of an instance, importable by the worker process."""
    cls = type(obj)
    if cls.__module__ == "__main__" or "<locals>" in cls.__qualname__:
        raise CmpbenchError(f"the {kind} class {cls.__qualname__} is defined in {cls.__module__}: the check runs it in a "
                            f"worker process, as a benchmark does, which imports it by name; define it at the top "
                            f"level of a module (or pass its registered id)")
    return f"{cls.__module__}:{cls.__qualname__}"


def _shard(planner_id: str, target: str, params: dict, scenario_id: str, scenario_target: str, budget_s: float,
           seed: int):
    from cmpbench.suite import PlannerConfig, Shard

    config = PlannerConfig(planner_id, planner_id, params, 1, budget_s, target)
    return Shard("check", config, scenario_id, scenario_target, "test", 0, seed, None)


def _plan(shard, tasks: list[tuple[str, int]], setup_timeout_s: float) -> list[tuple[dict, np.ndarray | None]]:
    """``(row, waypoints)`` per task, from the runner's worker."""
    from cmpbench.execution.shard import ShardRunner
    from cmpbench.suite import Suite

    suite = Suite("check", {}, (shard,), 1, "cpu", setup_timeout_s, shard.base_seed)
    rows: list = []
    ShardRunner(suite, shard, lambda row, waypoints: rows.append((row, waypoints))).run(tasks)
    return rows


def _named(rows, limit: int = SHOWN) -> str:
    shown = "; ".join(f"{r['query_id']}: {r['status']}: {r['reason']}" for r in rows[:limit])
    return shown + (f"; and {len(rows) - limit} more" if len(rows) > limit else "")


def planner_checks(planner: Planner | str, scenario: Scenario | str = "sphere-v1", *, n_queries: int = 2,
                   budget_s: float = 5.0, deterministic: bool = True, seed: int = 0,
                   reference: str | None = "cbirrt", setup_timeout_s: float = 600.0) -> list[CheckResult]:
    """Every check of :func:`cmpbench.testing.check_planner`, run, one result each."""
    pl = make_planner(planner) if isinstance(planner, str) else planner
    sc = make_scenario(scenario) if isinstance(scenario, str) else scenario
    planner_id = planner if isinstance(planner, str) else type(pl).id
    target = planners.target(planner) if isinstance(planner, str) else _target(pl, "planner")
    scenario_target = scenarios.target(scenario) if isinstance(scenario, str) else _target(sc, "scenario")
    queries = sc.queries("test")[:n_queries]
    if not queries:
        raise CmpbenchError(f"{sc.id} has no test queries to check a planner on")
    shard = _shard(str(planner_id), target, pl.get_params(), sc.id, scenario_target, budget_s, seed)
    tasks = shard.tasks([q.id for q in queries])
    state: dict = {}

    def declared():
        assert isinstance(type(pl).id, str) and type(pl).id, "set the class attribute `id` to the registered id"
        assert isinstance(pl.capabilities, frozenset), "`capabilities` must be a frozenset of scenario capabilities"

    def params_roundtrip():
        params = pl.get_params()
        assert isinstance(params, dict), "get_params() must return a dict"
        json.dumps(params, default=str)
        clone = type(pl)(**params)
        assert clone.get_params() == params, ("__init__ must store each parameter unchanged under its own name (so "
                                              "type(p)(**p.get_params()) reproduces p); do work in setup(), not __init__")

    def supports():
        ok, reason = pl.supports(sc)
        assert isinstance(ok, bool) and (ok or isinstance(reason, str)), \
            "supports() must return (bool, reason) with a reason string when False"
        assert ok, f"planner does not support {sc.id}: {reason}; pick a scenario it supports for the check"

    def runs():
        got = _plan(shard, tasks + tasks, setup_timeout_s)      # each query twice: the second pass is the rerun
        state["first"], state["again"] = got[:len(tasks)], got[len(tasks):]
        broken = [r for r, _ in got if r["status"] not in FINISHED + ("timeout",)]
        assert not broken, (f"{len(broken)} of {len(got)} solves did not finish ({_named(broken)}); "
                            "setup() and solve() must not raise, and solve() must return a cmpbench.PlanResult")

    def within_budget():
        late = [r for r, _ in state["first"] + state["again"] if r["status"] == "timeout"]
        assert not late, f"{_named(late)}; stop by yourself once budget.time_s has passed"

    def finite():
        bad = [r for r, wp in state["first"] if wp is not None and not np.all(np.isfinite(np.asarray(wp, float)))]
        assert not bad, (f"the path of {', '.join(r['query_id'] for r in bad)} contains NaN or inf (a path with "
                         "NaN is never valid): return PlanResult.failure(reason) when there is no path")

    def claims_valid():
        claimed = [r for r, _ in state["first"] if r.get("claimed_solved")]
        wrong = [r for r in claimed if r["status"] != "success"]
        assert not wrong, (f"{len(wrong)} of {len(claimed)} paths it claims as solutions fail the validator "
                           f"({_named(wrong)}); check your edges with scenario.segment_free (the validator's test)")

    def beside_reference():
        if reference is None or reference == planner_id:
            return "no other planner to compare with"
        solved = {r["query_id"] for r, _ in state["first"] if r["status"] == "success"}
        ref = _reference(reference, sc, scenario_target, [q.id for q in queries], budget_s, seed, setup_timeout_s)
        theirs = sorted(q for q, r in ref.items() if r["status"] == "success")
        if not theirs:
            return f"{reference} solved none of these {len(queries)} queries within {budget_s:g} s: nothing to compare"
        assert solved & set(theirs), (f"no valid path on any of the {len(theirs)} queries {reference} solves within "
                                      f"{budget_s:g} s ({', '.join(theirs)}); "
                                      f"{_named([r for r, _ in state['first']], limit=1)}")
        return f"{len(solved & set(theirs))} of the {len(theirs)} queries {reference} solves"

    def seeded():
        if not deterministic:
            return "not checked: the planner is not deterministic"
        # A run that spent its budget stopped wherever the clock cut it, so only a query finished
        # well inside the budget (both times) has a path that the seed alone decides.
        pairs = [(a, b) for a, b in zip(state["first"], state["again"])
                 if a[0]["status"] == b[0]["status"] == "success"
                 and max(float(a[0]["time_s"]), float(b[0]["time_s"])) < 0.5 * budget_s]
        if not pairs:
            return "no query was solved twice inside half the budget: nothing to compare"
        differ = [a[0]["query_id"] for a, b in pairs if not np.array_equal(a[1], b[1], equal_nan=True)]
        assert not differ, (f"the same query.seed gave another path on {', '.join(differ)}; the same query.seed must "
                            "give the same path: seed every random generator from query.seed")

    checks = [("declared attributes", declared), ("parameters stored in __init__", params_roundtrip),
              ("supports()", supports), ("setup() and solve() run", runs), ("solve() keeps its budget", within_budget),
              ("paths are finite", finite), ("claimed paths pass the validator", claims_valid),
              (f"solves what {reference} solves", beside_reference), ("seeded determinism", seeded)]
    results = []
    for name, check in checks:
        results += run_checks([(name, check)])
        if name in ("supports()", "setup() and solve() run") and results[-1].problem and not _finished(state):
            return results + [CheckResult(n, f"not run: {name} failed") for n, _ in checks[len(results):]]
    return results


def _finished(state: dict) -> bool:
    """Whether the planner finished any query by itself (so the checks of its paths have something to read)."""
    return any(r["status"] in FINISHED for r, _ in state.get("first", []))


def _reference(planner_id: str, sc: Scenario, scenario_target: str, query_ids: list[str], budget_s: float, seed: int,
               setup_timeout_s: float) -> dict[str, dict]:
    """The reference planner's rows on these queries (planned once per process)."""
    key = (planner_id, scenario_target, tuple(query_ids), budget_s, seed)
    if key not in _reference_rows:
        ref = make_planner(planner_id)
        if not ref.supports(sc)[0]:
            _reference_rows[key] = {}
        else:
            shard = _shard(planner_id, planners.target(planner_id), ref.get_params(), sc.id, scenario_target, budget_s,
                           seed)
            _reference_rows[key] = {r["query_id"]: r for r, _ in _plan(shard, shard.tasks(query_ids), setup_timeout_s)}
    return _reference_rows[key]
