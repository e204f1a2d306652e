"""The planner interface.

Like a scikit-learn estimator, ``__init__`` only stores parameters (so a suite file's
parameter grid maps one-to-one onto keyword arguments and ``get_params`` can record them);
``setup`` does the expensive, separately timed work; ``solve`` is what the tables time.
A planner never decides its own success: it returns waypoints and a claim, and
:func:`cmpbench.validator.validate` judges them.

Optional capabilities are declared here, with defaults, rather than discovered with
``hasattr``: ``train`` (learned planners; the base refuses), ``solve_batch`` (the base loops
over ``solve``), ``training_query_ids``. Scenarios declare theirs as ``capabilities`` tags
(:attr:`cmpbench.scenario.Scenario.capabilities`: ``obstacles``, ``own_projection``,
``mesh_surface``, ``staged``), which a planner requires through its own ``capabilities`` and
otherwise tests by tag, never by ``hasattr`` or by comparing a scenario's methods with the base
class's. A planner only reads its scenario: what it keeps (trees, counters, caches) is its own.
"""
from __future__ import annotations

import abc
import contextlib
import inspect
from pathlib import Path
from typing import Any, ClassVar, Iterator

from cmpbench.scenario import Scenario, file_sha256
from cmpbench.types import Budget, CmpbenchError, PlanResult, Query

_loaded_checkpoints: dict[str, str] | None = None


class Planner(abc.ABC):
    id: ClassVar[str]
    #: Scenario capabilities this planner needs; ``supports`` checks them by default.
    capabilities: ClassVar[frozenset[str]] = frozenset()
    #: True for planners trained on a scenario's data: the runner then refuses test queries
    #: that were in the training data (see ``training_query_ids``).
    learned: ClassVar[bool] = False
    #: Scenarios ``cmpbench train ID`` trains on when none is named.
    default_training_scenarios: ClassVar[list[str]] = []

    def __init__(self, **params: Any) -> None:
        if params:
            raise TypeError(f"{type(self).__name__} takes no parameters, got {sorted(params)}")

    def get_params(self) -> dict[str, Any]:
        """The constructor's parameters as stored on ``self`` (recorded in every result row)."""
        names = [p for p in inspect.signature(type(self).__init__).parameters if p not in ("self", "params")]
        return {name: getattr(self, name) for name in names if hasattr(self, name)}

    def supports(self, scenario: Scenario) -> tuple[bool, str | None]:
        missing = self.capabilities - scenario.capabilities
        if missing:
            return False, f"{self.id} needs scenario capabilities {sorted(missing)}, which {scenario.id} lacks"
        return True, None

    def setup(self, scenario: Scenario, *, seed: int, device: str = "cpu") -> None:
        """Load or train a model, build a solver. Timed separately from ``solve``. Raise a
        :class:`CmpbenchError` for bad input (a missing checkpoint, a scenario this planner
        cannot handle): the runner records ``setup_error`` rows with its message."""
        self.scenario = scenario
        self.seed = seed
        self.device = device

    @abc.abstractmethod
    def solve(self, query: Query, budget: Budget) -> PlanResult:
        """Plan one query within the budget. Seed any randomness from ``query.seed``."""

    def solve_batch(self, queries: list[Query], budget: Budget) -> list[PlanResult]:
        """Plan several queries; ``budget.time_s`` bounds each. Planners that vectorise across
        queries override this; the result must equal ``[solve(q) for q in queries]`` in kind."""
        return [self.solve(q, budget) for q in queries]

    def training_query_ids(self) -> set[str]:
        """Ids of the scenario's queries this planner saw in training (learned planners)."""
        return set()

    @classmethod
    def train(cls, scenario_id: str, *, device: str = "cpu", out: Path | None = None, progress: bool = True) -> Path:
        """Train on ``scenario_id`` and write a checkpoint; returns its path (learned planners)."""
        raise CmpbenchError(f"planner {cls.id!r} is not trained: it has nothing for `cmpbench train` to do")


def read_checkpoint(path: str | Path, *, retrain: str) -> Any:
    """Load a torch checkpoint for ``setup``: a missing, truncated or corrupt file is a
    :class:`CmpbenchError` naming the file and ``retrain`` (the command that rebuilds it), and
    the file's sha256 is recorded for the run's manifest (see :func:`recording_checkpoints`)."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise CmpbenchError(f"checkpoint {path} does not exist; train it with {retrain}")
    try:
        content = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises OSError, RuntimeError, UnpicklingError, EOFError …
        detail = f"{type(err).__name__}: {err}".splitlines()[0][:160]
        raise CmpbenchError(f"checkpoint {path} cannot be read ({detail}): it is truncated or corrupt; "
                            f"retrain with {retrain}") from None
    if _loaded_checkpoints is not None:
        from cmpbench.provenance import checkpoint_name

        _loaded_checkpoints[checkpoint_name(path)] = file_sha256(path)
    return content


@contextlib.contextmanager
def recording_checkpoints() -> Iterator[dict[str, str]]:
    """Collect ``{path: sha256}`` of every checkpoint :func:`read_checkpoint` loads inside."""
    global _loaded_checkpoints
    before, _loaded_checkpoints = _loaded_checkpoints, {}
    try:
        yield _loaded_checkpoints
    finally:
        _loaded_checkpoints = before
