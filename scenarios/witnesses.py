"""Witnesses: a certified path for every published test query, found once, offline.

A query set of controlled difficulty is only useful if its queries can be solved at all: a
query no planner ever solves measures nothing, and a planner's 0 % on it cannot be told from
a planner's failure. So every test query of a witnessed scenario has a *witness*, a path that
the certified validator (:func:`cmpbench.validator.validate`) accepts, found offline with a long
budget by any planner and stored beside the frozen queries in ``scenarios/witnesses/<id>.npz``.
A test (``tests/test_witnesses.py``) re-judges every stored witness; nothing is re-planned.

Where the test split is drawn by a rule (the ball mechanisms from version 2), the scenario's
:meth:`witness_candidates` yields the candidates in order (its demo query first); the search
plans each until :attr:`n_test` have a witness, and the test split is those, in order
(:func:`witnessed_split`): a candidate without a witness is replaced by the next one, and the
file records how many were (``replaced``). A scenario with a fixed test split (the torus mazes)
has its stored test queries as the candidates, and every one must have a witness.

The search is a long run, resumable: each candidate's outcome is appended to
``build/witnesses/<id>.jsonl`` as it finishes, and a rerun continues after the last one::

    python -m cmpbench.scenarios.witnesses search ID [ID ...] --budget 120 --tries 2 --jobs 2
    python -m cmpbench.scenarios.witnesses search ID --budget 600 --tries 1 --retry-failed   # a longer try
    python -m cmpbench.scenarios.witnesses write ID [ID ...]     # the log -> witnesses/<id>.npz

The stored path is the found path with every waypoint removed that a certified straight
segment can skip (:func:`simplify`), so the files stay small; it is judged again after that.
"""
from __future__ import annotations

import argparse
import json
import multiprocessing
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from cmpbench.scenario import Scenario
from cmpbench.types import CmpbenchError, Query

WITNESS_DIR = Path(__file__).resolve().parent / "witnesses"
#: Stored waypoints are multiples of this power of two (exact in float64), kept as the integer
#: steps between waypoints, which compress where float64 mantissas do not; the stored path is
#: the one judged, and it is judged again after rounding.
STEP = 2.0 ** -20
LOG_DIR = Path("build") / "witnesses"
#: The witness search's planner: the strongest here on these problems (``scenarios/docs/chain.md``).
PLANNER = "cbirrt"


def witness_file(scenario_id: str) -> Path:
    return WITNESS_DIR / f"{scenario_id}.npz"


def candidates(scenario: Scenario) -> Iterator[dict]:
    """The scenario's test candidates as query records with a ``key``: its own
    ``witness_candidates()`` where it draws them by a rule, else its stored test queries."""
    if hasattr(scenario, "witness_candidates"):
        yield from scenario.witness_candidates()
        return
    for q in scenario.queries("test"):
        yield {"id": q.id, "start": q.start.tolist(), "goal": q.goal.tolist(), "key": q.id}


def wanted(scenario: Scenario) -> int:
    """How many witnessed test queries the scenario needs: its ``n_test`` where it draws them,
    else every stored test query."""
    return getattr(scenario, "n_test", None) or len(scenario.queries("test"))


def witness_key(query: Query) -> str:
    """The key a test query's witness is stored under: its candidate's, else its id."""
    return f"candidate-{query.meta['candidate']}" if "candidate" in query.meta else query.id


def _query(record: dict) -> Query:
    return Query(record["id"], np.asarray(record["start"], float), np.asarray(record["goal"], float),
                 meta=record.get("meta", {}))


# ----------------------------------------------------------------------------- stored file
def load_witnesses(scenario_id: str) -> tuple[dict[str, np.ndarray], dict]:
    """``(paths by key, record)`` of ``witnesses/<id>.npz``; the record holds every searched
    candidate's attempts (``searched``), the witnessed count and ``replaced``."""
    file = witness_file(scenario_id)
    if not file.exists():
        raise CmpbenchError(f"{scenario_id} has no witness file {file.name}; run `python -m "
                            f"cmpbench.scenarios.witnesses search {scenario_id}`, then `... write {scenario_id}`")
    with np.load(file) as data:
        record = json.loads(str(data["record"]))
        first, steps, lengths = data["first"], data["steps"].astype(np.int64), data["lengths"]
    ends = np.cumsum(lengths - 1)
    paths = {key: np.cumsum(np.concatenate([start[None], steps[end - (n - 1):end]]), axis=0) * STEP
             for key, start, n, end in zip(record["witnessed"], first, lengths, ends)}
    return paths, record


def witnessed_split(scenario: Scenario, stream: Iterator[dict], n: int, prefix: str = "test") -> list[dict]:
    """The first ``n`` candidates of ``stream`` that have a stored witness, as query records (the
    demo's query keeps its id; the others are ``prefix-0 …`` with their ``candidate`` index)."""
    paths, record = load_witnesses(scenario.id)
    out: list[dict] = []
    drawn = 0
    for rec in stream:
        if len(out) == n:
            return out
        key = rec.pop("key")
        if key not in record["searched"]:
            raise CmpbenchError(f"{scenario.id}: candidate {key} was never searched for a witness; continue "
                                f"`python -m cmpbench.scenarios.witnesses search {scenario.id}`, then write it")
        if key in paths:
            if "candidate" in rec.get("meta", {}):
                rec["id"], drawn = f"{prefix}-{drawn}", drawn + 1
            out.append(rec)
    if len(out) == n:
        return out
    raise CmpbenchError(f"{scenario.id}: the candidate stream ended after {len(out)} of {n} witnessed queries")


# ------------------------------------------------------------------------------ the search
def simplify(scenario: Scenario, path: np.ndarray) -> np.ndarray:
    """``path`` without the waypoints a certified straight segment can skip: from each kept
    waypoint, the farthest later one reachable by one certified segment (doubling, then
    bisecting, the jump). Every segment of the result is certified, so a valid path stays valid."""
    path = np.asarray(path, dtype=np.float64)
    kept, i = [0], 0
    while i < len(path) - 1:
        good, jump = 1, 1
        while i + 2 * jump < len(path) and scenario.segment_free(path[i], path[i + 2 * jump]):
            good = jump = 2 * jump
        lo, hi = good, min(2 * jump, len(path) - 1 - i)
        if hi > lo and scenario.segment_free(path[i], path[i + hi]):
            lo = hi
        while hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (mid, hi) if scenario.segment_free(path[i], path[i + mid]) else (lo, mid)
        i += lo
        kept.append(i)
    return path[kept]


def make(spec: str) -> Scenario:
    """A scenario from its registered id or from a family target such as
    ``cmpbench.scenarios.implicit_chain:ChainScenario(links=7, n_walls=2, extra=1, version=2)`` (a
    variant is searched, and its queries written, before its id is registered)."""
    from cmpbench.registry import import_target, make_scenario

    return import_target(spec)() if ":" in spec else make_scenario(spec)


_WORKER: dict = {}


def _init_worker(spec: str) -> None:
    import torch

    from cmpbench.registry import make_planner

    torch.set_num_threads(1)
    _WORKER.update(scenario=make(spec), judge=make(spec), planner=make_planner(PLANNER))


def _search_one(task: tuple[int, dict, float, int, list]) -> dict:
    """Plan one candidate with ``tries`` seeds of the planner, each with the full budget, until
    one path passes the validator; the outcome as a log line (after the candidate's ``earlier``
    attempts, whose seeds the new ones do not repeat)."""
    from cmpbench.types import Budget
    from cmpbench.validator import validate

    position, rec, budget_s, tries, earlier = task
    sc, judge, planner = _WORKER["scenario"], _WORKER["judge"], _WORKER["planner"]
    query, attempts, path = _query(rec), list(earlier), None
    for attempt in range(len(earlier), len(earlier) + tries):
        seed = 100_000 * attempt + position
        planner.setup(sc, seed=seed)
        t0 = time.perf_counter()
        try:
            result = planner.solve(query.with_seed(seed), Budget(time_s=budget_s))
            status = validate(judge, query, result.waypoints, result.claimed_solved).status
        except Exception as err:  # a crash costs this attempt, not the search
            result, status = None, f"crash: {type(err).__name__}: {err}"[:200]
        attempts.append({"planner": PLANNER, "seed": seed, "budget_s": budget_s, "status": status,
                         "time_s": round(time.perf_counter() - t0, 3)})
        if status == "success":        # on the stored grid first, so the simplified path is the stored one
            path = np.rint(np.asarray(result.waypoints, dtype=np.float64) / STEP) * STEP
            if validate(judge, query, path).status == "success":
                path = simplify(judge, path)
                attempts[-1]["waypoints"] = [len(result.waypoints), len(path)]
                break
            attempts[-1]["status"] = status = "fails on the stored grid"
            path = None
    return {"key": rec["key"], "start": rec["start"], "goal": rec["goal"], "attempts": attempts,
            "path": None if path is None else path.tolist()}


def read_log(scenario_id: str, log_dir: Path = LOG_DIR) -> dict[str, dict]:
    """The search log's entries by key (a line cut short by a kill is ignored: it is redone)."""
    file = Path(log_dir) / f"{scenario_id}.jsonl"
    out = {}
    if file.exists():
        for line in file.read_text().splitlines():
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:
                continue
            out[entry["key"]] = entry
    return out


def search(spec: str, *, budget_s: float, tries: int, jobs: int, retry_failed: bool = False,
           log_dir: Path = LOG_DIR) -> None:
    """Search candidates of the scenario ``spec`` (:func:`make`) in order, ``jobs`` at a time,
    until the first :func:`wanted` witnessed ones are known; outcomes are appended to the log as
    they arrive (resumable). ``retry_failed``: also search again, after their earlier attempts,
    the candidates met so far without a witness that were never tried with ``budget_s``."""
    from tqdm import tqdm

    sc = make(spec)
    scenario_id, n = sc.id, wanted(sc)
    log_dir = Path(log_dir)
    log_dir.mkdir(parents=True, exist_ok=True)
    done = read_log(scenario_id, log_dir)
    stream = enumerate(candidates(sc))
    found, bar = 0, tqdm(total=n, desc=f"{scenario_id} witnesses", mininterval=30)
    hang_s = 2 * tries * budget_s + 120
    with open(log_dir / f"{scenario_id}.jsonl", "a") as log:
        pool = multiprocessing.get_context("spawn").Pool(jobs, initializer=_init_worker, initargs=(spec,))
        try:
            while found < n:
                batch = []                  # the next candidates to search, at most `jobs`
                for position, rec in stream:
                    entry = done.get(rec["key"])
                    again = (retry_failed and entry is not None and entry["path"] is None
                             and max(a.get("budget_s", 0) for a in entry["attempts"]) < budget_s)
                    if entry is not None and not again:
                        found += entry["path"] is not None
                    else:
                        batch.append((position, rec, entry["attempts"] if entry else []))
                    if len(batch) == jobs or found + len(batch) >= n:
                        break
                else:
                    if not batch and found < n:
                        raise CmpbenchError(f"{scenario_id}: the candidate stream ended with {found} witnesses")
                pending = [pool.apply_async(_search_one, ((p, r, budget_s, tries, e),)) for p, r, e in batch]
                for (position, rec, earlier), result in zip(batch, pending):
                    try:
                        entry = result.get(timeout=hang_s)
                    except multiprocessing.TimeoutError:   # a hung planner: its candidate has no witness
                        entry = {"key": rec["key"], "start": rec["start"], "goal": rec["goal"], "path": None,
                                 "attempts": earlier + [{"planner": PLANNER, "status": "hung", "budget_s": budget_s}]}
                        pool.terminate()
                        pool = multiprocessing.get_context("spawn").Pool(jobs, initializer=_init_worker,
                                                                         initargs=(spec,))
                    log.write(json.dumps(entry) + "\n")
                    log.flush()
                    done[rec["key"]] = entry
                    found += entry["path"] is not None
                bar.n = min(found, n)
                bar.refresh()
        finally:
            pool.terminate()
            bar.close()


def write(spec: str, log_dir: Path = LOG_DIR) -> Path:
    """``witnesses/<id>.npz`` from the search log of the scenario ``spec`` (:func:`make`): the
    candidates in order up to the :attr:`n_test`-th witnessed one, each checked to be the
    candidate it claims to be."""
    from cmpbench.validator import validate

    sc = make(spec)
    scenario_id, n = sc.id, wanted(sc)
    log = read_log(scenario_id, log_dir)
    searched, witnessed, paths = {}, [], []
    for rec in candidates(sc):
        if len(witnessed) == n:
            break
        entry = log.get(rec["key"])
        if entry is None:
            raise CmpbenchError(f"{scenario_id}: candidate {rec['key']} is not in the search log yet; "
                                f"continue `python -m cmpbench.scenarios.witnesses search {scenario_id}`")
        if not (np.array_equal(entry["start"], rec["start"]) and np.array_equal(entry["goal"], rec["goal"])):
            raise CmpbenchError(f"{scenario_id}: the log's {rec['key']} is another pair than the candidate "
                                "stream's (the generator changed): search again into an empty log")
        searched[rec["key"]] = entry["attempts"]
        if entry["path"] is not None:
            path = np.rint(np.asarray(entry["path"], dtype=np.float64) / STEP).astype(np.int64)
            verdict = validate(sc, _query(rec), path * STEP)
            if verdict.status != "success":
                raise CmpbenchError(f"{scenario_id} {rec['key']}: the rounded witness fails: {verdict.reason}")
            witnessed.append(rec["key"])
            paths.append(path)
    if len(witnessed) < n:
        raise CmpbenchError(f"{scenario_id}: only {len(witnessed)} of {n} candidates are witnessed")
    record = {"scenario": scenario_id, "planner": PLANNER, "witnessed": witnessed,
              "replaced": len(searched) - len(witnessed), "searched": searched}
    WITNESS_DIR.mkdir(parents=True, exist_ok=True)
    file = witness_file(scenario_id)
    np.savez_compressed(file, record=np.array(json.dumps(record, sort_keys=True)), first=np.stack([p[0] for p in paths]),
                        steps=np.concatenate([np.diff(p, axis=0) for p in paths]).astype(np.int32),
                        lengths=np.array([len(p) for p in paths]))
    return file


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m cmpbench.scenarios.witnesses", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    find = sub.add_parser("search", help="plan candidates until each scenario's test split is witnessed")
    find.add_argument("ids", nargs="+", help="registered ids or family targets (module:Class(dials))")
    find.add_argument("--budget", type=float, default=120.0, help="seconds per try (default 120)")
    find.add_argument("--tries", type=int, default=2, help="seeds per candidate (default 2)")
    find.add_argument("--jobs", type=int, default=2)
    find.add_argument("--retry-failed", action="store_true",
                      help="search again the candidates without a witness never tried with this budget")
    store = sub.add_parser("write", help="write witnesses/<id>.npz from the search log")
    store.add_argument("ids", nargs="+")
    args = parser.parse_args(argv)
    for sid in args.ids:
        if args.command == "search":
            search(sid, budget_s=args.budget, tries=args.tries, jobs=args.jobs, retry_failed=args.retry_failed)
        else:
            file = write(sid)
            _, record = load_witnesses(file.stem)
            print(f"{file.name}: {len(record['witnessed'])} witnessed, {record['replaced']} replaced, "
                  f"{file.stat().st_size / 1e3:.0f} kB")


if __name__ == "__main__":
    main()
