"""docs/adding-a-planner.md followed literally: the template planner in a distribution of its own
(what `.venv/bin/pip install -e ../my_package` makes: its package and an entry point on the
path), checked with `cmpbench check planner`, run beside cbirrt and seen in the report."""
import json
import os
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PAGE = REPO / "docs" / "adding-a-planner.md"


def documented_commands() -> list[str]:
    block = "\n".join(re.findall(r"```bash\n(.*?)```", PAGE.read_text(), flags=re.S))
    return [line for line in block.splitlines() if line.startswith(".venv/bin/cmpbench ")]


def test_the_documented_plugin_passes_the_check_and_stands_beside_cbirrt_in_the_report(tmp_path):
    site = tmp_path / "site"
    package = site / "my_package"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "my_planner.py").write_text((REPO / "examples" / "my_planner.py").read_text())
    dist = site / "my_package-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-package\nVersion: 0.1\n")
    entry = re.search(r'my-planner = "([^"]+)"', PAGE.read_text())[1]
    (dist / "entry_points.txt").write_text(f"[cmpbench.planners]\nmy-planner = {entry}\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), str(REPO)]))
    check, run, report = documented_commands()
    outputs = []
    for line in (check, run.replace("test-0:5", "test-0:2"), report):     # the run in a tiny form
        argv = [sys.executable, "-m", "cmpbench", *line.split()[1:]]
        done = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, (line, done.stdout[-1500:], done.stderr[-1500:])
        outputs.append(done.stdout)
    assert outputs[0].strip().endswith("all 9 checks pass")
    out = tmp_path / "build" / "mine"
    tables = (out / "report" / "tables.md").read_text()
    assert "my-planner" in tables and "cbirrt" in tables and (out / "report" / "index.html").exists()
    origin = json.loads((out / "manifest.json").read_text())["batches"][0]["entry_points"]["planners"]["my-planner"]
    assert origin["distribution"] == "my-package" and origin["version"] == "0.1" and origin["source_files"] == 2
