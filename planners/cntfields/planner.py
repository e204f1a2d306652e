"""The planners: ``cntfields`` (the paper's method), ``cntfields-proj`` (an extension) and
``pntfields`` (the paper's ablation), all on a trained :class:`TimeField`.

``setup`` only loads a committed checkpoint (``planners/checkpoints/<id>/<scenario>.pt``);
training is the classmethod :meth:`CNTFieldsPlanner.train`, which the CLI's
``cmpbench train <id> --scenario <sid>`` calls.
"""
from __future__ import annotations

import contextlib
import time
from pathlib import Path
from typing import ClassVar

import numpy as np
import torch

from cmpbench.planner import Planner
from cmpbench.registry import make_scenario
from cmpbench.scenario import Scenario
from cmpbench.types import Budget, CmpbenchError, PlanResult, Query
from cmpbench.planners.cntfields.config import CNTFieldsConfig, config_for
from cmpbench.planners.cntfields.loop import bidirectional_descent
from cmpbench.planners.cntfields.training import (build_model, load_checkpoint, model_field, normalisation,
                                         save_checkpoint, train_model)

CHECKPOINT_DIR = Path(__file__).resolve().parent.parent / "checkpoints"


class CNTFieldsPlanner(Planner):
    """C-NTFields (Ni & Qureshi): a physics-informed time field ``T(q0, qT)`` trained with the
    speed model of paper eq. 7–8 and planned with bidirectional *tangential* gradient steps
    ``q ← q − α S(q)² ∇⊥T`` (eq. 14), no projection onto the manifold.

    Parameters override the checkpoint's planning values: ``alpha`` (step), ``goal_radius``
    (r_g), ``max_iterations``; ``checkpoint`` names another checkpoint file; ``threads`` is the
    torch thread count while planning (restored afterwards; ``None`` leaves it alone). One
    thread is the default because each step is a tiny tensor program: on the shared 2-core
    machine a single-pair field evaluation took 0.6 ms on 1 thread and 80 ms on 2.
    """

    id: ClassVar[str] = "cntfields"
    learned: ClassVar[bool] = True
    speed_model: ClassVar[str] = "cntfields"
    checkpoint_id: ClassVar[str] = "cntfields"   # which trained field this planner uses
    tangential: ClassVar[bool] = True
    project: ClassVar[bool] = False
    default_training_scenarios: ClassVar[list[str]] = ["bunny-v1", "geometric-v1", "geometric-obstacles-v1",
                                                       "cup-v1", "door-v1"]

    def __init__(self, alpha: float | None = None, goal_radius: float | None = None,
                 max_iterations: int | None = None, checkpoint: str | None = None, threads: int | None = 1) -> None:
        self.alpha, self.goal_radius, self.max_iterations, self.checkpoint = alpha, goal_radius, max_iterations, checkpoint
        self.threads = threads

    # ------------------------------------------------------------------------ training
    @classmethod
    def checkpoint_path(cls, scenario_id: str) -> Path:
        return CHECKPOINT_DIR / cls.checkpoint_id / f"{scenario_id}.pt"

    @classmethod
    def train(cls, scenario_id: str, *, device: str = "cpu", out: Path | None = None, progress: bool = True,
              **overrides) -> Path:
        """Generate data, train, select on train queries and write the checkpoint (+ JSON and
        loss-curve PNG beside it). ``overrides`` replace fields of :class:`CNTFieldsConfig`."""
        if cls.project:
            raise CmpbenchError(f"{cls.id} plans on the cntfields field: train it with `cmpbench train cntfields`")
        scenario = make_scenario(scenario_id)
        config = config_for(scenario_id, cls.speed_model, **overrides)
        content = train_model(scenario, config, device=device, progress=progress, tangential=cls.tangential)
        content["planner"] = cls.id
        path = Path(out) if out is not None else cls.checkpoint_path(scenario_id)
        save_checkpoint(content, path)
        return path

    # ------------------------------------------------------------------------ planning
    def setup(self, scenario: Scenario, *, seed: int, device: str = "cpu") -> None:
        super().setup(scenario, seed=seed, device=device)
        path = Path(self.checkpoint) if self.checkpoint else self.checkpoint_path(scenario.id)
        retrain = f"`cmpbench train {self.checkpoint_id} --scenario {scenario.id}`"
        if not path.exists():
            raise CmpbenchError(f"{self.id} has no checkpoint for {scenario.id} ({path.name}); train one with {retrain}")
        content = load_checkpoint(path, retrain=retrain)
        try:
            config = CNTFieldsConfig.from_dict(content["config"])
        except (CmpbenchError, TypeError) as err:
            raise CmpbenchError(f"checkpoint {path.name} does not match this version ({err}); retrain with {retrain}") from None
        center, scale = normalisation(scenario)
        state = content["state_dict"]
        problems = []
        if content["scenario"] != scenario.id:
            problems.append(f"it was trained on {content['scenario']}")
        if config.speed_model != self.speed_model:
            problems.append(f"it uses the {config.speed_model} speed model")
        if content["dim"] != scenario.dim or not np.allclose(state["center"].numpy(), center) \
                or not np.isclose(float(state["scale"]), scale):
            problems.append("its C-space dimension or bounds differ from the scenario's")
        if problems:
            raise CmpbenchError(f"checkpoint {path.name} does not fit {self.id} on {scenario.id}: "
                                f"{'; '.join(problems)}; retrain with {retrain}")
        self.config = config
        self.model = build_model(content, device)
        self.field = model_field(self.model, device)
        self._trained_on = set(content["validation_query_ids"])
        self.checkpoint_info = {k: content[k] for k in ("data_generation_s", "training_s", "selected_epoch")}

    def _plan(self, queries: list[Query], budget: Budget) -> list[PlanResult]:
        deadline = time.perf_counter() + budget.time_s * 0.95
        cfg = self.config
        max_it = self.max_iterations or cfg.max_iterations
        if budget.max_iterations is not None:
            max_it = min(max_it, budget.max_iterations)
        with _torch_threads(self.threads):
            return bidirectional_descent(self.scenario, np.stack([q.start for q in queries]),
                                         np.stack([q.goal for q in queries]), self.field, alpha=self.alpha or cfg.alpha,
                                         goal_radius=self.goal_radius or cfg.goal_radius, max_iterations=max_it,
                                         tangential=self.tangential_steps(), project=self.project, deadline=deadline)

    def tangential_steps(self) -> bool:
        """Whether the steps use ``∇⊥T`` (eq. 14) rather than the plain gradient."""
        return self.tangential

    def solve(self, query: Query, budget: Budget) -> PlanResult:
        """Deterministic: the field and the steps involve no randomness."""
        return self._plan([query], budget)[0]

    def solve_batch(self, queries: list[Query], budget: Budget) -> list[PlanResult]:
        """All ``queries`` in one batched loop; ``budget.time_s`` bounds the whole call."""
        return self._plan(list(queries), budget) if queries else []

    def training_query_ids(self) -> set[str]:
        """The train-split queries the checkpoint was selected on (set by ``setup``)."""
        return set(getattr(self, "_trained_on", set()))


@contextlib.contextmanager
def _torch_threads(n: int | None):
    before = torch.get_num_threads()
    if n is not None:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


class CNTFieldsProjPlanner(CNTFieldsPlanner):
    """An extension beyond the paper: the ``cntfields`` field and steps, followed after every
    step by ``scenario.project`` (Newton projection onto the manifold). The paper's method has
    no projection; this variant shows how much of its margin a projection would remove."""

    id: ClassVar[str] = "cntfields-proj"
    project: ClassVar[bool] = True
    default_training_scenarios: ClassVar[list[str]] = []


class PNTFieldsPlanner(CNTFieldsPlanner):
    """The P-NTFields ablation (paper §V-A). Same network, data, budget, training and planning
    loop as ``cntfields``; only the speed model differs — the paper swaps P-NTFields' speed
    model in ("we still use its speed model for evaluation purposes"). Read as follows:

    * P-NTFields' speed ``S* = clip(d, d_min, d_max) / d_max`` where ``d`` is the distance to the
      nearest obstacle, and "the manifold surface is the obstacle": ``d = min(d_M, d_c)``
      (``= d_M`` on the obstacle-free bunny). Speed is therefore *lowest on the manifold* and
      rises away from it — P-NTFields' notion of keeping clear of a surface, not of following it.
    * Steps: ``steps="tangential"`` (default) plans with the tangential loop of eq. 14, as the
      paper evaluated it; ``steps="plain"`` keeps P-NTFields' own plain gradient steps
      ``q ← q − α S² ∇T`` as an extra, labelled configuration (``pntfields[steps=plain]``),
      which leaves the manifold wherever ∇T has a normal component.
    """

    id: ClassVar[str] = "pntfields"
    speed_model: ClassVar[str] = "pntfields"
    checkpoint_id: ClassVar[str] = "pntfields"
    default_training_scenarios: ClassVar[list[str]] = ["bunny-v1"]
    STEPS: ClassVar[tuple[str, ...]] = ("tangential", "plain")

    def __init__(self, alpha: float | None = None, goal_radius: float | None = None,
                 max_iterations: int | None = None, checkpoint: str | None = None, threads: int | None = 1,
                 steps: str = "tangential") -> None:
        if steps not in self.STEPS:
            raise CmpbenchError(f"pntfields steps {steps!r} is unknown; use one of {', '.join(self.STEPS)}")
        super().__init__(alpha=alpha, goal_radius=goal_radius, max_iterations=max_iterations,
                         checkpoint=checkpoint, threads=threads)
        self.steps = steps

    def tangential_steps(self) -> bool:
        return self.steps == "tangential"
