"""Expert data for CoMPNetX: constrained RRT-Connect paths on training queries only.

The expert is whatever planner the config names (by default OMPL's projected RRT-Connect, the
constrained RRTConnect of the CoMPNetX paper), reached only through the Planner interface, and
a path is kept only if :func:`cmpbench.validator.validate` accepts it — the network never
imitates a path the benchmark would reject. Queries come from the scenario's ``train`` split,
topped up with random on-manifold pairs drawn with a fixed seed when the split is too small;
test queries are never used. Paths are planned by a pool of worker processes (each builds its
own scenario and expert planner) and the wall time of the whole generation is recorded.
"""
from __future__ import annotations

import dataclasses
import multiprocessing
import time

import numpy as np

from cmpbench.queries import random_pairs
from cmpbench.registry import make_planner, make_scenario
from cmpbench.scenario import Scenario
from cmpbench.types import Budget, CmpbenchError, Query
from cmpbench.validator import validate

EXTRA_PREFIX = "compnetx-extra"


@dataclasses.dataclass
class ExpertData:
    paths: list[np.ndarray]            # validated expert paths, [T_i, m] each
    query_ids: list[str]               # ids of the scenario's own queries given to the expert
    statuses: dict[str, int]           # validator status → count over all attempted queries
    generation_s: float                # wall time of the whole generation (all workers)


def training_queries(scenario: Scenario, n: int, seed: int) -> list[Query]:
    """The scenario's ``train`` split, topped up to ``n`` queries with random on-manifold pairs
    (ids ``compnetx-extra-<k>``) drawn from ``seed``. Never the test split."""
    queries = scenario.queries("train")[:n]
    if len(queries) < n:
        rng = np.random.default_rng(seed)
        min_sep = 0.1 * float(np.mean(np.ptp(scenario.bounds, axis=1)))
        for rec in random_pairs(scenario, rng, n - len(queries), EXTRA_PREFIX, min_separation=min_sep):
            queries.append(Query(id=rec["id"], start=np.asarray(rec["start"]), goal=np.asarray(rec["goal"]),
                                 split="train"))
    return queries


# One expert per worker process, built once by the pool initializer.
_WORKER: dict = {}


def _init_worker(scenario_id: str, planner_id: str, planner_params: dict, seed: int) -> None:
    import torch

    torch.set_num_threads(1)
    scenario = make_scenario(scenario_id)
    planner = make_planner(planner_id, **planner_params)
    planner.setup(scenario, seed=seed, device="cpu")
    _WORKER.update(scenario=scenario, planner=planner)


def _solve(task: tuple[Query, float]) -> tuple[str, np.ndarray | None, str]:
    query, time_s = task
    scenario, planner = _WORKER["scenario"], _WORKER["planner"]
    try:
        result = planner.solve(query, Budget(time_s=time_s))
    except Exception as err:  # an expert crash costs one query, not the data set
        return query.id, None, f"crash: {type(err).__name__}"
    check = validate(scenario, query, result.waypoints, result.claimed_solved)
    waypoints = np.asarray(result.waypoints, dtype=np.float64) if check.status == "success" else None
    return query.id, waypoints, check.status


def _in_pools(tasks: list, workers: int, init, init_args: tuple, solve, progress, hang_s: float) -> list:
    """``solve`` over ``tasks`` (``(query, time_s)``) in worker processes started with
    ``init(*init_args)``, in order. A planner can hang inside C++ where no time budget reaches it (OMPL's atlas sampler once looped for over ten minutes on a
    panda-tray-v1 train query): a result not back ``hang_s`` after it is awaited counts as
    ``hung``, the pool and its workers are killed, and the remaining tasks go to a fresh pool.
    The wait is long enough for a task still queued behind a running one."""
    results: list = []
    while len(results) < len(tasks):
        todo = tasks[len(results):]
        with multiprocessing.get_context("spawn").Pool(workers, initializer=init, initargs=init_args) as pool:
            pending = [pool.apply_async(solve, (task,)) for task in todo]
            for task, result in zip(todo, pending):
                try:
                    results.append(result.get(timeout=hang_s))
                except multiprocessing.TimeoutError:
                    results.append((task[0].id, None, "hung"))
                    break               # leaving the block terminates the pool, hung worker included
                finally:
                    progress.update(1)
    return results


def generate_expert_paths(scenario_id: str, queries: list[Query], *, planner_id: str = "ompl-rrtconnect",
                          planner_params: dict | None = None, time_s: float = 5.0, workers: int = 2,
                          seed: int = 0, progress: bool = True) -> ExpertData:
    """Plan every query with the expert in ``workers`` processes (``workers=1``: in this
    process); keep validated paths only.

    Query ``i`` is solved with seed ``seed + i`` so the data set does not depend on which worker
    took which query.
    """
    if any(q.split == "test" for q in queries):
        raise CmpbenchError("expert data must not use test queries; pass training queries "
                            "(cmpbench.planners.compnetx.data.training_queries)")
    from tqdm import tqdm

    tasks = [(q.with_seed(seed + i), float(time_s)) for i, q in enumerate(queries)]
    init_args = (scenario_id, planner_id, dict(planner_params or {}), seed)
    bar = dict(total=len(tasks), disable=not progress, desc=f"expert paths ({planner_id}, {scenario_id})", unit="query")
    t0 = time.perf_counter()
    if workers == 1:  # in this process: no start-up cost, and a debugger sees the expert
        _init_worker(*init_args)
        results = [_solve(task) for task in tqdm(tasks, **bar)]
        _WORKER.clear()
    else:  # spawn: OMPL and pybullet state must not be inherited through fork from the parent
        with tqdm(**bar) as progress:
            results = _in_pools(tasks, workers, _init_worker, init_args, _solve, progress, hang_s=3 * time_s + 60)
    generation_s = time.perf_counter() - t0
    statuses: dict[str, int] = {}
    for _, _, status in results:
        statuses[status] = statuses.get(status, 0) + 1
    own_ids = [q.id for q in queries if not q.id.startswith(EXTRA_PREFIX)]
    return ExpertData(paths=[wp for _, wp, _ in results if wp is not None], query_ids=own_ids,
                      statuses=statuses, generation_s=generation_s)


def resample(path: np.ndarray, spacing: float) -> np.ndarray:
    """States every ``spacing`` of arc length along ``path`` (linear between its waypoints),
    both endpoints kept: expert planners return waypoints at arbitrary spacings, while the
    network must learn one step of a fixed size."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    k = max(1, int(np.ceil(arc[-1] / spacing)))
    s = np.linspace(0.0, arc[-1], k + 1)
    return np.stack([np.interp(s, arc, path[:, j]) for j in range(path.shape[1])], axis=1)


def training_pairs(paths: list[np.ndarray], spacing: float, rng: np.random.Generator
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(current, target, next)`` triples from the resampled expert paths.

    Each path is used in both directions (the planner grows a tree from each end). For every
    state the target is the path's end and, as augmentation, one random later state of the same
    path: a sub-path of an expert path is an expert path for its own endpoints, and at planning
    time the target is the other tree's newest node, rarely the query's goal.
    """
    cur, tgt, nxt = [], [], []
    for path in paths:
        for p in (path, path[::-1]):
            r = resample(p, spacing)
            n = len(r) - 1
            idx = np.arange(n)
            later = rng.integers(idx + 1, n + 1)
            for target in (np.full(n, n), later):
                cur.append(r[idx]), tgt.append(r[target]), nxt.append(r[idx + 1])
    return np.concatenate(cur), np.concatenate(tgt), np.concatenate(nxt)
