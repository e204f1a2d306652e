"""Run a suite's shards on a Ray cluster (``cmpbench run SUITE --executor ray``).

Each shard becomes one Ray task that runs exactly the local runner's :class:`ShardRunner`
inside a Ray worker, so hard timeouts, crash handling, seeds and rows are identical to a local
run; only where the shard runs changes. The driver appends each shard's rows as it finishes.
The cluster is the one at ``RAY_ADDRESS`` (Ray's own convention); without it, Ray starts a
local instance. The cluster's Python environment must have cmpbench installed.
"""
from __future__ import annotations

import os

from cmpbench.types import CmpbenchError


def _run_shard(suite, shard, tasks):
    from cmpbench.runner import ShardRunner

    rows = []
    ShardRunner(suite, shard, lambda row, waypoints: rows.append((row, waypoints))).run(tasks)
    return rows


def run_on_ray(suite, work, emit) -> None:
    try:
        import ray
    except ImportError:
        raise CmpbenchError("--executor ray needs the `ray` package: .venv/bin/pip install ray==2.60.0") from None
    if not ray.is_initialized():
        address = os.environ.get("RAY_ADDRESS")
        ray.init(address=address, include_dashboard=False, log_to_driver=False,
                 **({} if address else {"num_cpus": os.cpu_count()}))
    remote = ray.remote(num_cpus=suite.threads)(_run_shard)
    pending = [remote.remote(suite, shard, tasks) for shard, tasks in work]
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for row, waypoints in ray.get(done[0]):
            emit(row, waypoints)
