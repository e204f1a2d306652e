"""The one check of a planner's parameters against its ``__init__``: names, required ones, types.

A suite file, a command-line spec (``--planner 'id[step=0.02]'``) and :func:`cmpbench.make_planner`
all go through :func:`parameter_problem`, so a typo or a string where a number belongs is one
clear line before anything runs, never a crash row for every query later. It reads only the
planner class: the registry and the suite parser both import it, and it imports neither.
"""
from __future__ import annotations

import collections.abc
import inspect
import types
import typing
from typing import Any

_KINDS = {bool: "true or false", int: "a whole number (int)", float: "a number (float)", str: "a string",
          list: "a list", tuple: "a list", dict: "a mapping"}


def _matches(annotation, value) -> bool | None:
    """Whether a YAML value fits ``annotation``; None where the annotation is not one a suite
    value can be checked against (a class of the planner's own, say), which is then accepted."""
    origin = typing.get_origin(annotation)
    if annotation is typing.Any or annotation is inspect.Parameter.empty:
        return None
    if origin in (typing.Union, types.UnionType):
        found = [_matches(a, value) for a in typing.get_args(annotation)]
        return True if True in found else None if None in found else False
    if annotation is None or annotation is type(None):
        return value is None
    if origin is typing.Literal:
        return value in typing.get_args(annotation)
    base = origin or annotation
    if base is bool:
        return isinstance(value, bool)
    if base is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if base is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if base is str:
        return isinstance(value, str)
    if base in (list, tuple, collections.abc.Sequence):
        return isinstance(value, (list, tuple))
    if base in (dict, collections.abc.Mapping):
        return isinstance(value, dict)
    return None


def _expected(annotation) -> str:
    """How an error names what ``annotation`` takes: ``a number (float)``, ``true or false``, …"""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        return " or ".join(_expected(a) for a in typing.get_args(annotation))
    if annotation is None or annotation is type(None):
        return "null"
    if typing.get_origin(annotation) is typing.Literal:
        return "one of " + ", ".join(map(repr, typing.get_args(annotation)))
    return _KINDS.get(typing.get_origin(annotation) or annotation, getattr(annotation, "__name__", str(annotation)))


def _parameter_types(cls) -> dict[str, Any]:
    """The type each keyword of ``cls.__init__`` takes: its annotation (strings resolved, as
    ``from __future__ import annotations`` leaves them), else the type of its default (any
    value where the default is None or there is neither)."""
    try:
        hints = typing.get_type_hints(cls.__init__)
    except Exception:   # an annotation that names something not importable here: fall back to defaults
        hints = {}
    out = {}
    for p in list(inspect.signature(cls.__init__).parameters.values())[1:]:
        if p.name in hints:
            out[p.name] = hints[p.name]
        elif p.default is not p.empty and p.default is not None:
            out[p.name] = type(p.default)
    return out


def _type_problem(planner_id: str, kinds: dict[str, Any], name: str, value) -> str | None:
    if name not in kinds or _matches(kinds[name], value) is not False:
        return None
    expected = _expected(kinds[name])
    hint = ("write a number without quotes" if "number" in expected else "write true or false" if "true" in expected
            else "quote it" if "string" in expected else f"give {expected}")
    return f"planner {planner_id!r} takes {expected} for {name!r}, got {value!r} ({type(value).__name__}); {hint}"


def accepted_params(cls) -> tuple[set[str] | None, set[str]]:
    """(accepted keyword names, or None for any, and the required names) of a planner's ``__init__``."""
    from cmpbench.planner import Planner

    if cls.__init__ is Planner.__init__:
        return set(), set()
    params = list(inspect.signature(cls.__init__).parameters.values())[1:]
    if any(p.kind is p.VAR_KEYWORD for p in params):
        return None, set()
    named = [p for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
    return {p.name for p in named}, {p.name for p in named if p.default is p.empty}


def parameter_problem(planner_id: str, cls, params: dict, grid: dict | None = None) -> tuple[str, str] | None:
    """The first problem of ``params`` (fixed keyword arguments) and ``grid`` (a list of values
    per name) for planner class ``cls``, as ``(field, why)`` with ``field`` relative to the
    planner entry (``params.step``, ``grid.step[1]``, ``params``), or None where there is none."""
    grid = grid or {}
    accepted, required = accepted_params(cls)
    for field, names in (("params", params), ("grid", grid)):
        for name in sorted(set(names) - (set(names) if accepted is None else accepted)):
            return (f"{field}.{name}", f"planner {planner_id!r} has no parameter {name!r}; it accepts: "
                    f"{', '.join(sorted(accepted)) or '(no parameters)'}")
    missing = sorted(required - set(params) - set(grid))
    if missing:
        return "params", f"planner {planner_id!r} needs parameter {missing[0]!r}"
    kinds = _parameter_types(cls)
    given = [(f"params.{k}", k, v) for k, v in params.items()]
    given += [(f"grid.{k}[{i}]", k, v) for k, values in grid.items() for i, v in enumerate(values)]
    for field, name, value in given:
        problem = _type_problem(planner_id, kinds, name, value)
        if problem:
            return field, problem
    return None
