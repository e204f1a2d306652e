"""CoMPNetX-style learned sampler (SPEC §5.5): expert data, sample generator, training, planner."""
from planners.compnetx.planner import CoMPNetXPlanner

__all__ = ["CoMPNetXPlanner"]
