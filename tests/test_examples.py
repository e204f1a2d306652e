"""The README's "Adding a planner" template passes the conformance kit, and the README shows it verbatim."""
import importlib.util
from pathlib import Path

from cmpbench.testing import check_planner

REPO = Path(__file__).resolve().parent.parent


def test_template_planner_passes_the_kit_and_says_so(capsys):
    spec = importlib.util.spec_from_file_location("my_planner", REPO / "examples" / "my_planner.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    check_planner(module.MyPlanner(), "sphere-v1")
    assert "planner 'my-planner' on 'sphere-v1' passes all 5 checks" in capsys.readouterr().out


def test_readme_shows_the_template():
    body = (REPO / "examples" / "my_planner.py").read_text().split('"""', 2)[2].strip()
    assert body in (REPO / "README.md").read_text()
