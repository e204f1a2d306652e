"""In a source checkout, ``cmpbench.planners`` and ``cmpbench.scenarios`` are the ``planners/`` and
``scenarios/`` folders beside *this* ``cmpbench/``.

The installed distribution maps them there through ``package-dir``, but an editable install
records the folders of the checkout it was made from: a second checkout (a git worktree) run
with the same environment would import its own ``cmpbench`` and the other checkout's planners
and scenarios, and a checkout run without any install would find neither. This finder, active
only where ``cmpbench/`` sits in a checkout (``pyproject.toml`` beside it, never in a wheel
install), resolves the two names to the sibling folders first.
"""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

CHECKOUT = Path(__file__).parent.parent
FOLDERS = {f"cmpbench.{name}": CHECKOUT / name for name in ("planners", "scenarios")}


class SiblingFolders:
    """A meta path finder for the two subpackages only (their own submodules follow their
    ``__path__`` as usual)."""

    @staticmethod
    def find_spec(name: str, path=None, target=None):
        folder = FOLDERS.get(name)
        if folder is None:
            return None
        return importlib.util.spec_from_file_location(name, folder / "__init__.py",
                                                      submodule_search_locations=[str(folder)])


def install() -> None:
    in_checkout = (CHECKOUT / "pyproject.toml").is_file() and all(
        (folder / "__init__.py").is_file() for folder in FOLDERS.values())
    if in_checkout and SiblingFolders not in sys.meta_path:
        sys.meta_path.insert(0, SiblingFolders)
