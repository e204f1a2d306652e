"""Suite files: which planners run on which scenarios, with which budgets and seeds.

A suite is YAML. Either one implicit group (top-level ``scenarios`` and ``planners``) or a list
of ``groups``, each with its own scenarios and planners::

    name: smoke
    split: test            # query split: one of cmpbench.scenario.SPLITS
    base_seed: 0
    repetitions: 1         # default per planner
    budget_s: 5            # default per-query time budget
    max_iterations: 1000   # optional iteration cap per query (Budget.max_iterations)
    threads: 1             # torch/BLAS threads in each worker
    queries: test-0:10     # optional query selection (see `select_queries`)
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

Everything is checked before anything runs, including every parameter name and value against
the planner's ``__init__`` (its annotations, else the type of its default) and every number
(finite; whole where a count is meant); an error names the field (``groups[0].planners[1].grid``).
The same checks apply to a suite built on the command line (:func:`inline_suite`).
"""
from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import re
from pathlib import Path
from typing import Any

import yaml

from cmpbench.params import parameter_problem
from cmpbench.registry import planners as planner_registry
from cmpbench.registry import scenarios as scenario_registry
from cmpbench.scenario import SPLITS
from cmpbench.types import CmpbenchError

SUITE_DIR = Path(__file__).resolve().parent / "suites"
_TOP_KEYS = {"name", "description", "split", "base_seed", "repetitions", "budget_s", "max_iterations", "threads",
             "device", "max_queries", "queries", "setup_timeout_s", "groups", "scenarios", "planners"}
_GROUP_KEYS = {"name", "scenarios", "planners", "split", "max_queries", "queries"}
_PLANNER_KEYS = {"id", "label", "params", "grid", "repetitions", "budget_s", "max_iterations"}
DEVICES = ("cpu", "cuda", "mps")


@dataclasses.dataclass(frozen=True)
class PlannerConfig:
    label: str                 # unique name of this planner configuration in tables
    planner_id: str
    params: dict[str, Any]
    repetitions: int
    budget_s: float
    target: str                # "module:Class", resolved in the parent so workers need no registry
    max_iterations: int | None = None


@dataclasses.dataclass(frozen=True)
class Shard:
    """One worker's job: a planner configuration on a scenario for one repetition."""
    group: str
    config: PlannerConfig
    scenario_id: str
    scenario_target: str
    split: str
    repetition: int
    base_seed: int
    max_queries: int | None
    queries: str | None = None   # a query selection, see `select_queries`

    @property
    def seed(self) -> int:
        """The seed ``setup`` gets: the same for every planner on this scenario and repetition."""
        return derive_seed(self.base_seed, self.scenario_id, self.repetition)

    def tasks(self, split_ids: list[str]) -> list[tuple[str, int]]:
        """``(query id, seed)`` of every query this shard plans, in order."""
        ids = select_queries(split_ids, self.queries) if self.queries else split_ids
        ids = ids[: self.max_queries] if self.max_queries else ids
        return [(qid, derive_seed(self.base_seed, self.scenario_id, self.repetition, qid)) for qid in ids]


@dataclasses.dataclass(frozen=True)
class Suite:
    name: str
    raw: dict[str, Any]
    shards: tuple[Shard, ...]
    threads: int
    device: str
    setup_timeout_s: float
    base_seed: int


def derive_seed(base_seed: int, scenario_id: str, repetition: int, query_id: str | None = None) -> int:
    """The one place seeds come from: a shard's (no ``query_id``) and each query's. They depend
    only on these parts, never on Python's hash salt, the planner or the order queries ran in,
    so every planner meets the same seeds and a resumed or restarted shard reproduces its rows."""
    parts = (base_seed, scenario_id, repetition) if query_id is None else (base_seed, scenario_id, query_id, repetition)
    digest = hashlib.sha256("/".join(map(str, parts)).encode()).digest()
    return int.from_bytes(digest[:4], "little") & 0x7FFFFFFF


_RANGE = re.compile(r"^(?P<prefix>.*?)(?P<a>\d*):(?P<b>\d*)$")


def select_queries(ids: list[str], selection: str) -> list[str]:
    """The ids named by ``selection``: comma-separated items, each an id (``paper-0``), a range
    of numbered ids (``test-0:20`` is ``test-0`` … ``test-19``) or a slice of the split's order
    (``0:20``, ``:5``). Raises on a name that matches nothing."""
    chosen: list[str] = []
    for item in (s.strip() for s in str(selection).split(",")):
        m = _RANGE.match(item)
        if item in ids:
            picked = [item]
        elif m and not m["prefix"]:
            picked = ids[slice(int(m["a"]) if m["a"] else None, int(m["b"]) if m["b"] else None)]
        elif m and m["a"] and m["b"]:
            wanted = {f"{m['prefix']}{i}" for i in range(int(m["a"]), int(m["b"]))}
            picked = [q for q in ids if q in wanted]
        else:
            picked = []
        if not picked:
            shown = ", ".join(ids[:3]) + (", …" if len(ids) > 3 else "")
            raise CmpbenchError(f"query selection {item!r} matches no query (ids: {shown}); give ids, "
                                "a range like test-0:20 or a slice like 0:20")
        chosen += [q for q in picked if q not in chosen]
    return chosen


class SuiteFieldError(CmpbenchError):
    """A bad value in a suite: ``field`` (``groups[0].planners[1].grid``) and what is wrong with it."""

    def __init__(self, field: str, problem: str) -> None:
        super().__init__(f"suite field {field}: {problem}")
        self.field, self.problem = field, problem


def _fail(where: str, msg: str) -> None:
    raise SuiteFieldError(where, msg)


def _number(value, where: str, kind=float, minimum=0.0, *, inclusive: bool = False):
    """``value`` as ``kind`` if it is a finite number (a whole one for ``int``) above
    ``minimum`` (or equal to it when ``inclusive``); else a one-line error naming ``where``."""
    whole = kind is int
    ok = (not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
          and (value >= minimum if inclusive else value > minimum) and (isinstance(value, int) or not whole))
    if not ok:
        what = "a whole number" if whole else "a finite number"
        bound = f"{'>=' if inclusive else '>'} {minimum:g}"
        _fail(where, f"expected {what} {bound}, got {value!r}")
    return kind(value)


def _planner_class(planner_id: str) -> type:
    try:
        return planner_registry.resolve(planner_id)
    except ImportError as err:
        raise CmpbenchError(f"planner {planner_id!r} cannot be imported ({type(err).__name__}: {err}); "
                            "install what it needs or drop it from the suite") from None


def _planner_configs(entries, where: str, defaults: dict, overrides: dict) -> list[PlannerConfig]:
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
            target = planner_registry.target(entry["id"])
        except CmpbenchError as err:
            _fail(f"{w}.id", str(err))
        params, grid = entry.get("params") or {}, entry.get("grid") or {}
        if not isinstance(params, dict):
            _fail(f"{w}.params", "expected a mapping of keyword arguments")
        if not isinstance(grid, dict) or not all(isinstance(v, list) and v for v in grid.values()):
            _fail(f"{w}.grid", "expected a mapping from parameter name to a non-empty list of values")
        problem = parameter_problem(entry["id"], _planner_class(entry["id"]), params, grid)
        if problem:
            _fail(f"{w}.{problem[0]}", problem[1])
        value = {k: overrides.get(k, entry.get(k, defaults[k])) for k in ("repetitions", "budget_s", "max_iterations")}
        reps = _number(value["repetitions"], f"{w}.repetitions", int)
        budget = _number(value["budget_s"], f"{w}.budget_s")
        max_it = None if value["max_iterations"] is None else _number(value["max_iterations"], f"{w}.max_iterations", int)
        for combo in itertools.product(*grid.values()):
            p = {**params, **dict(zip(grid, combo))}
            # An explicit label names the fixed params; the grid's values are always spelled out.
            shown = dict(zip(grid, combo)) if entry.get("label") else p
            label = entry.get("label") or entry["id"]
            if shown:
                label += "[" + ",".join(f"{k}={shown[k]}" for k in sorted(shown)) + "]"
            configs.append(PlannerConfig(label, entry["id"], p, reps, budget, target, max_it))
    return configs


def suite_path(name_or_path: str | Path) -> Path:
    """A suite file by path, or by the name of a suite that ships with cmpbench (``paper``)."""
    path = Path(name_or_path)
    if path.exists() or path.suffix:
        return path
    shipped = SUITE_DIR / f"{path}.yaml"
    if shipped.exists():
        return shipped
    names = ", ".join(sorted(p.stem for p in SUITE_DIR.glob("*.yaml")))
    raise CmpbenchError(f"no suite file {path} and no shipped suite of that name (shipped: {names})")


def load_suite(path: str | Path, **overrides) -> Suite:
    path = suite_path(path)
    if not path.exists():
        raise CmpbenchError(f"suite file {path} does not exist (suites ship in cmpbench/suites/)")
    if path.is_dir():
        raise CmpbenchError(f"suite file {path} is a directory; give a suite .yaml file (e.g. {path}/suite.yaml) "
                            "or a shipped suite name")
    try:
        raw = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError) as err:
        why = err.strerror if isinstance(err, OSError) and err.strerror else "it is not UTF-8 text"
        raise CmpbenchError(f"suite file {path} is not a text file cmpbench can read ({why}); give a YAML suite "
                            "file") from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        what = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise CmpbenchError(f"suite file {path} is not valid YAML{where}: {what}") from None
    return parse_suite(raw, name=path.stem, **overrides)


def parse_suite(raw: Any, name: str = "suite", *, budget_s: float | None = None, repetitions: int | None = None,
                queries: str | None = None, max_iterations: int | None = None) -> Suite:
    """A checked :class:`Suite`; the keyword arguments override the file's values everywhere
    (``cmpbench run SUITE --budget 10 --repetitions 3 --queries test-0:20``)."""
    if not isinstance(raw, dict):
        _fail("<top>", "expected a mapping at the top level")
    unknown = set(raw) - _TOP_KEYS
    if unknown:
        _fail(sorted(unknown)[0], f"unknown key; allowed: {', '.join(sorted(_TOP_KEYS))}")
    overrides = {k: v for k, v in (("budget_s", budget_s), ("repetitions", repetitions),
                                   ("max_iterations", max_iterations)) if v is not None}
    for key, where in (("budget_s", "--budget"), ("repetitions", "--repetitions"),
                       ("max_iterations", "--max-iterations")):
        if key in overrides:
            kind = int if key != "budget_s" else float
            try:
                _number(overrides[key], where, kind)
            except CmpbenchError:
                what = "a whole number" if kind is int else "a finite number"
                raise CmpbenchError(f"{where} must be {what} > 0, got {overrides[key]!r}") from None
    defaults = {"repetitions": raw.get("repetitions", 1), "budget_s": raw.get("budget_s", 10.0),
                "max_iterations": raw.get("max_iterations")}
    _number(defaults["repetitions"], "repetitions", int)
    _number(defaults["budget_s"], "budget_s")
    if defaults["max_iterations"] is not None:
        _number(defaults["max_iterations"], "max_iterations", int)
    if raw.get("max_queries") is not None:
        _number(raw["max_queries"], "max_queries", int)
    base_seed = _number(raw.get("base_seed", 0), "base_seed", int, 0, inclusive=True)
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
        selection = queries if queries is not None else group.get("queries", raw.get("queries"))
        if selection is not None and (not isinstance(selection, (str, list)) or not selection):
            _fail(f"{pre}queries", "expected query ids, ranges or slices, e.g. `test-0:20` or [paper-0, test-3]")
        if isinstance(selection, list):
            selection = ",".join(map(str, selection))
        scen = group.get("scenarios")
        if not isinstance(scen, list) or not scen or not all(isinstance(s, str) for s in scen):
            _fail(f"{pre}scenarios", "expected a non-empty list of scenario ids")
        targets = {}
        for si, sid in enumerate(scen):
            try:
                targets[sid] = scenario_registry.target(sid)
            except CmpbenchError as err:
                _fail(f"{pre}scenarios[{si}]", str(err))
        for cfg in _planner_configs(group.get("planners"), f"{pre}planners", defaults, overrides):
            for sid in scen:
                # Rows are keyed by (config, scenario, split, …): one config may run on several splits.
                if (cfg.label, sid, split) in labels:
                    _fail(f"{pre}planners", f"planner config {cfg.label!r} appears twice on {sid} ({split} split); "
                          "give it a `label`")
                labels.add((cfg.label, sid, split))
                for rep in range(cfg.repetitions):
                    shards.append(Shard(group.get("name", f"group{gi}"), cfg, sid, targets[sid], split, rep,
                                        base_seed, max_q, selection))
    threads = _number(raw.get("threads", 1), "threads", int)
    setup_timeout = _number(raw.get("setup_timeout_s", 1800), "setup_timeout_s")
    device = str(raw.get("device", "cpu"))
    check_device(device, "suite field device")
    return Suite(raw.get("name", name), json.loads(json.dumps(raw)), tuple(shards), threads, device,
                 setup_timeout, base_seed)


def check_device(device: str, where: str = "--device") -> None:
    """Refuse a device torch cannot name before any worker starts (``cuda:1`` is fine)."""
    if device.split(":")[0] not in DEVICES:
        raise CmpbenchError(f"{where}: unknown device {device!r}; use one of {', '.join(DEVICES)} (e.g. cuda:0)")


def parse_planner_spec(spec: str) -> dict:
    """A planner entry from a command-line spec in benchopt's style: ``id``,
    ``id[param=value,...]``, a grid as ``id[step=[0.02,0.05]]``; values are read as YAML
    scalars (numbers, booleans, strings)."""
    m = re.fullmatch(r"\s*([^\[\]\s]+)\s*(?:\[(.*)\])?\s*", spec)
    if not m:
        raise CmpbenchError(f"planner spec {spec!r} is not `id` or `id[param=value,...]`")
    entry: dict[str, Any] = {"id": m[1]}
    body, depth, item, items = m[2] or "", 0, "", []
    for ch in body:
        depth += {"[": 1, "]": -1}.get(ch, 0)
        if ch == "," and depth == 0:
            items.append(item)
            item = ""
        else:
            item += ch
    items += [item] if item.strip() else []
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key.strip():
            raise CmpbenchError(f"planner spec {spec!r}: {item!r} is not `param=value`")
        try:
            parsed = yaml.safe_load(value.strip())
        except yaml.YAMLError:
            raise CmpbenchError(f"planner spec {spec!r}: cannot read the value of {key.strip()!r}") from None
        entry.setdefault("grid" if isinstance(parsed, list) else "params", {})[key.strip()] = parsed
    return entry


def inline_suite(scenarios: list[str], planner_specs: list[str], *, split: str = "test", device: str = "cpu",
                 threads: int = 1, **overrides) -> Suite:
    """A suite from the command line: ``cmpbench run --scenario S --planner 'id[p=v]' ...``. Its
    errors name the command-line flag and value they come from, not a field of a suite file."""
    if not scenarios or not planner_specs:
        raise CmpbenchError("a run without a suite file needs --scenario ID and --planner SPEC (each repeatable)")
    raw = {"name": "+".join(scenarios), "split": split, "device": device, "threads": threads,
           "scenarios": list(scenarios), "planners": [parse_planner_spec(s) for s in planner_specs]}
    try:
        return parse_suite(raw, **overrides)
    except SuiteFieldError as err:
        raise CmpbenchError(f"{_flag(err.field, scenarios, planner_specs)}: {err.problem}") from None


def _flag(field: str, scenarios: list[str], planner_specs: list[str]) -> str:
    """The command-line flag (and value) behind a field of an :func:`inline_suite`."""
    m = re.match(r"(scenarios|planners)(?:\[(\d+)\])?", field)
    if m and m[2] is not None:
        return f"--scenario {scenarios[int(m[2])]!r}" if m[1] == "scenarios" else f"--planner {planner_specs[int(m[2])]!r}"
    return {"scenarios": "--scenario", "planners": "--planner", "split": "--split"}.get(field.split(".")[0], f"--{field}")


def _keep(shards: tuple, wanted: list[str] | None, key, message) -> tuple:
    """The shards whose ``key`` is in ``wanted`` (all when nothing is wanted); a wanted value the
    shards do not have is an error naming it and the values they do have."""
    if not wanted:
        return shards
    known = sorted({key(s) for s in shards})
    unknown = [w for w in wanted if w not in known]
    if unknown:
        raise CmpbenchError(message(unknown[0], ", ".join(known)))
    return tuple(s for s in shards if key(s) in wanted)


def select(suite: Suite, groups: list[str] | None = None, max_queries: int | None = None,
           planners: list[str] | None = None, scenarios: list[str] | None = None) -> Suite:
    """A subset of a suite: only the named groups, planner ids and scenario ids, and at most
    ``max_queries`` queries per shard. Rows keep their keys, so a subset run can later be
    resumed into the full suite."""
    shards = _keep(suite.shards, scenarios, lambda s: s.scenario_id,
                   lambda bad, known: f"scenario {bad!r} in --scenario is not in the suite; it has: {known}")
    shards = _keep(shards, planners, lambda s: s.config.planner_id,
                   lambda bad, known: f"planner {bad!r} in --planner is not in the suite; it has: {known}")
    shards = _keep(shards, groups, lambda s: s.group,
                   lambda bad, known: f"unknown group {bad!r} in --group; the suite has: {known}")
    if max_queries is not None:
        if max_queries < 1:
            raise CmpbenchError("--max-queries must be at least 1")
        shards = tuple(dataclasses.replace(s, max_queries=min(max_queries, s.max_queries or max_queries)) for s in shards)
    return dataclasses.replace(suite, shards=shards)
