"""C-NTFields (Ni & Qureshi), its P-NTFields ablation and the shared planning loop.

Modules: ``config`` (typed config, per-scenario table), ``model`` (network with exact
forward-mode gradient and Laplacian), ``data`` (samples, pairs, speed labels), ``training``
(loss, schedule, guard, selection, checkpoints), ``loop`` (bidirectional gradient steps),
``planner`` (the registered planners), ``oracle`` (``cntfields-oracle``: the same loop on
graph-geodesic travel times, the ceiling of the planning rule), ``_compiled_field`` (the trained
network's planning-time evaluation as numba kernels, on the CPU). What the committed checkpoints
do, and how their recipe was found: ``RESULTS.md``.
"""
from cmpbench.planners.cntfields.planner import CNTFieldsPlanner, CNTFieldsProjPlanner, PNTFieldsPlanner

__all__ = ["CNTFieldsPlanner", "CNTFieldsProjPlanner", "PNTFieldsPlanner"]
