"""One long, resumable C-NTFields training run, measured at every doubling of its compute.

The compute sweep (``benchmarks/cntfields_compute.py``) trains a complete recipe per budget; on
cup-v1 its trend asked for ~2·10⁷ pair passes and more training configurations than the
recipe's 2000. This trains one run to ``--pairs`` pair passes, saves the whole run every
``--save-every`` epochs (:class:`Training.save`: resumable after a kill, on another machine
too) and, at ``--pairs``/16, /8, /4, /2 and the end, records a row in
``<run dir>/milestones.csv``:

* held-out success of the *current* weights and of the weights selected so far (the train
  queries after the first ``n_val_queries``, which selection uses; test queries are never
  touched), every path judged by the validator;
* the fit probe of the last selection step (fresh samples, β = 1): loss, median speeds on the
  free manifold and near obstacles, and their contrast against the labels';
* epoch, β, learning rate, training loss and seconds.

At the end the selected weights are written as ``<run dir>/checkpoint.pt`` (a checkpoint that
``cntfields`` loads with ``checkpoint=...``). Rerunning the same command resumes where the
saved state stopped; a milestone already in the table is not measured again.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/cntfields_long.py --scenario cup-v1 \\
        --pairs 2e7 --set width=128 head_width=128 n_samples=10000 n_pairs=100000 \\
        beta_flat=0.05 beta_ramp_end=0.3
"""
from __future__ import annotations

import argparse
import csv
import os
import time
from pathlib import Path

import numpy as np
import torch

from cmpbench import make_scenario
from cmpbench.planners.cntfields.config import config_for
from cmpbench.planners.cntfields.training import (Training, beta_schedule, build_model, save_checkpoint,
                                                 training_threads, validation_score)
from cntfields_compute import parse_overrides   # the sweep's --set syntax (this folder is on sys.path)

ROOT = Path(__file__).resolve().parent.parent
FIELDS = ["scenario", "pair_passes", "epoch", "beta", "lr", "train_loss", "validation_success", "heldout",
          "heldout_success_current", "heldout_success_selected", "selected_epoch", "loss_beta1", "speed_high",
          "speed_low", "contrast", "label_contrast", "data_s", "training_s", "n_parameters", "n_samples", "n_pairs"]
#: Milestones: the run's total divided by these (each a doubling of the one before).
DIVISORS = (16, 8, 4, 2, 1)


def heldout_success(run: Training, state_dict) -> tuple[int, float]:
    queries = run.scenario.queries("train")[run.config.n_val_queries:]
    model = build_model({**run.content(), "state_dict": state_dict})
    score = validation_score(run.scenario, model, run.config, queries, "cpu", tangential=True)
    return len(queries), score["success"]


def milestone_row(run: Training) -> dict:
    cfg = run.config
    last = run.validation[-1]
    n, current = heldout_success(run, run.model.state_dict())
    selected = current if run.best_key[2] == run.epoch - 1 else heldout_success(run, run.best)[1]
    fit = last["fit"]
    per_epoch = cfg.batch_size * cfg.batches_per_epoch
    return {"scenario": run.scenario.id, "pair_passes": run.epoch * per_epoch, "epoch": run.epoch,
            "beta": beta_schedule(run.epoch - 1, cfg), "lr": run.opt.param_groups[0]["lr"],
            "train_loss": run.history[-1], "validation_success": last["success"], "heldout": n,
            "heldout_success_current": current, "heldout_success_selected": selected,
            "selected_epoch": run.best_key[2], "loss_beta1": fit["loss_beta1"], "speed_high": fit.get("speed_high"),
            "speed_low": fit.get("speed_low"), "contrast": fit.get("contrast"), "label_contrast": fit.get("label_contrast"),
            "data_s": round(run.data.seconds, 1), "training_s": round(run.seconds, 1),
            "n_parameters": run.model.n_parameters(), "n_samples": cfg.n_samples, "n_pairs": len(run.data)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--pairs", type=float, default=2e7, help="pair passes of the whole run")
    ap.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE", help="config overrides of the recipe")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (1 where other jobs share the CPU)")
    ap.add_argument("--save-every", type=int, default=250, help="epochs between saves of the run's state")
    ap.add_argument("--out", type=Path, help="run directory (default planners/cntfields/long_run/<scenario>)")
    args = ap.parse_args()
    out = args.out or ROOT / "planners" / "cntfields" / "long_run" / args.scenario
    scenario = make_scenario(args.scenario)
    base = config_for(args.scenario, "cntfields", **parse_overrides(args.set))
    per_epoch = base.batch_size * base.batches_per_epoch
    epochs = int(round(args.pairs / per_epoch))
    config = base.replace(epochs=epochs, val_every=max(1, epochs // DIVISORS[0]), threads=args.threads)
    with training_threads(config):
        if (out / "state.pt").exists():
            run = Training.resume(scenario, out)
            if run.config != config:
                raise SystemExit(f"{out} holds a run with another config; give the same --pairs/--set or another --out")
            print(f"resuming {args.scenario} at epoch {run.epoch} of {epochs}", flush=True)
        else:
            run = Training(scenario, config)
            run.save(out)
        table = out / "milestones.csv"
        done = set()
        if table.exists():
            with table.open() as f:
                done = {int(r["epoch"]) for r in csv.DictReader(f)}
        for divisor in DIVISORS:
            target = epochs // divisor
            while run.epoch < target:          # saved every --save-every epochs: a kill loses little
                run.advance(min(target, run.epoch + args.save_every))
                run.save(out)
            if target in done or run.epoch != target:
                continue
            t0 = time.perf_counter()
            row = milestone_row(run)
            new = not table.exists()
            with table.open("a", newline="") as f:
                writer = csv.DictWriter(f, FIELDS)
                if new:
                    writer.writeheader()
                writer.writerow(row)
                f.flush()
                os.fsync(f.fileno())
            print(f"{args.scenario} {row['pair_passes']:.3g} pair passes: held-out {row['heldout_success_current']:.3f} "
                  f"(selected {row['heldout_success_selected']:.3f}), contrast {row['contrast']:.3g}, "
                  f"loss {row['loss_beta1']:.3g} ({time.perf_counter() - t0:.0f} s to measure)", flush=True)
        content = run.content()
        content["planner"] = "cntfields"
        save_checkpoint(content, out / "checkpoint.pt")
        print(f"wrote {out / 'checkpoint.pt'}", flush=True)


if __name__ == "__main__":
    torch.set_flush_denormal(True)
    main()
