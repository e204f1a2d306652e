"""Training the CoMPNetX sample generator, and its checkpoint format.

A checkpoint is one ``torch.save`` dict per scenario holding the weights, the full config, the
expert-data statistics (with its generation time and the ids of the scenario queries given to
the expert) and the training record (time, loss history). The same record minus the weights is
written as JSON beside it so it can be read without torch.

The loss is the mean squared error of the predicted step in normalised coordinates (the
CoMPNetX/MPNet objective on the next state). Expert paths, not pairs, are split into training
and validation sets, so the validation loss measures generalisation to unseen paths; the
weights of the epoch with the lowest validation loss are kept (early stopping: with a few
hundred expert paths the network starts to overfit well before the last epoch).
"""
from __future__ import annotations

import copy
import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from cmpbench.planner import read_checkpoint
from cmpbench.scenario import Scenario
from cmpbench.types import CmpbenchError
from cmpbench.planners.compnetx.data import ExpertData, training_pairs
from cmpbench.planners.compnetx.model import SampleGenerator

FORMAT = "compnetx-v1"
CHECKPOINT_DIR = Path(__file__).resolve().parent.parent / "checkpoints" / "compnetx"


@dataclasses.dataclass
class CoMPNetXConfig:
    """Everything that defines a trained model. Step sizes are in C-space units; ``None`` means
    a fraction of the mean bound width (``spacing``: 5 %, ``extend_step``: a quarter of it)."""

    scenario_id: str
    # expert data
    n_queries: int = 200                 # train split, topped up with random on-manifold pairs
    expert_planner: str = "ompl-rrtconnect"
    # OMPL's simplifier on: CoMPNetX's expert (CBiRRT) shortcuts its paths, and a jagged
    # raw RRT path is a poor demonstration of where to go next.
    expert_params: dict = dataclasses.field(default_factory=lambda: {"space": "projected", "simplify": True})
    expert_time_s: float = 5.0           # per query
    workers: int = 2
    data_seed: int = 0
    # network
    spacing: float | None = None         # length of one predicted step along the expert path
    hidden: tuple[int, ...] = (256, 256, 128, 64)
    dropout: float = 0.1
    embed_dim: int = 8
    # optimisation
    epochs: int = 150
    batch_size: int = 256
    lr: float = 1e-3
    train_seed: int = 0
    max_train_s: float = 300.0           # stop early past this (the machine is shared)
    val_fraction: float = 0.1
    # planning default stored with the model
    extend_step: float | None = None

    def resolved(self, scenario: Scenario) -> "CoMPNetXConfig":
        width = float(np.mean(np.ptp(scenario.bounds, axis=1)))
        spacing = self.spacing if self.spacing is not None else 0.05 * width
        extend = self.extend_step if self.extend_step is not None else spacing / 4
        return dataclasses.replace(self, spacing=float(spacing), extend_step=float(extend), hidden=tuple(self.hidden))


#: Per-scenario budgets that keep expert data (≈ n_queries × expert_time_s / workers at worst)
#: and training to about five minutes each on 2 CPU cores. On the arm the projected expert is
#: slow and often fails (it solved 1 of 20 cup-v1 train queries at 20 s, about a third of
#: door-v1's at 8 s). For cup-v1 the expert is therefore OMPL's *atlas* RRT-Connect — still a
#: constrained RRT-Connect through the same adapter, which solved 9 of 10 cup queries at a
#: median 0.3 s — so that the network has paths to learn from at all.
SCENARIO_DEFAULTS: dict[str, dict[str, Any]] = {
    "sphere-v1": dict(n_queries=100, expert_time_s=2.0, epochs=200),
    "geometric-v1": dict(n_queries=1000, expert_time_s=5.0, epochs=60),
    "geometric-obstacles-v1": dict(n_queries=1000, expert_time_s=5.0, epochs=60),
    "cup-v1": dict(n_queries=150, expert_time_s=5.0, expert_params={"space": "atlas", "simplify": True}),
    "door-v1": dict(n_queries=100, expert_time_s=8.0),
    # The manipulation problems beyond the paper: cup-v1's expert (atlas RRT-Connect), which
    # solves their train-like pairs in seconds (scenarios/docs/panda-tray-v1.md, dual-ur5e-box-v1.md).
    "panda-tray-v1": dict(n_queries=150, expert_time_s=5.0, expert_params={"space": "atlas", "simplify": True}),
    "dual-ur5e-box-v1": dict(n_queries=150, expert_time_s=5.0, expert_params={"space": "atlas", "simplify": True}),
}


def make_config(scenario_id: str, **overrides: Any) -> CoMPNetXConfig:
    """The default config of ``scenario_id`` with ``overrides`` applied (unknown keys are an error).

    The table holds budgets only; every length scale (``spacing``, ``extend_step``) derives from
    the scenario's bounds (:meth:`CoMPNetXConfig.resolved`). A scenario without a row gets the
    class defaults' budgets (200 expert queries of 5 s, 150 epochs, at most ``max_train_s``)."""
    names = {f.name for f in dataclasses.fields(CoMPNetXConfig)} - {"scenario_id"}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise CmpbenchError(f"unknown compnetx training option(s) {unknown}; valid options: {sorted(names)}")
    return CoMPNetXConfig(scenario_id=scenario_id, **{**SCENARIO_DEFAULTS.get(scenario_id, {}), **overrides})


def build_model(scenario: Scenario, config: CoMPNetXConfig) -> SampleGenerator:
    return SampleGenerator(scenario.dim, scenario.bounds, hidden=tuple(config.hidden), dropout=config.dropout,
                           embed_dim=config.embed_dim)


def fit(scenario: Scenario, config: CoMPNetXConfig, expert: ExpertData, *, progress: bool = True) -> dict:
    """Train a fresh model on ``expert``'s paths; returns the checkpoint dict (see module doc)."""
    from tqdm import tqdm

    if not expert.paths:
        raise CmpbenchError(f"no expert paths to train on for {scenario.id}: the expert's results were "
                            f"{expert.statuses}; raise expert_time_s or n_queries, or fix the expert planner")
    config = config.resolved(scenario)
    torch.manual_seed(config.train_seed)
    rng = np.random.default_rng(config.train_seed)
    order = rng.permutation(len(expert.paths))
    n_val = int(round(config.val_fraction * len(order))) if len(order) >= 10 else 0
    val_paths = [expert.paths[i] for i in order[:n_val]]
    train_paths = [expert.paths[i] for i in order[n_val:]]
    model = build_model(scenario, config)
    train_set = _normalised_pairs(model, train_paths, config.spacing, rng)
    val_set = _normalised_pairs(model, val_paths, config.spacing, rng) if val_paths else None
    optimiser = torch.optim.Adam(model.parameters(), lr=config.lr)
    history: dict[str, list[float]] = {"train": [], "val": []}
    n = len(train_set[0])
    t0 = time.perf_counter()
    bar = tqdm(range(config.epochs), disable=not progress, desc=f"train compnetx ({scenario.id})", unit="epoch")
    for _ in bar:
        model.train()
        perm = torch.randperm(n)
        total = 0.0
        for start in range(0, n, config.batch_size):
            idx = perm[start:start + config.batch_size]
            loss = _loss(model, *(t[idx] for t in train_set))
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += loss.item() * len(idx)
        history["train"].append(total / n)
        if val_set is not None:
            with torch.no_grad():
                history["val"].append(float(_loss(model, *val_set)))
            if history["val"][-1] <= min(history["val"]):
                best = (len(history["val"]), copy.deepcopy(model.state_dict()))
        bar.set_postfix(loss=f"{history['train'][-1]:.3g}")
        if time.perf_counter() - t0 > config.max_train_s:
            break
    training_s = time.perf_counter() - t0
    if val_set is not None:
        model.load_state_dict(best[1])
    return {
        "format": FORMAT, "scenario_id": scenario.id, "config": dataclasses.asdict(config),
        "state_dict": model.state_dict(),
        "expert": {"n_queries": sum(expert.statuses.values()), "n_paths": len(expert.paths),
                   "statuses": expert.statuses, "generation_s": expert.generation_s, "query_ids": expert.query_ids},
        "training": {"training_s": training_s, "epochs_run": len(history["train"]), "n_pairs": n,
                     "kept_epoch": best[0] if val_set is not None else len(history["train"]),
                     "loss_history": history, "torch": str(torch.__version__)},
    }


def _normalised_pairs(model: SampleGenerator, paths, spacing: float, rng) -> tuple[torch.Tensor, ...]:
    cur, tgt, nxt = (model.normalise(torch.as_tensor(a, dtype=torch.float32)) for a in training_pairs(paths, spacing, rng))
    return cur, tgt, nxt - cur


def _loss(model: SampleGenerator, cur, tgt, step) -> torch.Tensor:
    return torch.nn.functional.mse_loss(model.step(cur, tgt), step)


def default_checkpoint_path(scenario_id: str) -> Path:
    return CHECKPOINT_DIR / f"{scenario_id}.pt"


def save_checkpoint(checkpoint: dict, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(checkpoint, path)
    meta = {k: v for k, v in checkpoint.items() if k != "state_dict"}
    path.with_suffix(".json").write_text(json.dumps(meta, indent=1, default=list) + "\n")
    return path


def load_checkpoint(path: Path, scenario: Scenario) -> tuple[SampleGenerator, dict]:
    """Model and checkpoint record; a clear error if the file is missing or for another scenario."""
    path = Path(path)
    if not path.exists():
        raise CmpbenchError(f"no compnetx checkpoint for {scenario.id} at {path.name}; "
                            f"train one with `cmpbench train compnetx --scenario {scenario.id}`")
    checkpoint = read_checkpoint(path, retrain=f"`cmpbench train compnetx --scenario {scenario.id}`")
    if checkpoint.get("format") != FORMAT or checkpoint.get("scenario_id") != scenario.id:
        raise CmpbenchError(f"checkpoint {path.name} is a {checkpoint.get('format')!r} model for "
                            f"{checkpoint.get('scenario_id')!r}, not a {FORMAT!r} model for {scenario.id}; "
                            f"retrain with `cmpbench train compnetx --scenario {scenario.id}`")
    config = make_config(scenario.id, **{k: v for k, v in checkpoint["config"].items() if k != "scenario_id"})
    model = build_model(scenario, config)
    model.load_state_dict(checkpoint["state_dict"])
    return model, checkpoint
