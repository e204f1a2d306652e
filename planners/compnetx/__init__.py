"""``compnetx``: a CoMPNetX-style learned sampler (Qureshi et al., T-RO 2021).

* :mod:`~cmpbench.planners.compnetx.data` — expert paths from OMPL's projected RRT-Connect (through the
  Planner interface, simplified, kept only if the validator accepts them) on the scenario's
  ``train`` queries plus seeded random on-manifold pairs; parallel, timed.
* :mod:`~cmpbench.planners.compnetx.model` — the sample generator: PReLU MLP with dropout that stays on
  when planning; the environment/constraint encoding is a learned per-scenario vector.
* :mod:`~cmpbench.planners.compnetx.training` — config, training (MSE on the next step, early stopping on
  held-out paths) and the checkpoint format; ``CoMPNetXPlanner.train`` runs data + training.
* :mod:`~cmpbench.planners.compnetx.planner` — the bidirectional constrained tree search.

Where this differs from the paper: one fixed environment per scenario, so no point-cloud
encoder and no text embedding of the task; expert data in minutes on CPU (a few hundred to a
thousand paths, the paper used hours); uniform on-manifold samples mixed in with probability
0.1; MPNet's lazy-states contraction applied to the found path (``shortcut=True``).
"""
from cmpbench.planners.compnetx.planner import CoMPNetXPlanner

__all__ = ["CoMPNetXPlanner"]
