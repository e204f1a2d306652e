"""Command line: ``cmpbench list | run | check | report | validate | train | queries | export | compare``.

User errors (bad suite file, unknown id, parameter or parameter type, existing results, an output
path that is a file or cannot be created, resuming into another suite's rows, no rows to read)
print one line and exit with code 2, before anything is written. A run in which a shard failed to set
up exits with 1 after writing its rows (a planner that does not apply to a scenario is not a failure:
its rows say ``skipped``); a check with a failing check exits with 1; an interrupted run (Ctrl-C)
exits with 130.
"""
from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import sys
from pathlib import Path

from cmpbench.types import CmpbenchError


def _list(args) -> None:
    from cmpbench.registry import import_target, planners, scenarios

    for title, reg in (("scenarios", scenarios), ("planners", planners)):
        lines = []
        for id in reg.ids():
            target = reg.target(id)
            try:
                with _native_output_silenced():   # pybullet's build banner, printed by C code on import
                    obj = import_target(target)
                doc = (obj.__doc__ or sys.modules[obj.__module__].__doc__ or "").strip()
                lines.append((id, ",".join(sorted(obj.capabilities)), doc.splitlines()[0] if doc else ""))
            except Exception as err:  # a broken entry is listed, not fatal
                lines.append((id, "", f"(cannot import {target}: {type(err).__name__}: {err})"))
        width = max(len(caps) for _, caps, _ in lines)
        print(f"{title}:")
        for id, caps, doc in lines:
            print(f"  {id:<24} {caps:<{width}} {doc[:70]}")


@contextlib.contextmanager
def _native_output_silenced():
    """File descriptors 1 and 2 to /dev/null meanwhile: what native code prints on import
    (not Python's own output, which is flushed first)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


def _suite_for(args):
    """The suite a ``run`` names: a file or shipped suite name, or one built from --scenario and
    --planner specs; the command-line overrides applied either way."""
    from cmpbench.suite import check_device, inline_suite, load_suite, select

    overrides = {"budget_s": args.budget, "repetitions": args.repetitions, "queries": args.queries,
                 "max_iterations": args.max_iterations}
    if args.device:
        check_device(args.device)
    if args.suite is None:
        if args.group:
            raise CmpbenchError("--group selects groups of a suite file; name the suite, e.g. `cmpbench run paper`")
        suite = inline_suite(args.scenario or [], args.planner or [], split=args.split or "test",
                             device=args.device or "cpu", **overrides)
        return select(suite, max_queries=args.max_queries)
    if args.split:
        raise CmpbenchError("--split only applies to a run without a suite file (a suite sets its own split)")
    specs = [p for p in args.planner or [] if "[" in p]
    if specs:
        raise CmpbenchError(f"--planner {specs[0]!r}: with a suite, --planner selects planner ids of the suite; "
                            "give parameters in the suite file, or run without one")
    suite = select(load_suite(args.suite, **overrides), args.group, args.max_queries, args.planner, args.scenario)
    return dataclasses.replace(suite, device=args.device) if args.device else suite


def _run(args) -> None:
    from cmpbench.execution import LocalExecutor, RayExecutor, run_suite

    suite = _suite_for(args)
    executor = RayExecutor() if args.executor == "ray" else LocalExecutor(args.jobs)
    # Never into a tracked directory by default: results/ holds committed reference outputs.
    out = Path(args.out or Path("build") / suite.name)
    # Recorded in the manifest as the user would type it (no path of the machine it ran on).
    result = run_suite(suite, out, resume=args.resume, executor=executor, argv=["cmpbench", *sys.argv[1:]])
    print(result.summary_line())
    if result.setup_failures:
        shard, failure = result.setup_failures[0]
        print(f"cmpbench: {len(result.setup_failures)} shard(s) failed to set up; first, {shard.config.label} on "
              f"{shard.scenario_id}: {failure.reason}", file=sys.stderr)
        sys.exit(1)


def _check(args) -> None:
    planner_options = {"--scenario": args.scenario, "--queries": args.queries, "--budget": args.budget,
                       "--seed": args.seed, "--not-deterministic": args.not_deterministic or None}
    if args.kind == "scenario":
        given = [flag for flag, value in planner_options.items() if value is not None]
        if given:
            raise CmpbenchError(f"{given[0]} applies to `cmpbench check planner`; `cmpbench check scenario ID` takes "
                                "only the scenario id")
        from cmpbench.registry import make_scenario
        from cmpbench.testing import scenario_checks

        print(f"scenario {args.id!r}:", flush=True)
        results = scenario_checks(make_scenario(args.id))
    else:
        from cmpbench.planner_checks import planner_checks
        from cmpbench.registry import make_planner
        from cmpbench.suite import parse_planner_spec

        entry = parse_planner_spec(args.id)
        if entry.get("grid"):
            raise CmpbenchError(f"planner spec {args.id!r} is a grid; check one configuration at a time")
        planner = make_planner(entry["id"], **entry["params"]) if entry.get("params") else entry["id"]
        scenario, queries, budget = args.scenario or "sphere-v1", args.queries or 2, args.budget or 5.0
        if queries < 1 or not budget > 0:
            raise CmpbenchError(f"--queries must be ≥ 1 and --budget > 0, got {queries} and {budget:g}")
        print(f"planner {args.id!r} on {scenario!r} ({queries} test queries, each planned twice, budget {budget:g} s; "
              "beside cbirrt):", flush=True)
        results = planner_checks(planner, scenario, n_queries=queries, budget_s=budget, seed=args.seed or 0,
                                 deterministic=not args.not_deterministic)
    for result in results:
        print(result.line())
    failed = sum(bool(r.problem) for r in results)
    print(f"{failed} of {len(results)} checks fail" if failed else f"all {len(results)} checks pass")
    if failed:
        sys.exit(1)


def _report(args) -> None:
    from cmpbench.report import write_report
    from cmpbench.results import check_writable, results_directory

    check_writable(results_directory(args.results) / "report", "the report folder")
    for path in write_report(Path(args.results), paper=args.paper, html=args.html, pdf=args.pdf):
        print(path)


def _validate(args) -> None:
    from cmpbench.rescore import rescore

    changed = rescore(Path(args.results))
    print(f"re-scored {changed['n']} stored paths: {changed['same']} agree with runs.csv, "
          f"{len(changed['differ'])} differ, {changed['missing']} rows have no stored path")
    for line in changed["differ"][:20]:
        print("  differs:", line)
    if changed["differ"]:
        sys.exit(1)


def _train(args) -> None:
    from cmpbench.registry import planners

    cls = planners.resolve(args.planner)
    if not cls.learned:
        raise CmpbenchError(f"planner {args.planner!r} is not a learned planner: it has nothing to train")
    ids = args.scenario or cls.default_training_scenarios
    if not ids:
        raise CmpbenchError("name the scenario to train on with --scenario ID")
    extra = {}
    if args.preset:
        # A preset names a set of training settings (the field planners': cpu, paper, tiny).
        if args.planner not in ("cntfields", "pntfields"):
            raise CmpbenchError(f"--preset applies to cntfields and pntfields, not {args.planner!r}")
        extra["preset"] = args.preset
    if args.out:
        from cmpbench.results import check_writable

        check_writable(args.out, "--out", directory=False)
    for sid in ids:
        print(cls.train(sid, device=args.device, out=Path(args.out) if args.out else None, progress=True, **extra))


def _queries(args) -> None:
    from cmpbench.queries import regenerated_bytes, write_query_file
    from cmpbench.registry import make_scenario
    from cmpbench.scenario import file_sha256

    sc = make_scenario(args.scenario)
    if args.write:
        print(f"wrote {sc.query_file.name}; pin query_sha256 = {write_query_file(sc)!r}")
    else:
        same = sc.query_file.exists() and regenerated_bytes(sc) == sc.query_file.read_bytes()
        print(f"{sc.query_file.name}: sha256 {file_sha256(sc.query_file)}; regenerates identically: {same}")
        if not same:
            sys.exit(1)


def _export(args) -> None:
    from cmpbench.report.ompl_db import export_ompl_database
    from cmpbench.results import check_writable, read_runs

    read_runs(args.results)   # one line when there are no finished rows
    check_writable(args.db or Path(args.results) / "benchmark.db", "--db", directory=False)
    manifest = Path(args.results) / "manifest.json"
    if not manifest.is_file():
        raise CmpbenchError(f"no manifest.json in {args.results}: the export needs the run's provenance, which "
                            "`cmpbench run` writes beside runs.csv")
    try:
        json.loads(manifest.read_text())["batches"][0]
    except (ValueError, KeyError, IndexError, TypeError, UnicodeDecodeError):
        raise CmpbenchError(f"{manifest} is not a cmpbench manifest (no batches of a run); export the directory "
                            "of a cmpbench run") from None
    print(export_ompl_database(Path(args.results), Path(args.db) if args.db else None))


def _compare(args) -> None:
    from cmpbench.report.paired import compare_text

    print(compare_text(Path(args.results), args.a, args.b), end="")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="cmpbench", description="Constrained motion planning benchmark")
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="registered scenarios and planners").set_defaults(fn=_list)
    r = sub.add_parser("run", help="run a suite (a file or a shipped name), or planners on scenarios without one",
                       description="cmpbench run paper | cmpbench run SUITE.yaml | cmpbench run --scenario "
                                   "geometric-v1 --planner 'ompl-rrtconnect[space=atlas]' --budget 10")
    r.add_argument("suite", nargs="?", help="suite file or shipped suite name (paper, smoke); omit to build one "
                                            "from --scenario and --planner")
    r.add_argument("--out", help="results directory (default build/<suite name>)")
    r.add_argument("--resume", action="store_true", help="continue a stopped run, planning only missing rows")
    r.add_argument("--jobs", type=int, default=1, help="shards run at once (1 keeps timings clean)")
    r.add_argument("--executor", default="local", choices=["local", "ray"])
    r.add_argument("--device", help="device for neural planners, e.g. cuda (overrides the suite)")
    r.add_argument("--group", action="append", help="run only this group of the suite (repeatable)")
    r.add_argument("--scenario", action="append", help="scenario id (repeatable): with a suite, run only it")
    r.add_argument("--planner", action="append", help="planner spec `id`, `id[param=value,...]`, a grid as "
                                                      "`id[param=[a,b]]` (repeatable); with a suite, an id to keep")
    r.add_argument("--budget", type=float, help="per-query time budget in seconds (overrides the suite)")
    r.add_argument("--repetitions", type=int, help="repetitions per planner (overrides the suite)")
    r.add_argument("--max-iterations", type=int, help="iteration cap per query (overrides the suite)")
    r.add_argument("--queries", help="query ids, ranges or slices: paper-0,test-3 | test-0:20 | 0:20")
    r.add_argument("--split", help="query split of a run without a suite file (default test)")
    r.add_argument("--max-queries", type=int, help="at most this many queries per scenario (a quick subset)")
    r.set_defaults(fn=_run)
    ch = sub.add_parser("check", help="conformance kit: check a planner (run and judged beside cbirrt) or a scenario",
                        description="cmpbench check planner ID [--scenario S] | cmpbench check scenario ID: one line "
                                    "per check; exit status 1 when one fails")
    ch.add_argument("kind", choices=["planner", "scenario"])
    ch.add_argument("id", help="planner spec (`id` or `id[param=value,...]`) or scenario id")
    ch.add_argument("--scenario", help="scenario to check the planner on (default sphere-v1)")
    ch.add_argument("--queries", type=int, help="test queries to plan, each twice (default 2)")
    ch.add_argument("--budget", type=float, help="time budget per query in seconds (default 5)")
    ch.add_argument("--seed", type=int, help="base seed of the queries' seeds (default 0)")
    ch.add_argument("--not-deterministic", action="store_true",
                    help="skip the seeded-determinism check (a planner whose threads race, like OMPL's PRM)")
    ch.set_defaults(fn=_check)
    rep = sub.add_parser("report", help="tables and figures from a results directory")
    rep.add_argument("results")
    rep.add_argument("--paper", action="store_true", help="add the paper's reported values beside ours")
    rep.add_argument("--html", action="store_true", help="also write report/index.html, one page that links the figures and CSV files beside it")
    rep.add_argument("--pdf", action="store_true", help="also write every figure as a vector PDF (for a paper)")
    rep.set_defaults(fn=_report)
    v = sub.add_parser("validate", help="re-score stored paths without planning")
    v.add_argument("results")
    v.set_defaults(fn=_validate)
    t = sub.add_parser("train", help="train a learned planner and write its checkpoint")
    t.add_argument("planner")
    t.add_argument("--scenario", action="append", help="scenario id (repeatable)")
    t.add_argument("--device", default="cpu")
    t.add_argument("--preset", help="training preset of the field planners: cpu (default), paper (the "
                   "P-NTFields scale, for a GPU: --device cuda) or tiny (a seconds-long smoke run)")
    t.add_argument("--out", help="checkpoint path (default: the committed location)")
    t.set_defaults(fn=_train)
    q = sub.add_parser("queries", help="check (or --write) a scenario's frozen query file")
    q.add_argument("scenario")
    q.add_argument("--write", action="store_true")
    q.set_defaults(fn=_queries)
    e = sub.add_parser("export", help="export results to OMPL's benchmark database (Planner Arena)")
    e.add_argument("results")
    e.add_argument("--db")
    e.set_defaults(fn=_export)
    c = sub.add_parser("compare", help="paired comparison of two planners on the queries both attempted")
    c.add_argument("results")
    c.add_argument("a", help="planner configuration, as in runs.csv's config column")
    c.add_argument("b")
    c.set_defaults(fn=_compare)
    return p


def main(argv: list[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    try:
        args.fn(args)
    except CmpbenchError as err:
        print(f"cmpbench: error: {err}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print("cmpbench: interrupted; rerun with --resume to continue", file=sys.stderr)
        # Everything is written and closed by now; skip the interpreter's teardown of torch and
        # friends, which took seconds on a loaded machine, so that Ctrl-C returns at once.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)
