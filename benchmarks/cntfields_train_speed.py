"""Pairs per second of one C-NTFields training step: before the training-speed rewrite, after it
(eager), and after it through ``torch.compile`` (``compile_step``, the default).

One step is what ``cmpbench train cntfields`` runs per batch: forward pass with the field's
exact input derivatives, the isotropic loss (paper eq. 13), backward pass and AdamW step. It
runs on the committed cpu network config of cup-v1 (49 729 parameters) and on real cup-v1
training data (``data.generate`` with the committed config, cached under ``build/`` because
the arm's IK sampling and pybullet labels take minutes).

"before" is the model and step of the baseline commit (``--baseline``, read with ``git show``
so that the old code is not kept in the package); "eager" is the working tree's
:func:`training.train_step` and "compiled" the same with :func:`training.compiled_pair_loss`
(compiled once per batch size before timing; the compile seconds are printed, and the compiled
loss is checked against the eager one on the same weights). All start from the same weights.
For every thread count and batch size they alternate ``--repeat`` times (so that load from
other processes hits all alike), each measurement the mean of ``--steps`` steps after one
warm-up step; printed are the medians and the median of the per-repeat ratios to "before".

    .venv/bin/python benchmarks/cntfields_train_speed.py [--batch 1000 4000 10000] [--threads 1 2]
"""
from __future__ import annotations

import argparse
import copy
import functools
import importlib.util
import math
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

from cmpbench import make_scenario
from cmpbench.planners.cntfields.config import config_for
from cmpbench.planners.cntfields.data import generate
from cmpbench.planners.cntfields.model import TimeField
from cmpbench.planners.cntfields.training import (TRAIN_CHUNK, compiled_pair_loss, isotropic_loss, normalisation,
                                                  pair_loss, train_step)

ROOT = Path(__file__).resolve().parents[1]
BASELINE = "467b773"   # the last commit before the rewrite


def cached_data(scenario_id: str, config) -> list[torch.Tensor]:
    file = ROOT / "build" / "cntfields_train_speed" / f"{scenario_id}-data.npz"
    if not file.exists():
        print(f"generating {scenario_id} training data (cached in {file.relative_to(ROOT)})", flush=True)
        d = generate(make_scenario(scenario_id), config, np.random.default_rng(config.seed))
        file.parent.mkdir(parents=True, exist_ok=True)
        np.savez(file, starts=d.starts, goals=d.goals, speed_start=d.speed_start, speed_goal=d.speed_goal)
    z = np.load(file)
    return [torch.as_tensor(z[k], dtype=torch.float32) for k in ("starts", "goals", "speed_start", "speed_goal")]


def baseline_model_class(commit: str):
    """``TimeField`` as it was at ``commit``."""
    source = subprocess.run(["git", "show", f"{commit}:planners/cntfields/model.py"], cwd=ROOT, check=True,
                            capture_output=True, text=True).stdout
    spec = importlib.util.spec_from_loader("cntfields_model_baseline", loader=None)
    module = importlib.util.module_from_spec(spec)
    exec(compile(source, f"{commit}:model.py", "exec"), module.__dict__)
    return module.TimeField


def baseline_step(model, opt, batch, beta: float, divisor: float = 1.0) -> float:
    """The training step of the baseline commit (one pass over the whole batch)."""
    q0, q_t, s0_star, st_star = batch
    s0, s_t, _, _, _ = model.both_endpoints(q0, q_t)
    loss = (isotropic_loss(s0, 1 - beta + beta * s0_star) + isotropic_loss(s_t, 1 - beta + beta * st_star)).mean()
    opt.zero_grad(set_to_none=True)
    (loss / divisor).backward()
    opt.step()
    return loss.item()


def pairs_per_second(step, model, opt, tensors, batch: int, steps: int, gen: torch.Generator) -> float:
    def one():
        idx = torch.randint(len(tensors[0]), (batch,), generator=gen)
        step(model, opt, [t[idx] for t in tensors], 0.75)
    one()   # warm-up
    t0 = time.perf_counter()
    for _ in range(steps):
        one()
    return batch * steps / (time.perf_counter() - t0)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="cup-v1")
    ap.add_argument("--batch", type=int, nargs="+", default=[1000, 4000, 10000])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--baseline", default=BASELINE)
    args = ap.parse_args(argv)

    torch.set_flush_denormal(True)   # as train_model
    config = config_for(args.scenario, "cntfields")
    tensors = cached_data(args.scenario, config)
    center, scale = normalisation(make_scenario(args.scenario))
    eager = TimeField(tensors[0].shape[1], config, center, scale, generator=torch.Generator().manual_seed(0))
    old = baseline_model_class(args.baseline)(tensors[0].shape[1], config, center, scale)
    old.load_state_dict(eager.state_dict())
    fused = copy.deepcopy(eager)
    compiled = compiled_pair_loss()
    impls = {"before": (baseline_step, old), "eager": (train_step, eager),
             "compiled": (functools.partial(train_step, loss=compiled), fused)}
    opts = {k: torch.optim.AdamW(m.parameters(), lr=config.lr, weight_decay=config.weight_decay)
            for k, (_, m) in impls.items()}
    print(f"{args.scenario}: {eager.n_parameters()} parameters, {len(tensors[0])} pairs; baseline {args.baseline}; "
          f"{args.repeat} repeats x {args.steps} steps", flush=True)
    for threads in args.threads:
        torch.set_num_threads(threads)
        for batch in args.batch:
            chunk = [t[:min(batch, TRAIN_CHUNK)] for t in tensors]
            t0 = time.perf_counter()
            got = compiled(fused, chunk[0], chunk[1], chunk[2], chunk[3]).item()
            want = pair_loss(fused, chunk[0], chunk[1], chunk[2], chunk[3]).item()
            if not math.isclose(got, want, rel_tol=1e-4):
                raise SystemExit(f"compiled loss {got} differs from the eager {want}")
            print(f"threads {threads}, batch {batch}: compiled in {time.perf_counter() - t0:.0f} s "
                  f"(loss {got:.6g}, eager {want:.6g})", flush=True)
            rates = {k: [] for k in impls}
            for r in range(args.repeat):
                for name in (list(impls) if r % 2 == 0 else list(impls)[::-1]):
                    step, model = impls[name]
                    rates[name].append(pairs_per_second(step, model, opts[name], tensors, batch, args.steps,
                                                        torch.Generator().manual_seed(r)))
            cells = [f"{statistics.median(rates[k]):.0f}" for k in impls]
            ratios = [f"{statistics.median(a / b for a, b in zip(rates[k], rates['before'])):.2f}"
                      for k in ("eager", "compiled")]
            print(f"threads {threads} batch {batch:5d}  pairs/s before / eager / compiled: {' / '.join(cells)}  "
                  f"ratio to before: eager {ratios[0]}, compiled {ratios[1]}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
