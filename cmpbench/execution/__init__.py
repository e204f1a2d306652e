"""The execution layer: one module per concern.

* :mod:`~cmpbench.execution.run` — :func:`run_suite`: resume, manifest, progress, Ctrl-C;
* :mod:`~cmpbench.execution.executors` — where shards run (:class:`LocalExecutor`,
  :class:`RayExecutor`, both :class:`Executor`);
* :mod:`~cmpbench.execution.shard` — one shard's worker, hard timeouts, rows;
* :mod:`~cmpbench.execution.worker` — the worker process itself;
* :mod:`~cmpbench.execution.messages` — the typed messages between the two.

Seeds come from one function, :func:`cmpbench.suite.derive_seed`.
"""
from cmpbench.execution.executors import Executor, LocalExecutor, RayExecutor
from cmpbench.execution.run import RunResult, run_suite
from cmpbench.execution.shard import hard_timeout

__all__ = ["Executor", "LocalExecutor", "RayExecutor", "RunResult", "hard_timeout", "run_suite"]
