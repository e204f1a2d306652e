"""Suite files: which planners run on which scenarios, with which budgets and seeds.

A suite is YAML. Either one implicit group (top-level ``scenarios`` and ``planners``) or a list
of ``groups``, each with its own scenarios and planners::

    name: smoke
    split: test            # query split: test | train | warmup
    base_seed: 0
    repetitions: 1         # default per planner
    budget_s: 5            # default per-query time budget
    threads: 1             # torch/BLAS threads in each worker
    groups:
      - name: sphere
        scenarios: [sphere-v1]
        planners:
          - id: great-circle
          - id: straight-projection
            params: {step: 0.02}              # fixed keyword arguments
            grid: {step: [0.02, 0.05]}        # one config per combination
            repetitions: 3
            budget_s: 10

Everything is checked before anything runs; an error names the field (``groups[0].planners[1].grid``).
"""
from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
from pathlib import Path
from typing import Any

import yaml

from cmpbench.registry import planners as planner_registry
from cmpbench.registry import scenarios as scenario_registry
from cmpbench.scenario import SPLITS
from cmpbench.types import CmpbenchError

_TOP_KEYS = {"name", "description", "split", "base_seed", "repetitions", "budget_s", "threads", "device",
             "max_queries", "setup_timeout_s", "groups", "scenarios", "planners"}
_GROUP_KEYS = {"name", "scenarios", "planners", "split", "max_queries"}
_PLANNER_KEYS = {"id", "label", "params", "grid", "repetitions", "budget_s"}


@dataclasses.dataclass(frozen=True)
class PlannerConfig:
    label: str                 # unique name of this planner configuration in tables
    planner_id: str
    params: dict[str, Any]
    repetitions: int
    budget_s: float
    target: str                # "module:Class", resolved in the parent so workers need no registry


@dataclasses.dataclass(frozen=True)
class Shard:
    """One worker's job: a planner configuration on a scenario for one repetition."""
    group: str
    config: PlannerConfig
    scenario_id: str
    scenario_target: str
    split: str
    repetition: int
    seed: int
    max_queries: int | None


@dataclasses.dataclass(frozen=True)
class Suite:
    name: str
    raw: dict[str, Any]
    shards: tuple[Shard, ...]
    threads: int
    device: str
    setup_timeout_s: float
    base_seed: int


def stable_seed(*parts: Any) -> int:
    """A seed that depends only on its parts (not on Python's hash salt or run order)."""
    digest = hashlib.sha256("/".join(map(str, parts)).encode()).digest()
    return int.from_bytes(digest[:4], "little") & 0x7FFFFFFF


def _fail(where: str, msg: str) -> None:
    raise CmpbenchError(f"suite field {where}: {msg}")


def _number(value, where: str, kind=float, minimum=0.0):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value <= minimum:
        _fail(where, f"expected a number > {minimum}, got {value!r}")
    return kind(value)


def _planner_configs(entries, where: str, defaults: dict) -> list[PlannerConfig]:
    if not isinstance(entries, list) or not entries:
        _fail(where, "expected a non-empty list of planners ({id: ..., params: ..., grid: ...})")
    configs = []
    for i, entry in enumerate(entries):
        w = f"{where}[{i}]"
        entry = {"id": entry} if isinstance(entry, str) else entry
        if not isinstance(entry, dict) or "id" not in entry:
            _fail(w, "expected a planner id or a mapping with an `id`")
        unknown = set(entry) - _PLANNER_KEYS
        if unknown:
            _fail(f"{w}.{sorted(unknown)[0]}", f"unknown key; allowed: {', '.join(sorted(_PLANNER_KEYS))}")
        try:
            planner_registry.target(entry["id"])
        except CmpbenchError as err:
            _fail(f"{w}.id", str(err))
        params, grid = entry.get("params") or {}, entry.get("grid") or {}
        if not isinstance(params, dict):
            _fail(f"{w}.params", "expected a mapping of keyword arguments")
        if not isinstance(grid, dict) or not all(isinstance(v, list) and v for v in grid.values()):
            _fail(f"{w}.grid", "expected a mapping from parameter name to a non-empty list of values")
        reps = _number(entry.get("repetitions", defaults["repetitions"]), f"{w}.repetitions", int)
        budget = _number(entry.get("budget_s", defaults["budget_s"]), f"{w}.budget_s")
        for combo in itertools.product(*grid.values()):
            p = {**params, **dict(zip(grid, combo))}
            # An explicit label names the fixed params; the grid's values are always spelled out.
            shown = dict(zip(grid, combo)) if entry.get("label") else p
            label = entry.get("label") or entry["id"]
            if shown:
                label += "[" + ",".join(f"{k}={shown[k]}" for k in sorted(shown)) + "]"
            configs.append(PlannerConfig(label, entry["id"], p, reps, budget, planner_registry.target(entry["id"])))
    return configs


def load_suite(path: str | Path) -> Suite:
    path = Path(path)
    if not path.exists():
        raise CmpbenchError(f"suite file {path} does not exist (suites ship in cmpbench/suites/)")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise CmpbenchError(f"suite file {path} is not valid YAML: {str(err).splitlines()[0]}") from None
    return parse_suite(raw, name=path.stem)


def parse_suite(raw: Any, name: str = "suite") -> Suite:
    if not isinstance(raw, dict):
        _fail("<top>", "expected a mapping at the top level")
    unknown = set(raw) - _TOP_KEYS
    if unknown:
        _fail(sorted(unknown)[0], f"unknown key; allowed: {', '.join(sorted(_TOP_KEYS))}")
    defaults = {"repetitions": raw.get("repetitions", 1), "budget_s": raw.get("budget_s", 10.0)}
    base_seed = raw.get("base_seed", 0)
    if not isinstance(base_seed, int) or isinstance(base_seed, bool):
        _fail("base_seed", f"expected an integer, got {base_seed!r}")
    if "groups" in raw:
        if "scenarios" in raw or "planners" in raw:
            _fail("groups", "give either `groups` or top-level `scenarios`/`planners`, not both")
        groups = raw["groups"]
        if not isinstance(groups, list) or not groups:
            _fail("groups", "expected a non-empty list")
    else:
        groups = [{"name": raw.get("name", name), "scenarios": raw.get("scenarios"), "planners": raw.get("planners")}]
    shards, labels = [], set()
    for gi, group in enumerate(groups):
        gw = f"groups[{gi}]" if "groups" in raw else ""
        pre = f"{gw}." if gw else ""
        if not isinstance(group, dict):
            _fail(gw, "expected a mapping with scenarios and planners")
        unknown = set(group) - _GROUP_KEYS
        if unknown:
            _fail(f"{pre}{sorted(unknown)[0]}", f"unknown key; allowed: {', '.join(sorted(_GROUP_KEYS))}")
        split = group.get("split", raw.get("split", "test"))
        if split not in SPLITS:
            _fail(f"{pre}split", f"unknown split {split!r}; use one of {', '.join(SPLITS)}")
        max_q = group.get("max_queries", raw.get("max_queries"))
        if max_q is not None:
            max_q = _number(max_q, f"{pre}max_queries", int)
        scen = group.get("scenarios")
        if not isinstance(scen, list) or not scen or not all(isinstance(s, str) for s in scen):
            _fail(f"{pre}scenarios", "expected a non-empty list of scenario ids")
        targets = {}
        for si, sid in enumerate(scen):
            try:
                targets[sid] = scenario_registry.target(sid)
            except CmpbenchError as err:
                _fail(f"{pre}scenarios[{si}]", str(err))
        for cfg in _planner_configs(group.get("planners"), f"{pre}planners", defaults):
            for sid in scen:
                if (cfg.label, sid) in labels:
                    _fail(f"{pre}planners", f"planner config {cfg.label!r} appears twice on {sid}; give it a `label`")
                labels.add((cfg.label, sid))
                for rep in range(cfg.repetitions):
                    shards.append(Shard(group.get("name", f"group{gi}"), cfg, sid, targets[sid], split, rep,
                                        stable_seed(base_seed, sid, rep), max_q))
    threads = _number(raw.get("threads", 1), "threads", int)
    setup_timeout = _number(raw.get("setup_timeout_s", 1800), "setup_timeout_s")
    return Suite(raw.get("name", name), json.loads(json.dumps(raw)), tuple(shards), threads,
                 str(raw.get("device", "cpu")), setup_timeout, base_seed)


def select(suite: Suite, groups: list[str] | None = None, max_queries: int | None = None,
           planners: list[str] | None = None) -> Suite:
    """A subset of a suite: only the named groups and planner ids, and at most ``max_queries``
    queries per shard. Rows keep their keys, so a subset run can later be resumed into the full suite."""
    shards = suite.shards
    if planners:
        known = sorted({s.config.planner_id for s in shards})
        unknown = [p for p in planners if p not in known]
        if unknown:
            raise CmpbenchError(f"planner {unknown[0]!r} in --planner is not in the suite; it has: {', '.join(known)}")
        shards = tuple(s for s in shards if s.config.planner_id in planners)
    if groups:
        known = sorted({s.group for s in shards})
        unknown = [g for g in groups if g not in known]
        if unknown:
            raise CmpbenchError(f"unknown group {unknown[0]!r} in --group; the suite has: {', '.join(known)}")
        shards = tuple(s for s in shards if s.group in groups)
    if max_queries is not None:
        if max_queries < 1:
            raise CmpbenchError("--max-queries must be at least 1")
        shards = tuple(dataclasses.replace(s, max_queries=min(max_queries, s.max_queries or max_queries)) for s in shards)
    return dataclasses.replace(suite, shards=shards)
