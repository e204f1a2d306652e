"""docs/adding-a-scenario.md, followed literally: the template scenario in a distribution
of its own ships its query file, passes the kit and runs, and the manifest names its package."""
import json
import os
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
TEMPLATE = REPO / "examples" / "my_scenario.py"
PAGE = REPO / "docs" / "adding-a-scenario.md"
COMMANDS = [
    ".venv/bin/cmpbench queries my-circle-v1 --write",
    ".venv/bin/cmpbench check scenario my-circle-v1",
    ".venv/bin/cmpbench run --scenario my-circle-v1 --planner straight-projection --budget 5 --queries 0:3 "
    "--out build/circle",
]


def _shell(command: str, env, cwd) -> subprocess.CompletedProcess:
    command = re.sub(r"^\.venv/bin/cmpbench ", f"{sys.executable} -m cmpbench ", command)
    command = re.sub(r"^python ", f"{sys.executable} ", command)
    done = subprocess.run(command, shell=True, env=env, cwd=cwd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f"{command}\n{done.stderr}"
    return done


def test_a_scenario_package_ships_its_queries_passes_the_kit_and_runs(tmp_path):
    site = tmp_path / "site"
    package = site / "my_package"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "my_scenario.py").write_text(TEMPLATE.read_text())
    dist = site / "my_package-1.2.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-package\nVersion: 1.2\n")
    (dist / "entry_points.txt").write_text("[cmpbench.scenarios]\nmy-circle-v1 = my_package.my_scenario:MyCircleScenario\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), str(REPO)]))   # this checkout
    work = tmp_path / "work"
    work.mkdir()

    wrote = _shell(COMMANDS[0], env, work).stdout
    query_file = package / "queries" / "my-circle-v1.json"
    assert query_file.exists() and "my-circle-v1.json" in wrote
    digest = re.search(r"query_sha256 = '([0-9a-f]{64})'", wrote)[1]
    module = package / "my_scenario.py"
    module.write_text(module.read_text().replace("query_sha256 = None", f"query_sha256 = {digest!r}"))

    assert "all 10 checks pass" in _shell(COMMANDS[1], env, work).stdout
    assert "3 rows -> build/circle/runs.csv" in _shell(COMMANDS[2], env, work).stdout
    batch = json.loads((work / "build" / "circle" / "manifest.json").read_text())["batches"][0]
    origin = batch["entry_points"]["scenarios"]["my-circle-v1"]
    assert {k: origin[k] for k in ("target", "distribution", "version")} == {
        "target": "my_package.my_scenario:MyCircleScenario", "distribution": "my-package", "version": "1.2"}
    assert origin["source_files"] == 2 and len(origin["source_sha256"]) == 64     # its code, hashed
    assert "my-circle-v1.json" in batch["query_files"]


def test_the_docs_show_the_scenario_template_and_these_commands():
    page = PAGE.read_text()
    assert TEMPLATE.read_text().split('"""', 2)[2].strip() in page
    for command in COMMANDS:
        assert command in page, command
