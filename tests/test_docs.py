"""README.md and docs/: the site builds with no warning, the README stays a short guide, every
number in their prose comes from results/, and every command they show is run or checked.

Commands (every line of a ```bash block): `.venv/bin/cmpbench ...` lines are all parsed by the
real command line (an unknown subcommand or option fails), and those of RUN are executed in a
scratch directory in a tiny form (`--queries test-0:5` becomes `test-0:2`); `make X` lines are
checked to name a Makefile target (running them is `make test` itself, or hours of planning);
the `.venv/bin/pip install -e ../my_package` of a plugin is what tests/test_plugin_walkthrough.py
emulates with an installed distribution on the path.
"""
import importlib.util
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from cmpbench.cli import build_parser

REPO = Path(__file__).resolve().parent.parent
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
#: Commands executed for real, in this process (the rest are parsed): quick ones on the sphere, and
#: what reads their output. (`cmpbench list` is run by test_registry_and_report.py.)
RUN = {
    "cmpbench run --scenario sphere-v1 --planner cbirrt --budget 5 --queries test-0:5 --out build/first",
    "cmpbench report build/first --html",
    "cmpbench run --scenario sphere-v1 --planner great-circle --planner 'straight-projection[step=[0.02,0.05]]' "
    "--budget 5 --repetitions 2 --queries test-0:5 --out build/try2",
    "cmpbench compare build/try2 great-circle 'straight-projection[step=0.02]'",
    "cmpbench queries sphere-v1",
}
#: Lines that are not commands of this checkout (the plugin's own install, emulated elsewhere).
NOT_RUN = {".venv/bin/pip install -e ../my_package",
           # tests/test_rescore.py runs it on a committed run's archive
           ".venv/bin/python -m cmpbench.rescore unarchive results/partial/scaling build/scaling",
           "cp results/partial/scaling/runs.csv results/partial/scaling/manifest.json build/scaling/",
           "git rm -r results/partial/scaling"}
#: Numbers in prose that are settings or definitions, not results.
CONSTANTS = {"95 %"}


def readme_tables():
    spec = importlib.util.spec_from_file_location("readme_tables", REPO / "scripts" / "readme_tables.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def commands() -> list[tuple[str, str]]:
    out = []
    for doc in DOCS:
        for block in re.findall(r"```bash\n(.*?)```", doc.read_text(), flags=re.S):
            for line in block.splitlines():
                line = re.sub(r"\s+#.*$", "", line).strip()
                if line:
                    out.append((doc.name, line))
    return out


def test_the_site_builds_with_no_warning(tmp_path):
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
                          cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and "WARNING" not in done.stderr, done.stderr
    api = (tmp_path / "site" / "api" / "index.html").read_text()
    assert "certify_segments" in api and "check_planner" in api        # the reference holds the docstrings


def test_the_readme_is_a_short_guide():
    lines = (REPO / "README.md").read_text().splitlines()
    assert len(lines) <= 150
    headings = [line for line in lines if line.startswith("## ")]
    assert headings[:4] == ["## Install", "## Test", "## Reproduce the paper", "## Run one planner on one scenario"]


def test_every_generated_block_matches_the_published_results():
    tables = readme_tables()
    for doc in DOCS:
        text = doc.read_text()
        assert tables.regenerate(text, doc.name) == text, f"{doc.name}: run `python scripts/readme_tables.py`"
    names = {m["name"] for doc in DOCS for m in tables.BLOCK.finditer(doc.read_text())}
    assert names == set(tables.BLOCKS)     # each block is used, the coordinator's places included


def _prose(text: str) -> str:
    text = readme_tables().BLOCK.sub("", text)
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    return re.sub(r"`[^`]*`", "", text)


def test_no_result_is_quoted_in_prose_outside_the_generated_blocks():
    found = []
    for doc in DOCS:
        for m in re.finditer(r"\b\d[\d.,]*\s?(?:%|s\b|ms\b|min\b|h\b|×)", _prose(doc.read_text())):
            if m.group(0) not in CONSTANTS:
                found.append(f"{doc.name}: {m.group(0)!r}")
    assert found == [], "write results into a generated block (scripts/readme_tables.py): " + ", ".join(found)


def test_every_make_command_names_a_target():
    targets = set(re.findall(r"^([\w-]+):", (REPO / "Makefile").read_text(), flags=re.M))
    for doc, line in commands():
        if line.startswith("make "):
            assert line.split()[1] in targets, (doc, line)


def test_every_cmpbench_command_parses_and_the_quick_ones_run(tmp_path, monkeypatch):
    from cmpbench.cli import _suite_for, main

    from cmpbench.registry import planners, scenarios

    parser = build_parser()
    monkeypatch.syspath_prepend(str(REPO / "examples"))   # the templates, as if installed (the walkthrough installs them)
    for registry, id, target in ((planners, "my-planner", "my_planner:MyPlanner"),
                                 (scenarios, "my-circle-v1", "my_scenario:MyCircleScenario")):
        monkeypatch.setattr(registry, "_targets", dict(registry._entries()))   # undone after the test
        if id not in registry.ids():
            registry.register(id, target)
    monkeypatch.chdir(tmp_path)
    ran = set()
    for doc, line in commands():
        if line in NOT_RUN or line.startswith("make "):
            continue
        assert line.startswith(".venv/bin/cmpbench "), f"{doc}: {line!r} is neither run nor checked by this test"
        argv = shlex.split(line)[1:]
        args = parser.parse_args(argv)                               # exits on an unknown option
        if args.command == "run":
            assert _suite_for(args).shards, (doc, line)              # the suite it names builds, every check passed
        command = "cmpbench " + line.split(" ", 1)[1]
        if command in RUN:
            try:
                main([a.replace("test-0:5", "test-0:2") for a in argv])
            except SystemExit as stop:
                assert stop.code == 0, (doc, line)
            ran.add(command)
    assert ran == RUN, RUN - ran
    assert (tmp_path / "build" / "first" / "report" / "index.html").exists()


def test_the_scenario_api_page_names_every_public_member_a_planner_may_call():
    from cmpbench.scenario import Scenario

    page = (REPO / "docs" / "scenario-api.md").read_text()
    public = [name for name, member in vars(Scenario).items() if callable(member) and not name.startswith("_")]
    skipped = {"generate_queries", "queries", "reference_length", "reference_method", "render", "hard_candidates",
               "is_hard_query", "manifold_distance_torch", "manifold_distance_numpy", "query_file"}
    missing = [name for name in public if name not in skipped and f"`{name}(" not in page]
    assert missing == []


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
def test_make_docs_is_the_strict_build():
    recipe = subprocess.run(["make", "-n", "docs"], cwd=REPO, capture_output=True, text=True).stdout
    assert "mkdocs build --strict" in recipe
