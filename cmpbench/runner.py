"""The runner (SPEC §3.4, §3.5): expand a suite to shards, run each in a worker process under a
hard per-query timeout, and append one row per (config, scenario, query, repetition).

A planner that overruns is killed and recorded as ``timeout``; one that dies (an exception in
setup, a segfault in native code, an out-of-memory kill) is recorded as ``crash``; in both cases
the shard restarts at the next query. Nothing is averaged or dropped here: reports do that
from the rows.
"""
from __future__ import annotations

import datetime as dt
import json
import multiprocessing as mp
import os
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Callable

from tqdm import tqdm

from cmpbench.provenance import append_batch, batch_record, finish_batch
from cmpbench.registry import import_target
from cmpbench.results import ResultStore, row_key
from cmpbench.suite import Shard, Suite, stable_seed
from cmpbench.types import CmpbenchError
from cmpbench.worker import worker_main

VALIDATION_TIMEOUT_S = 900.0
Emit = Callable[[dict, object], None]


def _context():
    """A forkserver whose server has already imported torch and the worker: each worker then
    starts in tens of milliseconds instead of seconds, yet still from a clean process that never
    ran a planner (unlike plain fork from the parent). Falls back to spawn where unavailable."""
    if "forkserver" not in mp.get_all_start_methods():
        return mp.get_context("spawn")
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["numpy", "torch", "cmpbench.runner", "cmpbench.worker", "cmpbench.validator"])
    return ctx


def hard_timeout(budget_s: float) -> float:
    """Seconds after which a query's worker is killed: the budget plus a grace that absorbs
    planners finishing their last iteration, never enough to change a table."""
    return budget_s + max(2.0, 0.5 * budget_s)


def shard_tasks(shard: Shard, query_ids: list[str], base_seed: int) -> list[tuple[str, int]]:
    ids = query_ids[: shard.max_queries] if shard.max_queries else query_ids
    return [(qid, stable_seed(base_seed, shard.scenario_id, qid, shard.repetition)) for qid in ids]


class ShardRunner:
    """Runs one shard's queries in a child process, restarting it after a kill or a crash."""

    def __init__(self, suite: Suite, shard: Shard, emit: Emit) -> None:
        self.suite, self.shard, self.emit = suite, shard, emit
        self.ctx = _context()

    def _row(self, qid: str, seed: int, status: str, reason: str, setup_s=None, pid=None, **fields) -> dict:
        s = self.shard
        return {"suite": self.suite.name, "group": s.group, "config": s.config.label, "planner": s.config.planner_id,
                "params": s.config.params, "scenario": s.scenario_id, "split": s.split, "query_id": qid,
                "repetition": s.repetition, "seed": seed, "budget_s": s.config.budget_s, "device": self.suite.device,
                "threads": self.suite.threads, "status": status, "reason": reason, "setup_s": setup_s,
                "worker_pid": pid, "finished_at": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
                **fields}

    def _start(self):
        parent, child = self.ctx.Pipe()
        proc = self.ctx.Process(target=worker_main, args=(child, self.shard, self.suite.threads, self.suite.device),
                                daemon=True)
        proc.start()
        child.close()
        return proc, parent

    @staticmethod
    def _recv(proc, conn, timeout: float):
        """The next message, or ``"timeout"`` / ``"died"``."""
        if conn.poll(timeout):
            try:
                return conn.recv()
            except (EOFError, OSError):
                return "died"
        return "timeout" if proc.is_alive() else "died"

    @staticmethod
    def _stop(proc) -> None:
        if proc.is_alive():
            proc.kill()
        proc.join(10)

    @staticmethod
    def _death(proc) -> str:
        proc.join(10)
        code = proc.exitcode
        if code is not None and code < 0:
            return f"worker killed by signal {-code} ({_signal_name(-code)})"
        return f"worker exited with code {code}"

    def run(self, tasks: list[tuple[str, int]]) -> None:
        i = 0
        while i < len(tasks):
            t_start = time.perf_counter()
            proc, conn = self._start()
            msg = self._recv(proc, conn, self.suite.setup_timeout_s)
            if msg in ("timeout", "died") or msg[0] != "ready":
                if msg == "timeout":
                    status, reason = "timeout", f"setup exceeded {self.suite.setup_timeout_s:g} s"
                elif msg == "died":
                    status, reason = "crash", f"setup failed: {self._death(proc)}"
                elif msg[0] == "unsupported":
                    status, reason = "skipped", msg[1]
                else:
                    status, reason = "crash", f"setup failed: {msg[1]}"
                self._stop(proc)
                for qid, seed in tasks[i:]:
                    self.emit(self._row(qid, seed, status, reason), None)
                return
            _, setup_s, seen = msg
            seen = set(seen)
            start_s = time.perf_counter() - t_start - setup_s
            pid = proc.pid
            restart = False
            while i < len(tasks) and not restart:
                qid, seed = tasks[i]
                i += 1
                if qid in seen:
                    self.emit(self._row(qid, seed, "invalid_query", "query was in the planner's training data; "
                                        "a learned planner is never evaluated on its training queries",
                                        setup_s, pid), None)
                    continue
                conn.send((qid, seed))
                budget = self.shard.config.budget_s
                msg = self._recv(proc, conn, hard_timeout(budget))
                if msg == "timeout":
                    self._stop(proc)
                    self.emit(self._row(qid, seed, "timeout", f"killed after the hard timeout of "
                                        f"{hard_timeout(budget):g} s (budget {budget:g} s)", setup_s, pid,
                                        time_s=hard_timeout(budget)), None)
                    restart = True
                    continue
                if msg == "died":
                    self.emit(self._row(qid, seed, "crash", self._death(proc), setup_s, pid), None)
                    restart = True
                    continue
                msg = self._recv(proc, conn, VALIDATION_TIMEOUT_S)
                if msg in ("timeout", "died"):
                    self._stop(proc)
                    self.emit(self._row(qid, seed, "crash", f"validation did not finish ({msg})", setup_s, pid), None)
                    restart = True
                    continue
                _, fields, waypoints = msg
                self.emit(self._row(qid, seed, setup_s=setup_s, pid=pid, worker_start_s=start_s, **fields), waypoints)
            if not restart:
                conn.send(None)
                proc.join(30)
                self._stop(proc)


def _signal_name(num: int) -> str:
    import signal

    try:
        return signal.Signals(num).name
    except ValueError:
        return "unknown"


def query_ids_by_scenario(suite: Suite) -> tuple[dict[tuple[str, str], list[str]], list[Path]]:
    """Test/train/warm-up ids per (scenario, split), read through each scenario's own loader
    (so the sha256 pin is checked in the parent, before any worker starts)."""
    ids, files, instances = {}, [], {}
    for shard in suite.shards:
        key = (shard.scenario_id, shard.split)
        if key in ids:
            continue
        if shard.scenario_id not in instances:
            instances[shard.scenario_id] = import_target(shard.scenario_target)()
            files.append(instances[shard.scenario_id].query_file)
        ids[key] = [q.id for q in instances[shard.scenario_id].queries(shard.split)]
    return ids, files


def _check_same_inputs(out: Path, files: list[Path], suite: Suite) -> None:
    """Refuse to resume into rows that were planned on other frozen queries or other weights of
    a planner in this suite."""
    manifest = out / "manifest.json"
    if not manifest.exists():
        return
    from cmpbench.provenance import checkpoint_digests
    from cmpbench.scenario import file_sha256

    queries = {p.name: file_sha256(p) for p in files}
    used = {s.config.planner_id for s in suite.shards}
    weights = {k: v for k, v in checkpoint_digests().items() if k.split("/")[0] in used}
    for batch in json.loads(manifest.read_text())["batches"]:
        for kind, now, then in (("query file", queries, batch.get("query_files", {})),
                                ("checkpoint", weights, batch.get("checkpoints", {}))):
            for name, digest in then.items():
                if name in now and now[name] != digest:
                    raise CmpbenchError(f"{kind} {name} changed since rows in {out} were recorded (sha256 "
                                        f"{digest[:12]}… then, {now[name][:12]}… now); start a new --out instead "
                                        "of resuming")


def run_suite(suite: Suite, out: str | Path, *, resume: bool = False, jobs: int = 1, executor: str = "local",
              argv: list[str] | None = None, progress: bool = True) -> Path:
    """Run every shard of ``suite``, appending rows to ``out/runs.csv``; returns ``out``."""
    out = Path(out)
    if (out / "runs.csv").exists() and not resume:
        raise CmpbenchError(f"{out}/runs.csv already has results; pass --resume to continue it or choose "
                            "another --out")
    ids, files = query_ids_by_scenario(suite)
    _check_same_inputs(out, files, suite)
    store = ResultStore(out)
    done = store.finished_keys()
    work = []
    for shard in suite.shards:
        tasks = [t for t in shard_tasks(shard, ids[(shard.scenario_id, shard.split)], suite.base_seed)
                 if row_key({"config": shard.config.label, "scenario": shard.scenario_id, "split": shard.split,
                             "query_id": t[0], "repetition": shard.repetition}) not in done]
        if tasks:
            work.append((shard, tasks))
    total = sum(len(t) for _, t in work)
    append_batch(out, batch_record(suite, argv or sys.argv, files) | {"rows_todo": total, "rows_done_before": len(done)})
    os.environ.setdefault("OMP_NUM_THREADS", str(suite.threads))
    bar = tqdm(total=total, desc=f"{suite.name}", unit="run", disable=not progress, dynamic_ncols=True)
    lock = threading.Lock()
    counts: dict[str, int] = {}

    def emit(row: dict, waypoints) -> None:
        store.append(row, waypoints)
        with lock:
            counts[row["status"]] = counts.get(row["status"], 0) + 1
            bar.set_postfix_str(" ".join(f"{k}={v}" for k, v in sorted(counts.items())), refresh=False)
            bar.update(1)

    try:
        if executor == "local":
            with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
                for fut in [pool.submit(ShardRunner(suite, shard, emit).run, tasks) for shard, tasks in work]:
                    fut.result()
        elif executor == "ray":
            from cmpbench.ray_executor import run_on_ray

            run_on_ray(suite, work, emit)
        else:
            raise CmpbenchError(f"unknown executor {executor!r}; use local or ray")
    finally:
        bar.close()
        store.close()
        finish_batch(out, rows_written=sum(counts.values()), status_counts=counts)
    return out


def summary_line(out: Path) -> str:
    manifest = json.loads((Path(out) / "manifest.json").read_text())
    counts = manifest["batches"][-1].get("status_counts", {})
    return f"{sum(counts.values())} rows -> {out}/runs.csv (" + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) + ")"
