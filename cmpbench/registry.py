"""Registries of scenarios and planners under versioned string ids (Gymnasium style).

Entries are ``"module:attribute"`` strings, imported only when used, so ``cmpbench list`` does
not import torch models, OMPL and pybullet at once. A family of scenarios registers each variant
as its class with keyword arguments, ``"module:Class(links=5, n_walls=2)"`` (Gymnasium's
``register(id, entry_point, kwargs)``; :func:`import_target`). Third-party packages add entries through
the entry-point groups ``cmpbench.planners`` and ``cmpbench.scenarios``::

    [project.entry-points."cmpbench.planners"]
    my-planner = "my_package.my_planner:MyPlanner"
"""
from __future__ import annotations

import ast
import difflib
import importlib
from importlib.metadata import entry_points
from typing import Any

from cmpbench.types import CmpbenchError


def _family(target: str, **dials: Any) -> str:
    """The target of a built-in scenario family's variant: ``cmpbench.scenarios.<target>(dials)``."""
    return variant_target(f"cmpbench.scenarios.{target}", dials)


def variant_target(target: str, dials: dict) -> str:
    """``module:Class`` with ``dials`` as the call-like suffix :func:`import_target` reads."""
    return f"{target}({', '.join(f'{k}={v!r}' for k, v in dials.items())})" if dials else target


_BUILTIN_SCENARIOS = {
    "sphere-v1": "cmpbench.scenarios.sphere:SphereScenario",
    "bunny-v1": "cmpbench.scenarios.bunny:BunnyScenario",
    "geometric-v1": "cmpbench.scenarios.geometric:GeometricScenario",
    "geometric-obstacles-v1": "cmpbench.scenarios.geometric:GeometricObstaclesScenario",
    "cup-v1": "cmpbench.scenarios.ur5e:CupScenario",
    "door-v1": "cmpbench.scenarios.ur5e:DoorScenario",
    "dual-ur5e-box-v1": "cmpbench.scenarios.dual_ur5e:DualBoxScenario",
    "panda-tray-v1": "cmpbench.scenarios.panda:TrayScenario",
    # A family's variants: its class with the dials as keyword arguments, one line each.
    "chain-l4-w2-e1-v1": _family("implicit_chain:ChainScenario", links=4, n_walls=2, extra=1, version=1),
    "chain-l5-w2-e1-v1": _family("implicit_chain:ChainScenario", links=5, n_walls=2, extra=1, version=1),
    "chain-l5-w2-e2-v1": _family("implicit_chain:ChainScenario", links=5, n_walls=2, extra=2, version=1),
    "chain-l5-w2-e3-v1": _family("implicit_chain:ChainScenario", links=5, n_walls=2, extra=3, version=1),
    "chain-l5-w2-e4-v1": _family("implicit_chain:ChainScenario", links=5, n_walls=2, extra=4, version=1),
    "chain-l6-w2-e1-v1": _family("implicit_chain:ChainScenario", links=6, n_walls=2, extra=1, version=1),
    "chain-l8-w2-e1-v1": _family("implicit_chain:ChainScenario", links=8, n_walls=2, extra=1, version=1),
    "chain-l12-w2-e1-v1": _family("implicit_chain:ChainScenario", links=12, n_walls=2, extra=1, version=1),
    "chain-l16-w2-e1-v1": _family("implicit_chain:ChainScenario", links=16, n_walls=2, extra=1, version=1),
    "chain-l20-w2-e1-v1": _family("implicit_chain:ChainScenario", links=20, n_walls=2, extra=1, version=1),
    "chain-l5-w2-e1-v2": _family("implicit_chain:ChainScenario", links=5, n_walls=2, extra=1, version=2),
    "chain-l5-w2-e2-v2": _family("implicit_chain:ChainScenario", links=5, n_walls=2, extra=2, version=2),
    "chain-l5-w2-e4-v2": _family("implicit_chain:ChainScenario", links=5, n_walls=2, extra=4, version=2),
    "chain-l4-w2-e1-v2": _family("implicit_chain:ChainScenario", links=4, n_walls=2, extra=1, version=2),
    "chain-l6-w2-e1-v2": _family("implicit_chain:ChainScenario", links=6, n_walls=2, extra=1, version=2),
    "chain-l5-w2-e3-v2": _family("implicit_chain:ChainScenario", links=5, n_walls=2, extra=3, version=2),
    "chain-l24-w0-e1-v2": _family("implicit_chain:ChainScenario", links=24, n_walls=0, extra=1, version=2),
    "chain-l4-w0-e1-v2": _family("implicit_chain:ChainScenario", links=4, n_walls=0, extra=1, version=2),
    "chain-l5-w0-e1-v2": _family("implicit_chain:ChainScenario", links=5, n_walls=0, extra=1, version=2),
    "chain-l6-w0-e1-v2": _family("implicit_chain:ChainScenario", links=6, n_walls=0, extra=1, version=2),
    "chain-l8-w0-e1-v2": _family("implicit_chain:ChainScenario", links=8, n_walls=0, extra=1, version=2),
    "chain-l12-w0-e1-v2": _family("implicit_chain:ChainScenario", links=12, n_walls=0, extra=1, version=2),
    "chain-l16-w0-e1-v2": _family("implicit_chain:ChainScenario", links=16, n_walls=0, extra=1, version=2),
    "chain-l20-w0-e1-v2": _family("implicit_chain:ChainScenario", links=20, n_walls=0, extra=1, version=2),
    "chain-l7-w2-e1-v2": _family("implicit_chain:ChainScenario", links=7, n_walls=2, extra=1, version=2),
    "chain-l8-w2-e1-v2": _family("implicit_chain:ChainScenario", links=8, n_walls=2, extra=1, version=2),
    "parallel-l3-c4-v1": _family("implicit_parallel:ParallelScenario", links=3, n_chains=4, version=1),
    "parallel-l3-c4-v2": _family("implicit_parallel:ParallelScenario", links=3, n_chains=4, version=2),
    "torus-maze-n4-v1": _family("torus_maze:TorusMazeScenario", n_cells=4, query_seed=20261219, version=1),
    "torus-maze-n8-v1": _family("torus_maze:TorusMazeScenario", n_cells=8, query_seed=20261217, version=1),
    "torus-maze-n16-v1": _family("torus_maze:TorusMazeScenario", n_cells=16, query_seed=20261218, version=1),
}
_BUILTIN_PLANNERS = {
    "great-circle": "cmpbench.planners.great_circle:GreatCirclePlanner",
    "straight-projection": "cmpbench.planners.straight_projection:StraightProjectionPlanner",
    "euclid-tangent": "cmpbench.planners.euclid_tangent:EuclidTangentPlanner",
    "ompl-rrtconnect": "cmpbench.planners.ompl_constrained:OMPLRRTConnect",
    "ompl-prm": "cmpbench.planners.ompl_constrained:OMPLPRM",
    "heat-method": "cmpbench.planners.heat_method:HeatMethodPlanner",
    "cntfields": "cmpbench.planners.cntfields:CNTFieldsPlanner",
    "cntfields-proj": "cmpbench.planners.cntfields:CNTFieldsProjPlanner",
    "pntfields": "cmpbench.planners.cntfields:PNTFieldsPlanner",
    "cntfields-oracle": "cmpbench.planners.cntfields.oracle:OracleFieldPlanner",
    "compnetx": "cmpbench.planners.compnetx:CoMPNetXPlanner",
    "cbirrt": "cmpbench.planners.cbirrt:CBiRRTPlanner",
}


class _Registry:
    def __init__(self, kind: str, group: str, builtins: dict[str, str]) -> None:
        self.kind, self.group = kind, group
        self._targets = dict(builtins)
        self._loaded_entry_points = False

    def _entries(self) -> dict[str, str]:
        if not self._loaded_entry_points:
            for ep in entry_points(group=self.group):
                self._targets.setdefault(ep.name, ep.value)
            self._loaded_entry_points = True
        return self._targets

    def register(self, id: str, target: str | type, **kwargs: Any) -> None:
        """Register ``id`` → a class or ``"module:attribute"``; an id may be registered once. With
        ``kwargs`` (as Gymnasium's ``register(id, entry_point, kwargs)``) the id is the variant of
        that family class with those class attributes (:func:`import_target`), e.g.
        ``scenarios.register("chain-l7-w1-e1-v2", ChainScenario, links=7, n_walls=1, extra=1, version=2)``."""
        if id in self._entries():
            raise CmpbenchError(f"{self.kind} id {id!r} is already registered to {self._targets[id]}")
        name = target if isinstance(target, str) else f"{target.__module__}:{target.__qualname__}"
        self._targets[id] = variant_target(name, kwargs)

    def ids(self) -> list[str]:
        return sorted(self._entries())

    def target(self, id: str) -> str:
        entries = self._entries()
        if id not in entries:
            close = difflib.get_close_matches(id, entries, n=3, cutoff=0.5)
            hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
            raise CmpbenchError(f"unknown {self.kind} id {id!r}{hint} (`cmpbench list` shows them all)")
        return entries[id]

    def resolve(self, id: str) -> type:
        return import_target(self.target(id))


def import_target(target: str) -> Any:
    """The object ``"module:attribute"`` names; ``"module:Class(key=value, …)"`` names the variant
    of ``Class`` with those class attributes (literal values), one subclass per distinct set, so
    that a family's variants keep class-level ids and pins as hand-written subclasses would."""
    module, _, attr = target.partition(":")
    attr, call, args = attr.partition("(")
    obj = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    if not call:
        return obj
    try:
        keywords = ast.parse(f"f({args}", mode="eval").body.keywords
        dials = {k.arg: ast.literal_eval(k.value) for k in keywords}
    except (SyntaxError, ValueError) as err:
        raise CmpbenchError(f"target {target!r}: the dials in (…) must be key=literal pairs ({err})") from None
    key = (obj, tuple(sorted(dials.items())))
    if key not in _VARIANTS:
        _VARIANTS[key] = type(obj.__name__, (obj,), {**dials, "__module__": obj.__module__,
                                                     "__qualname__": variant_target(obj.__qualname__, dials)})
    return _VARIANTS[key]


_VARIANTS: dict[tuple, type] = {}


scenarios = _Registry("scenario", "cmpbench.scenarios", _BUILTIN_SCENARIOS)
planners = _Registry("planner", "cmpbench.planners", _BUILTIN_PLANNERS)


def make_scenario(id: str, **kwargs: Any):
    """Instantiate a registered scenario by id, e.g. ``make_scenario("bunny-v1")``."""
    return scenarios.resolve(id)(**kwargs)


def make_planner(id: str, **params: Any):
    """Instantiate a registered planner by id with its parameters, each checked against its
    ``__init__`` (names and types, as a suite's are: :mod:`cmpbench.params`), so a wrong one fails
    here, not mid-plan."""
    from cmpbench.params import parameter_problem

    cls = planners.resolve(id)
    problem = parameter_problem(id, cls, params)
    if problem:
        raise CmpbenchError(f"bad parameters for planner {id!r}: {problem[1]}")
    try:
        return cls(**params)
    except TypeError as err:
        raise CmpbenchError(f"bad parameters for planner {id!r}: {err}") from None
