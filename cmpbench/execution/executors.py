"""Where shards run: an :class:`Executor` takes the shards still to do and emits their rows.

Both executors run exactly the same :class:`~cmpbench.execution.shard.ShardRunner`, so hard
timeouts, crash handling, seeds and rows are identical; only the place changes. Each must
return soon after ``stop`` is set (Ctrl-C): queued shards are dropped and running ones killed.
"""
from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, Protocol

from cmpbench.execution.messages import Ready, SetupFailed
from cmpbench.execution.shard import Emit, ShardRunner, ShardWork
from cmpbench.suite import Shard, Suite
from cmpbench.types import CmpbenchError


class Executor(Protocol):
    def run(self, suite: Suite, work: list[ShardWork], emit: Emit, stop: threading.Event,
            on_ready: Callable[[Shard, Ready], None] | None = None) -> list[tuple[Shard, SetupFailed]]:
        """Run every shard of ``work``, calling ``emit(row, waypoints)`` for each row and
        ``on_ready`` when a shard's setup finished; returns the shards that failed to set up."""


class LocalExecutor:
    """Worker processes on this machine, ``jobs`` shards at a time (1 keeps timings clean)."""

    def __init__(self, jobs: int = 1) -> None:
        if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
            raise CmpbenchError(f"--jobs must be a whole number ≥ 1, got {jobs!r}")
        self.jobs = jobs

    def run(self, suite, work, emit, stop, on_ready=None):
        runners = [ShardRunner(suite, w.shard, emit, stop, on_ready) for w in work]

        def one(runner: ShardRunner, tasks) -> None:
            if not stop.is_set():   # a queued shard started after Ctrl-C does nothing
                runner.run(tasks)

        with ThreadPoolExecutor(max_workers=self.jobs) as pool:
            futures = [pool.submit(one, r, w.tasks) for r, w in zip(runners, work)]
            try:
                for fut in futures:
                    fut.result()
            except BaseException:
                stop.set()          # one shard's bug stops the others quickly, then it is raised
                raise
        return [(r.shard, r.setup_failure) for r in runners if r.setup_failure is not None]


def _ray_shard(suite, shard, tasks):
    rows, ready = [], []
    runner = ShardRunner(suite, shard, lambda row, waypoints: rows.append((row, waypoints)),
                         on_ready=lambda _, msg: ready.append(msg))
    runner.run(tasks)
    return rows, ready, runner.setup_failure


class RayExecutor:
    """Each shard is one Ray task on the cluster at ``RAY_ADDRESS`` (Ray's own convention; a
    local instance without it). The driver appends each shard's rows when it finishes. The
    cluster's Python environment must have cmpbench installed."""

    def run(self, suite, work, emit, stop, on_ready=None):
        try:
            import ray
        except ImportError:
            raise CmpbenchError("--executor ray needs the `ray` package: .venv/bin/pip install ray==2.60.0") from None
        if not ray.is_initialized():
            address = os.environ.get("RAY_ADDRESS")
            ray.init(address=address, include_dashboard=False, log_to_driver=False,
                     **({} if address else {"num_cpus": os.cpu_count()}))
        remote = ray.remote(num_cpus=suite.threads)(_ray_shard)
        pending = {remote.remote(suite, w.shard, w.tasks): w for w in work}
        failures = []
        while pending:
            if stop.is_set():
                for ref in pending:
                    ray.cancel(ref, force=True)
                break
            done, _ = ray.wait(list(pending), num_returns=1, timeout=0.2)
            for ref in done:
                w = pending.pop(ref)
                rows, ready, failure = ray.get(ref)
                for msg in ready if on_ready is not None else ():
                    on_ready(w.shard, msg)
                for row, waypoints in rows:
                    emit(row, waypoints)
                if failure is not None:
                    failures.append((w.shard, failure))
        return failures
