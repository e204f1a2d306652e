"""Run a suite: expand it to shards, skip the rows already finished, hand the
rest to an executor, append one row per (config, scenario, query, repetition) as it comes.

Nothing is averaged or dropped here: reports do that from the rows. Ctrl-C stops the run
within about a second (queued shards are dropped, running workers killed, the queries in
flight get no row); a second Ctrl-C kills the workers and exits at once. ``--resume`` then
plans exactly the missing keys.
"""
from __future__ import annotations

import csv
import dataclasses
import json
import os
import signal
import sys
import threading
from pathlib import Path

from tqdm import tqdm

from cmpbench.execution.executors import Executor, LocalExecutor
from cmpbench.execution.messages import Ready, SetupFailed
from cmpbench.execution.shard import ShardWork, kill_live_workers
from cmpbench.grid import COARSE_BITS, MARGIN_BITS, grid_step
from cmpbench.provenance import append_batch, batch_record, checkpoint_digests, finish_batch, update_batch
from cmpbench.registry import import_target
from cmpbench.results import RETRIED_STATUSES, ResultStore, check_results_file, check_writable, row_key
from cmpbench.scenario import file_sha256
from cmpbench.suite import Shard, Suite
from cmpbench.types import CmpbenchError


@dataclasses.dataclass
class RunResult:
    out: Path
    counts: dict[str, int]
    setup_failures: list[tuple[Shard, SetupFailed]]
    interrupted: bool = False

    def summary_line(self) -> str:
        if not self.counts and not self.interrupted:
            return f"nothing left to run: every row of this suite is in {self.out}/runs.csv"
        return (f"{sum(self.counts.values())} rows -> {self.out}/runs.csv ("
                + ", ".join(f"{k} {v}" for k, v in sorted(self.counts.items())) + ")")


def query_ids_by_scenario(suite: Suite) -> tuple[dict[tuple[str, str], list[str]], list[Path], dict[str, float]]:
    """Ids per (scenario, split), read through each scenario's own loader (so the sha256 pin
    is checked in the parent, before any worker starts); the query files; and each scenario's
    waypoint grid step (:mod:`cmpbench.grid`), which the manifest records."""
    ids, files, instances = {}, [], {}
    for shard in suite.shards:
        key = (shard.scenario_id, shard.split)
        if key in ids:
            continue
        if shard.scenario_id not in instances:
            instances[shard.scenario_id] = import_target(shard.scenario_target)()
            files.append(instances[shard.scenario_id].query_file)
        ids[key] = [q.id for q in instances[shard.scenario_id].queries(shard.split)]
    steps = {sid: float(grid_step(scenario)[0]) for sid, scenario in instances.items()}
    return ids, files, steps


def _manifest_batches(out: Path) -> list[dict]:
    manifest = out / "manifest.json"
    if not manifest.exists():
        return []
    try:
        return list(json.loads(manifest.read_text())["batches"])
    except (ValueError, KeyError, TypeError, UnicodeDecodeError):
        raise CmpbenchError(f"{manifest} is not a cmpbench manifest; give the directory of a cmpbench run, or "
                            "another --out") from None


def _check_same_suite(out: Path, suite: Suite) -> None:
    """Refuse to resume into rows of another suite, or into rows whose configuration label now
    stands for other settings (planner, parameters, budget): appended rows would be read as
    one experiment with them. New labels, queries and repetitions are what resuming adds."""
    names = [b.get("suite_name") or (b.get("suite") or {}).get("name") for b in _manifest_batches(out)]
    rows = []
    if (out / "runs.csv").is_file():
        with open(out / "runs.csv", newline="") as f:
            rows = list(csv.DictReader(f))
    for name in [*names, *(r["suite"] for r in rows)]:
        if name and name != suite.name:
            raise CmpbenchError(f"{out} holds rows of suite {name!r}, not {suite.name!r}; give another --out (or "
                                f"resume it with suite {name!r})")
    now: dict[str, set[tuple]] = {}
    for s in suite.shards:
        now.setdefault(s.config.label, set()).add(_settings(s.config.planner_id, s.config.params, s.config.budget_s))
    for row in rows:
        if row["config"] in now:
            then = _settings(row["planner"], json.loads(row["params"] or "{}"), float(row["budget_s"]))
            if then not in now[row["config"]]:
                field, was, gives = next((f, a, b) for f, a, b in zip(("planner", "params", "budget_s"), then,
                                                                      min(now[row["config"]])) if a != b)
                raise CmpbenchError(f"rows of {row['config']!r} in {out} were planned with {field} {was}, this suite "
                                    f"gives {gives}; give another --out (or give the config another label)")


def _settings(planner: str, params: dict, budget_s: float) -> tuple:
    return planner, json.dumps(params, sort_keys=True, default=str), float(budget_s)


def _check_same_inputs(out: Path, files: list[Path], suite: Suite) -> None:
    """Refuse to resume into rows that were planned on other frozen queries or other weights of
    a planner in this suite."""
    queries = {p.name: file_sha256(p) for p in files}
    used = {s.config.planner_id for s in suite.shards}
    weights = {k: v for k, v in checkpoint_digests().items() if k.split("/")[0] in used}
    for batch in _manifest_batches(out):
        for kind, now, then in (("query file", queries, batch.get("query_files", {})),
                                ("checkpoint", weights, batch.get("checkpoints", {}))):
            for name, digest in then.items():
                if name in now and now[name] != digest:
                    raise CmpbenchError(f"{kind} {name} changed since rows in {out} were recorded (sha256 "
                                        f"{digest[:12]}… then, {now[name][:12]}… now); start a new --out instead "
                                        "of resuming")


def _work(planned: list[tuple[Shard, list]], done: set) -> list[ShardWork]:
    work = []
    for shard, all_tasks in planned:
        tasks = [t for t in all_tasks
                 if row_key({"config": shard.config.label, "scenario": shard.scenario_id, "split": shard.split,
                             "query_id": t[0], "repetition": shard.repetition}) not in done]
        if tasks:
            work.append(ShardWork(shard, tasks))
    return work


class _Interrupts:
    """While a run is going: the first SIGINT sets ``stop``, a second kills every worker and
    exits with 130 at once. Only installed in the main thread (where Python runs handlers)."""

    def __init__(self, stop: threading.Event) -> None:
        self.stop, self.previous = stop, None

    def _handler(self, signum, frame) -> None:
        if self.stop.is_set():
            kill_live_workers()
            os._exit(130)
        self.stop.set()
        print("\ncmpbench: stopping (Ctrl-C again to kill at once)", file=sys.stderr, flush=True)

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            self.previous = signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        if self.previous is not None:
            signal.signal(signal.SIGINT, self.previous)


def run_suite(suite: Suite, out: str | Path, *, resume: bool = False, executor: Executor | None = None,
              argv: list[str] | None = None, progress: bool = True) -> RunResult:
    """Run every shard of ``suite``, appending rows to ``out/runs.csv``. Raises
    :class:`KeyboardInterrupt` after a clean stop on Ctrl-C (the rows so far are kept)."""
    out = Path(out)
    check_writable(out, "--out")
    if (out / "runs.csv").exists() and not resume:
        raise CmpbenchError(f"{out}/runs.csv already has results; pass --resume to continue it or choose "
                            "another --out")
    if (out / "runs.csv").is_file() and (out / "runs.csv").stat().st_size:
        check_results_file(out / "runs.csv")
    _check_same_suite(out, suite)
    executor = executor or LocalExecutor()
    ids, files, steps = query_ids_by_scenario(suite)
    planned = [(s, s.tasks(ids[(s.scenario_id, s.split)])) for s in suite.shards]   # checks query selections
    _check_same_inputs(out, files, suite)
    store = ResultStore(out, retry=RETRIED_STATUSES)
    done = store.finished_keys()
    work = _work(planned, done)
    if not work:   # nothing left to plan: leave the manifest as it is (no empty batch)
        store.close()
        return RunResult(out, {}, [])
    total = sum(len(w.tasks) for w in work)
    append_batch(out, batch_record(suite, argv or sys.argv, files) | {
        "rows_todo": total, "rows_done_before": len(done),
        "waypoint_grid": {"margin_bits": MARGIN_BITS, "step": steps, "coarse_margin_bits": COARSE_BITS}})
    os.environ.setdefault("OMP_NUM_THREADS", str(suite.threads))
    bar = tqdm(total=total, desc=f"{suite.name}", unit="run", disable=not progress, dynamic_ncols=True)
    lock = threading.Lock()
    counts: dict[str, int] = {}
    loaded: dict[str, dict] = {}

    def emit(row: dict, waypoints) -> None:
        store.append(row, waypoints)
        with lock:
            counts[row["status"]] = counts.get(row["status"], 0) + 1
            bar.set_postfix_str(" ".join(f"{k}={v}" for k, v in sorted(counts.items())), refresh=False)
            bar.update(1)

    def on_ready(shard: Shard, ready: Ready) -> None:
        key = f"{shard.config.label} on {shard.scenario_id}"
        with lock:
            if ready.checkpoints and key not in loaded:
                loaded[key] = ready.checkpoints
                update_batch(out, checkpoints_loaded=loaded)

    stop = threading.Event()
    result = RunResult(out, counts, [])
    try:
        with _Interrupts(stop):
            result.setup_failures = executor.run(suite, work, emit, stop, on_ready)
        result.interrupted = stop.is_set()
    finally:
        bar.close()
        store.close()
        finish_batch(out, rows_written=sum(counts.values()), status_counts=counts, interrupted=stop.is_set(),
                     setup_failures=[f"{s.config.label} on {s.scenario_id}: {f.reason}" for s, f in
                                     result.setup_failures])
    if result.interrupted:
        raise KeyboardInterrupt
    return result
