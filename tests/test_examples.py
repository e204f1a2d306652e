"""The planner template passes the conformance kit, and docs/adding-a-planner.md shows it verbatim."""
from pathlib import Path

from cmpbench.testing import check_planner

REPO = Path(__file__).resolve().parent.parent


def test_template_planner_passes_the_kit_and_says_so(capsys, monkeypatch):
    import importlib

    monkeypatch.syspath_prepend(str(REPO / "examples"))   # the kit's worker imports it by name, as a plugin's
    check_planner(importlib.import_module("my_planner").MyPlanner(), "sphere-v1")
    assert "planner 'my-planner' on 'sphere-v1' passes all 9 checks" in capsys.readouterr().out


def test_the_docs_show_the_template():
    body = (REPO / "examples" / "my_planner.py").read_text().split('"""', 2)[2].strip()
    assert body in (REPO / "docs" / "adding-a-planner.md").read_text()
