"""The parent side of one shard: run its queries in a worker process under a hard per-query
timeout, restart the worker after a kill or a crash, and turn every outcome into a row.

A planner that overruns is killed and recorded as ``timeout``; one that dies (a segfault in
native code, an out-of-memory kill) is recorded as ``crash`` with the signal's name; a setup
that refuses its input is ``setup_error``. When the run is stopped (Ctrl-C) the worker is
killed and the query in flight gets no row, so ``--resume`` plans it again.
"""
from __future__ import annotations

import dataclasses
import datetime as dt
import multiprocessing as mp
import signal
import sys
import threading
import time
from typing import Callable

from cmpbench.execution.messages import Ready, RowReady, SetupFailed, Silence, Solved, Task
from cmpbench.execution.worker import worker_main
from cmpbench.suite import Shard, Suite

VALIDATION_TIMEOUT_S = 900.0
POLL_S = 0.05          # how often a waiting shard looks at the stop event
INTERRUPT_GRACE_S = 1.0
Emit = Callable[[dict, object], None]

_live: set = set()     # every worker process alive now, so that a second Ctrl-C can kill them all
_live_lock = threading.Lock()


@dataclasses.dataclass(frozen=True)
class ShardWork:
    """A shard and the ``(query id, seed)`` tasks of it that still need a row."""
    shard: Shard
    tasks: list[tuple[str, int]]


def hard_timeout(budget_s: float) -> float:
    """Seconds after which a query's worker is killed: the budget plus a grace that absorbs
    planners finishing their last iteration, never enough to change a table."""
    return budget_s + max(2.0, 0.5 * budget_s)


def _context():
    """A forkserver whose server has already imported torch and the worker: each worker then
    starts in tens of milliseconds instead of seconds, yet still from a clean process that never
    ran a planner (unlike plain fork from the parent). Falls back to spawn where unavailable."""
    if "forkserver" not in mp.get_all_start_methods():
        return mp.get_context("spawn")
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["cmpbench.execution.ignore_sigint", "numpy", "torch",
                                "cmpbench.execution.worker", "cmpbench.validator"])
    return ctx


def kill_live_workers() -> None:
    with _live_lock:
        for proc in list(_live):
            if proc.is_alive():
                proc.kill()


def _signal_name(num: int) -> str:
    try:
        return signal.Signals(num).name
    except ValueError:
        return "unknown"


class ShardRunner:
    """Runs one shard's queries in a child process, restarting it after a kill or a crash.
    ``stop`` (set on Ctrl-C) makes it kill its worker and return within :data:`POLL_S`."""

    def __init__(self, suite: Suite, shard: Shard, emit: Emit, stop: threading.Event | None = None,
                 on_ready: Callable[[Shard, Ready], None] | None = None) -> None:
        self.suite, self.shard, self.emit = suite, shard, emit
        self.stop = stop or threading.Event()
        self.on_ready = on_ready
        self.ctx = _context()
        self.setup_failure: SetupFailed | None = None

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
        proc = self.ctx.Process(target=worker_main, args=(child, self.shard, self.suite.threads, self.suite.device,
                                                          list(sys.path)),
                                daemon=True)
        proc.start()
        with _live_lock:
            _live.add(proc)
        child.close()
        return proc, parent

    def _recv(self, proc, conn, timeout: float):
        """The next message, or a :class:`Silence`. Looks at the stop event while waiting."""
        deadline = time.monotonic() + timeout
        while True:
            if self.stop.is_set():
                return Silence.STOPPED
            left = deadline - time.monotonic()
            if conn.poll(max(0.0, min(POLL_S, left))):
                try:
                    return conn.recv()
                except (EOFError, OSError):
                    return self._died(proc)
            if not proc.is_alive() and not conn.poll(0):
                return self._died(proc)
            if left <= 0:
                return Silence.TIMEOUT

    def _died(self, proc) -> Silence:
        """A worker that died of SIGINT (or of a KeyboardInterrupt) was hit by a Ctrl-C
        aimed at the whole run: wait for the run's stop event instead of writing a crash row."""
        proc.join(10)
        if proc.exitcode in (1, -signal.SIGINT) and self.stop.wait(INTERRUPT_GRACE_S):
            return Silence.STOPPED
        return Silence.DIED

    @staticmethod
    def _stop(proc) -> None:
        if proc.is_alive():
            proc.kill()
        proc.join(10)
        with _live_lock:
            _live.discard(proc)

    @staticmethod
    def _death(proc) -> str:
        proc.join(10)
        code = proc.exitcode
        if code is not None and code < 0:
            return f"worker killed by signal {-code} ({_signal_name(-code)})"
        return f"worker exited with code {code}"

    def run(self, tasks: list[tuple[str, int]]) -> None:
        i = 0
        while i < len(tasks) and not self.stop.is_set():
            t_start = time.perf_counter()
            proc, conn = self._start()
            try:
                i = self._run_worker(proc, conn, tasks, i, t_start)
            finally:
                self._stop(proc)

    def _setup_failed(self, proc, msg, tasks, i: int) -> int:
        if msg is Silence.TIMEOUT:
            msg = SetupFailed("error", f"setup exceeded {self.suite.setup_timeout_s:g} s")
            status = "timeout"
        elif msg is Silence.DIED:
            msg = SetupFailed("error", f"setup failed: {self._death(proc)}")
            status = msg.status
        else:
            status = msg.status
        # A pair the planner declares inapplicable is not a failure: its rows say `skipped`.
        self.setup_failure = None if msg.kind == "unsupported" else msg
        for qid, seed in tasks[i:]:
            self.emit(self._row(qid, seed, status, msg.reason), None)
        return len(tasks)

    def _run_worker(self, proc, conn, tasks, i: int, t_start: float) -> int:
        """Plan ``tasks[i:]`` with one worker until it is killed; returns the next index."""
        msg = self._recv(proc, conn, self.suite.setup_timeout_s)
        if msg is Silence.STOPPED:
            return i
        if not isinstance(msg, Ready):
            return self._setup_failed(proc, msg, tasks, i)
        if self.on_ready is not None:
            self.on_ready(self.shard, msg)
        setup_s, seen = msg.setup_s, set(msg.trained_on)
        start_s = time.perf_counter() - t_start - setup_s
        pid = proc.pid
        budget = self.shard.config.budget_s
        while i < len(tasks):
            qid, seed = tasks[i]
            if qid in seen:
                i += 1
                self.emit(self._row(qid, seed, "invalid_query", "query was in the planner's training data; "
                                    "a learned planner is never evaluated on its training queries", setup_s, pid), None)
                continue
            conn.send(Task(qid, seed))
            msg = self._recv(proc, conn, hard_timeout(budget))
            if msg is Silence.STOPPED:
                return i
            i += 1
            if msg is Silence.TIMEOUT:
                self.emit(self._row(qid, seed, "timeout", f"killed after the hard timeout of {hard_timeout(budget):g} s "
                                    f"(budget {budget:g} s)", setup_s, pid, time_s=hard_timeout(budget)), None)
                return i
            if msg is Silence.DIED:
                self.emit(self._row(qid, seed, "crash", self._death(proc), setup_s, pid), None)
                return i
            assert isinstance(msg, Solved)
            msg = self._recv(proc, conn, VALIDATION_TIMEOUT_S)
            if msg is Silence.STOPPED:
                return i - 1
            if isinstance(msg, Silence):
                self.emit(self._row(qid, seed, "crash", f"validation did not finish ({msg.value})", setup_s, pid), None)
                return i
            assert isinstance(msg, RowReady)
            self.emit(self._row(qid, seed, setup_s=setup_s, pid=pid, worker_start_s=start_s, **msg.fields),
                      msg.waypoints)
        conn.send(None)
        proc.join(30)
        return i
