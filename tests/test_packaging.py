"""cmpbench installs one top-level package: the repository's planners/ and scenarios/ folders are
the packages cmpbench.planners and cmpbench.scenarios (``package-dir`` in pyproject.toml), so
neither shadows nor is shadowed by another package called ``planners`` or ``scenarios``."""
import os
import shutil
import subprocess
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import cmpbench.planners
import cmpbench.scenarios
from cmpbench.provenance import CHECKPOINT_ROOT
from cmpbench.references import REFERENCE_DIR

REPO = Path(__file__).resolve().parent.parent


def test_the_distribution_declares_only_cmpbench_at_top_level():
    tops = sorted(top for top, dists in metadata.packages_distributions().items() if "cmpbench" in dists)
    assert tops == ["cmpbench"]


def test_planners_and_scenarios_are_not_importable_at_top_level(tmp_path):
    code = "import importlib.util as u; print(u.find_spec('planners'), u.find_spec('scenarios'))"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                          check=True, timeout=60)
    assert done.stdout.split() == ["None", "None"]


def test_pyproject_lists_every_package_of_each_folder():
    setuptools = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    on_disk = set()
    for package, folder in setuptools["package-dir"].items():
        for init in (REPO / folder).rglob("__init__.py"):
            on_disk.add(".".join([package, *init.parent.relative_to(REPO / folder).parts]))
    assert set(setuptools["packages"]) == on_disk


def test_package_data_is_found_beside_the_installed_packages():
    assert Path(cmpbench.planners.__file__).resolve().parent == REPO / "planners"     # editable install
    assert CHECKPOINT_ROOT == Path(cmpbench.planners.__file__).resolve().parent / "checkpoints"
    assert sorted(CHECKPOINT_ROOT.glob("*/*.pt"))
    assert REFERENCE_DIR == Path(cmpbench.scenarios.__file__).resolve().parent / "references"
    assert sorted(REFERENCE_DIR.glob("*.json"))


def test_a_second_checkout_imports_its_own_planners_and_scenarios(tmp_path):
    """A git worktree run with this environment, whose editable install points at this checkout,
    still imports the planners and scenarios beside its own cmpbench/ (cmpbench._checkout)."""
    checkout = tmp_path / "checkout"
    shutil.copytree(REPO / "cmpbench", checkout / "cmpbench", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(REPO / "pyproject.toml", checkout)
    for name in ("planners", "scenarios"):
        (checkout / name).mkdir()
        (checkout / name / "__init__.py").write_text("")
    code = "import cmpbench.planners, cmpbench.scenarios; print(cmpbench.planners.__file__, cmpbench.scenarios.__file__)"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    done = subprocess.run([sys.executable, "-c", code], cwd=checkout, env=env, capture_output=True, text=True,
                          check=True, timeout=120)
    assert done.stdout.split() == [str(checkout / "planners" / "__init__.py"), str(checkout / "scenarios" / "__init__.py")]
