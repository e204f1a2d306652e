"""Training: isotropic loss (paper eq. 13), progressive speed schedule, random batch buffer,
divergence guard, selection on a planning validation, checkpoint I/O and the loss figure.

Selection: the CPU probe found that a lower loss is not a better planner (the loss fits
``‖∇T‖``, not its direction), so the kept weights are those that plan best on the scenario's
*train* queries (success by :func:`cmpbench.validator.validate`; for the tangential planner,
ties broken by planning *without* the tangential projection, which judges the field itself).
Test queries are never touched.
"""
from __future__ import annotations

import contextlib
import copy
import json
import logging
import math
import os
import platform
import shutil
import time
from pathlib import Path

import numpy as np
import torch

from cmpbench.planner import read_checkpoint
from cmpbench.scenario import Scenario
from cmpbench.types import CmpbenchError
from cmpbench.validator import validate
from cmpbench.planners.cntfields._compiled_field import compiled_field
from cmpbench.planners.cntfields.config import CNTFieldsConfig
from cmpbench.planners.cntfields.data import Dataset, generate
from cmpbench.planners.cntfields.fit import fit_report, isotropic_loss, probe_data
from cmpbench.planners.cntfields.loop import bidirectional_descent
from cmpbench.planners.cntfields.model import TimeField

CHECKPOINT_FORMAT = 1
#: Pairs per forward/backward pass in :func:`train_step`: batch 4000 in chunks of 250 to 4000
#: trained equally fast per pair; the chunks only bound the step's memory at larger batches.
TRAIN_CHUNK = 2000
log = logging.getLogger(__name__)


def beta_schedule(epoch: int, config: CNTFieldsConfig) -> float:
    """β(e): flat at ``beta_start``, linear to ``beta_end`` between the two fractions, then flat."""
    f = epoch / max(config.epochs - 1, 1)
    if f <= config.beta_flat:
        return config.beta_start
    ramp = min(1.0, (f - config.beta_flat) / max(config.beta_ramp_end - config.beta_flat, 1e-9))
    return config.beta_start + ramp * (config.beta_end - config.beta_start)


def pair_loss(model: TimeField, q0, q_t, target0, target_t) -> torch.Tensor:
    """The summed eq. 13 loss of both endpoints of every pair against their speed targets."""
    s0, s_t, _, _, _ = model.both_endpoints(q0, q_t)
    return (isotropic_loss(s0, target0) + isotropic_loss(s_t, target_t)).sum()


def compiled_pair_loss():
    """:func:`pair_loss` through ``torch.compile`` (inductor: the forward-mode layers' many
    elementwise operations and their backward fused into a few C++ loops). At the cpu recipe's
    batch of 1000 pairs a step is bound by per-operation overhead, not arithmetic, and the fused
    step runs about 1.5× faster (planners/cntfields/RESULTS.md, "Training throughput"); it costs
    about a minute of compilation once per training, and a C++ compiler. The shapes are static:
    β and the loss divisor stay outside, so the schedule never recompiles it."""
    if not any(shutil.which(c) for c in (os.environ.get("CXX", "g++"), "g++", "c++", "clang++")):
        raise CmpbenchError("compile_step needs a C++ compiler for torch.compile: install g++ "
                            "(Debian: apt-get install g++) or train with compile_step=false")
    return torch.compile(pair_loss, dynamic=False)


def train_step(model: TimeField, opt: torch.optim.Optimizer, batch, beta: float, divisor: float = 1.0,
               chunk: int = TRAIN_CHUNK, loss=pair_loss) -> float:
    """One optimiser step on ``batch = (q0, qT, S*(q0), S*(qT))``: the mean loss over the batch
    (divided by ``divisor``: P-NTFields' normalisation) back-propagated, returned undivided.
    ``loss`` is :func:`pair_loss` or its :func:`compiled_pair_loss`.

    The batch is processed in chunks of at most ``chunk`` pairs whose gradients add up to the
    batch's (each chunk's loss sum over the batch size): the same gradient to float rounding, but
    the step's tensors stay the size of one chunk, so pairs per second no longer fall with the
    batch size (planners/cntfields/RESULTS.md, "Training throughput")."""
    n = len(batch[0])
    opt.zero_grad(set_to_none=True)
    total = 0.0
    for lo in range(0, n, chunk):
        q0, q_t, s0_star, st_star = (t[lo:lo + chunk] for t in batch)
        value = loss(model, q0, q_t, 1 - beta + beta * s0_star, 1 - beta + beta * st_star) / n
        (value / divisor).backward()
        total += value.item()
    opt.step()
    return total


def normalisation(scenario: Scenario) -> tuple[np.ndarray, float]:
    """Centre of the bounds and the largest side: the network sees ``[-0.5, 0.5]``."""
    bounds = np.asarray(scenario.bounds, dtype=np.float64)
    return bounds.mean(1), float((bounds[:, 1] - bounds[:, 0]).max())


def model_field(model: TimeField, device: str):
    """The planning loop's ``field`` callable from a trained network, on its current weights.

    On the CPU the compiled kernels of :mod:`._compiled_field` (float64; a single-query call
    took 0.1 ms against torch's 1.2 ms, almost all per-op overhead), elsewhere :func:`_torch_field`."""
    if device == "cpu":
        return compiled_field(model)
    return _torch_field(model, device)


def _torch_field(model: TimeField, device: str):
    """The ``field`` callable by the model's own forward pass (float32, no autograd); the
    reference of the compiled one."""
    def field(q0: np.ndarray, qT: np.ndarray):
        with torch.inference_mode():
            t0 = torch.as_tensor(q0, dtype=torch.float32, device=device)
            tT = torch.as_tensor(qT, dtype=torch.float32, device=device)
            s0, s_t, g0, g_t, _ = model.both_endpoints(t0, tT)
            return (s0.double().cpu().numpy(), s_t.double().cpu().numpy(),
                    g0.double().cpu().numpy(), g_t.double().cpu().numpy())
    return field


def validation_score(scenario: Scenario, model: TimeField, config: CNTFieldsConfig, queries, device: str,
                     tangential: bool) -> dict:
    """Success rate of the planning loop on ``queries`` (and, for the tangential planner,
    without the projection), judged by the validator."""
    field = model_field(model, device)
    out = {}
    modes = {"success": tangential} if not tangential else {"success": True, "success_plain": False}
    starts, goals = np.stack([q.start for q in queries]), np.stack([q.goal for q in queries])
    for key, tang in modes.items():
        res = bidirectional_descent(scenario, starts, goals, field, alpha=config.alpha, goal_radius=config.goal_radius,
                                    max_iterations=config.max_iterations, tangential=tang)
        ok = [validate(scenario, q, r.waypoints, r.claimed_solved).status == "success" for q, r in zip(queries, res)]
        out[key] = float(np.mean(ok))
    out.setdefault("success_plain", out["success"])
    return out


def train_model(scenario: Scenario, config: CNTFieldsConfig, *, device: str = "cpu", progress: bool = True,
                tangential: bool = True) -> dict:
    """Generate data and train; returns the checkpoint content (weights of the selected epoch)."""
    with training_threads(config):
        run = Training(scenario, config, device=device, tangential=tangential)
        run.advance(config.epochs, progress=progress)
        return run.content()


@contextlib.contextmanager
def training_threads(config: CNTFieldsConfig):
    """Torch's thread count and denormal flushing while training, restored afterwards."""
    torch.set_flush_denormal(True)   # denormals made late-training steps ~2.5x slower (probe)
    threads_before = torch.get_num_threads()
    torch.set_num_threads(config.threads)
    try:
        yield
    finally:
        torch.set_num_threads(threads_before)


class Training:
    """One training run and all of its state, so that it can stop after any epoch and resume —
    on another machine too: :meth:`save` writes the weights, optimiser, schedule, batch-sampler
    state, histories and the selected weights (``state.pt``) and, once, the training pairs
    (``data.npz``, float32 as the network sees them), so nothing is regenerated on resume
    (IK and compiled kernels need not round alike on another CPU).

    A resumed run continues the uninterrupted one step for step, except that the divergence
    guard's snapshot restarts at the resume point."""

    def __init__(self, scenario: Scenario, config: CNTFieldsConfig, *, device: str = "cpu", tangential: bool = True,
                 data: Dataset | None = None) -> None:
        self.scenario, self.config, self.device, self.tangential = scenario, config, device, tangential
        torch.manual_seed(config.seed)
        self.data = data if data is not None else generate(scenario, config, np.random.default_rng(config.seed))
        center, scale = normalisation(scenario)
        self.gen = torch.Generator().manual_seed(config.seed)
        self.model = TimeField(scenario.dim, config, center, scale, generator=self.gen).to(device)
        self.tensors = [torch.as_tensor(x, dtype=torch.float32, device=device)
                        for x in (self.data.starts, self.data.goals, self.data.speed_start, self.data.speed_goal)]
        self.probe = probe_data(scenario, config)
        self.val_queries = scenario.queries("train")[:config.n_val_queries]
        if not self.val_queries:
            raise CmpbenchError(f"{scenario.id} has no train-split queries to select the checkpoint on")
        self.opt = torch.optim.AdamW(self.model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
        self.loss = compiled_pair_loss() if config.compile_step else pair_loss
        decay = (config.lr_final / config.lr) ** (1 / max(config.epochs - 1, 1))
        self.sched = torch.optim.lr_scheduler.ExponentialLR(self.opt, gamma=decay)
        self.epoch, self.retries, self.seconds = 0, 0, 0.0
        self.history, self.validation = [], []
        self.previous = 1.0              # the previous epoch's mean loss (P-NTFields' normalisation)
        self.best, self.best_key = None, None
        self._snapshot()

    def _snapshot(self) -> None:
        self.snapshot = (copy.deepcopy(self.model.state_dict()), copy.deepcopy(self.opt.state_dict()))

    def advance(self, until_epoch: int, *, progress: bool = True) -> None:
        """Train epochs ``self.epoch … until_epoch − 1`` (at most the config's ``epochs``)."""
        from tqdm import tqdm

        config, scenario = self.config, self.scenario
        until_epoch = min(until_epoch, config.epochs)
        t0 = time.perf_counter() - self.seconds
        bar = tqdm(range(self.epoch, until_epoch), desc=f"train {config.speed_model} {scenario.id}", disable=not progress,
                   initial=self.epoch, total=config.epochs)
        for epoch in bar:
            beta = beta_schedule(epoch, config)
            losses = []
            for _ in range(config.batches_per_epoch):
                idx = torch.randint(len(self.data), (config.batch_size,), generator=self.gen).to(self.device)
                losses.append(train_step(self.model, self.opt, [t[idx] for t in self.tensors], beta,
                                         self.previous if config.loss_normalise else 1.0, loss=self.loss))
            value = float(np.mean(losses))
            recent = self.history[-50:]
            if not math.isfinite(value) or (len(recent) >= 10 and value > config.guard_jump * float(np.median(recent))):
                self.retries += 1
                if self.retries > config.guard_max_retries:
                    raise CmpbenchError(f"training diverged {self.retries} times on {scenario.id} (last loss {value:.3g}); "
                                        "lower lr or fourier_sigma in the config")
                self.model.load_state_dict(self.snapshot[0])
                self.opt.load_state_dict(self.snapshot[1])
                self.epoch = epoch + 1
                continue
            self.history.append(value)
            self.previous = max(value, 1e-6)
            self.sched.step()
            if epoch % config.snapshot_every == 0:
                self._snapshot()
            if (epoch + 1) % config.val_every == 0 or epoch == config.epochs - 1:
                score = validation_score(scenario, self.model, config, self.val_queries, self.device, self.tangential)
                self.validation.append({"epoch": epoch, "loss": value, "beta": beta, **score,
                                        "fit": fit_report(self.model, self.probe, self.device)})
                key = (score["success"], score["success_plain"], epoch)
                if self.best_key is None or key[:2] >= self.best_key[:2]:   # ties: the later, more trained epoch
                    self.best, self.best_key = copy.deepcopy(self.model.state_dict()), key
                bar.set_postfix(loss=f"{value:.3g}", val=f"{score['success']:.2f}/{score['success_plain']:.2f}")
                log.info("%s epoch %d loss %.4g val %s (%.0f s)", scenario.id, epoch, value, score, time.perf_counter() - t0)
            self.epoch = epoch + 1
        self.seconds = time.perf_counter() - t0

    def content(self) -> dict:
        """The checkpoint content: the selected weights (the last ones before any selection step)."""
        best = self.best if self.best is not None else self.model.state_dict()
        selected = self.best_key[2] if self.best_key is not None else self.epoch - 1
        return {"format": CHECKPOINT_FORMAT, "scenario": self.scenario.id, "dim": self.scenario.dim,
                "config": self.config.as_dict(), "state_dict": best, "selected_epoch": selected,
                "data_generation_s": self.data.seconds, "probe_data_s": self.probe.seconds, "training_s": self.seconds,
                "loss_history": self.history, "validation": self.validation, "guard_restores": self.retries,
                "validation_query_ids": [q.id for q in self.val_queries], "device": self.device,
                "threads": torch.get_num_threads(), "data_stats": self.data.stats,
                "cpu": platform.processor() or platform.machine(), "torch": str(torch.__version__),
                "n_parameters": self.model.n_parameters(), "n_pairs": len(self.data)}

    # ------------------------------------------------------------------ stop and resume
    def save(self, directory: Path) -> None:
        """``directory/state.pt`` (and ``data.npz`` if missing), each written atomically."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        data_file = directory / "data.npz"
        if not data_file.exists():
            d = self.data
            _atomic(data_file, lambda f: np.savez_compressed(
                f, starts=d.starts.astype(np.float32), goals=d.goals.astype(np.float32),
                speed_start=d.speed_start.astype(np.float32), speed_goal=d.speed_goal.astype(np.float32),
                seconds=np.float64(d.seconds), stats=np.array(json.dumps(d.stats))))
        state = {"format": CHECKPOINT_FORMAT, "scenario": self.scenario.id, "config": self.config.as_dict(),
                 "tangential": self.tangential, "epoch": self.epoch, "model": self.model.state_dict(),
                 "optimizer": self.opt.state_dict(), "scheduler": self.sched.state_dict(),
                 "generator": self.gen.get_state(), "history": self.history, "validation": self.validation,
                 "previous": self.previous, "retries": self.retries, "seconds": self.seconds, "best": self.best,
                 "best_key": self.best_key}
        _atomic(directory / "state.pt", lambda f: torch.save(state, f))

    @classmethod
    def resume(cls, scenario: Scenario, directory: Path, *, device: str = "cpu") -> "Training":
        """The run saved in ``directory`` by :meth:`save`, ready to :meth:`advance`."""
        directory = Path(directory)
        state = torch.load(directory / "state.pt", map_location=device, weights_only=False)
        if state["scenario"] != scenario.id:
            raise CmpbenchError(f"{directory} holds a training run of {state['scenario']}, not {scenario.id}")
        with np.load(directory / "data.npz") as f:
            data = Dataset(f["starts"], f["goals"], f["speed_start"], f["speed_goal"], float(f["seconds"]),
                           json.loads(str(f["stats"])))
        run = cls(scenario, CNTFieldsConfig.from_dict(state["config"]), device=device, tangential=state["tangential"],
                  data=data)
        run.model.load_state_dict(state["model"])
        run.opt.load_state_dict(state["optimizer"])
        run.sched.load_state_dict(state["scheduler"])
        run.gen.set_state(state["generator"])
        for name in ("epoch", "history", "validation", "previous", "retries", "seconds", "best", "best_key"):
            setattr(run, name, state[name])
        run._snapshot()
        return run


def _atomic(path: Path, write) -> None:
    """``write(file)`` to a temporary file beside ``path``, then rename it over ``path``: a kill
    leaves the old file or the new one, never half of one."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        write(f)
    os.replace(tmp, path)


def save_checkpoint(content: dict, path: Path) -> None:
    """``<id>.pt`` (weights + metadata), ``<id>.json`` (metadata) and ``<id>.png`` (loss curve)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(content, path)
    meta = {k: v for k, v in content.items() if k != "state_dict"}
    path.with_suffix(".json").write_text(json.dumps(meta, indent=1) + "\n")
    loss_figure(content, path.with_suffix(".png"))


def load_checkpoint(path: Path, retrain: str = "`cmpbench train cntfields`") -> dict:
    """The checkpoint's content (on CPU); a missing or corrupt file is an error naming ``retrain``."""
    content = read_checkpoint(path, retrain=retrain)
    if content.get("format") != CHECKPOINT_FORMAT:
        raise CmpbenchError(f"checkpoint {path.name} has format {content.get('format')}, expected {CHECKPOINT_FORMAT}")
    return content


def build_model(content: dict, device: str = "cpu") -> TimeField:
    config = CNTFieldsConfig.from_dict(content["config"])
    state = content["state_dict"]
    model = TimeField(content["dim"], config, state["center"], float(state["scale"]))
    model.load_state_dict(state)
    return model.to(device).eval()


def loss_figure(content: dict, file: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.semilogy(content["loss_history"], lw=0.8, label="loss (eq. 13)")
    probed = [v for v in content["validation"] if "fit" in v]
    if probed:
        ax.semilogy([v["epoch"] for v in probed], [v["fit"]["loss_beta1"] for v in probed], "x", c="C3", ms=4,
                    label="loss at β = 1, fresh samples")
    ax.set_xlabel("epoch")
    ax.set_ylabel("isotropic loss")
    ax2 = ax.twinx()
    val = content["validation"]
    ax2.plot([v["epoch"] for v in val], [v["success"] for v in val], "o-", c="C1", ms=3, label="val success")
    ax2.plot([v["epoch"] for v in val], [v["success_plain"] for v in val], "s--", c="C2", ms=3, label="val success, plain steps")
    ax2.axvline(content["selected_epoch"], c="grey", ls=":", lw=1)
    ax2.set_ylim(-0.05, 1.05)
    ax2.set_ylabel("train-query success")
    fig.legend(loc="upper right", fontsize=7)
    cfg = content["config"]
    ax.set_title(f"{cfg['speed_model']} on {content['scenario']}: data {content['data_generation_s']:.1f} s, "
                 f"training {content['training_s']:.0f} s", fontsize=9)
    fig.tight_layout()
    fig.savefig(file, dpi=90)
    plt.close(fig)
