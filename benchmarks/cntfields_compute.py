"""C-NTFields success against training compute (pair passes), on held-out train queries.

For each scenario, network and budget: train with the scenario's cpu recipe, only the number of
epochs changed to reach the budget (``pair passes = epochs × batches_per_epoch × batch_size``;
the β and learning-rate schedules stretch with the epochs, so every budget is a complete
recipe), select on the first ``n_val_queries`` train queries as ``cmpbench train`` does, then

* **held-out success**: the other train queries, one ``solve_batch``, every path judged by the
  validator (test queries are never touched);
* **the fit** on fresh samples (:mod:`cmpbench.planners.cntfields.fit`): the loss against the
  β = 1 labels, the median predicted speed where ``S* ≥ 0.95`` and where ``S* < 0.1``, and
  their contrast against the labels';
* data and training seconds.

Rows are appended (and flushed) to ``<out>/compute.csv``, one per run; a run already there is
skipped, so an interrupted sweep resumes. Runs go in order of expected cost, so a sweep cut
short still spans the cheap end of every curve. ``euclid-tangent`` (the same loop with no
learned field) is scored once per scenario on the same queries.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/cntfields_compute.py --scenario cup-v1 \\
        --runs cpu:3.75e5 cpu:1.5e6 wide:9.4e4
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import time
from pathlib import Path

import numpy as np
import torch

from cmpbench import Budget, make_planner, make_scenario, validate
from cmpbench.planners.cntfields import CNTFieldsPlanner
from cmpbench.planners.cntfields.config import CNTFieldsConfig, config_for
from cmpbench.planners.cntfields.fit import fit_report, probe_data
from cmpbench.planners.cntfields.training import build_model, load_checkpoint

#: The networks of the sweep: the default widths of the cpu recipe, and twice them (3.3× the
#: parameters on cup-v1); named in full, because a scenario's recipe may set its own.
NETWORKS = {"cpu": dict(width=64, head_width=64), "wide": dict(width=128, head_width=128)}
#: Relative cost per pair pass, to order the runs (measured: the wide step is ~2.5× the cpu one).
COST = {"cpu": 1.0, "wide": 2.5}
#: cpu: from a 16th of the committed cup-v1 recipe (1.5·10⁶ pair passes) to 4×, 1.8 decades;
#: wide: 1.5 decades, shifted down by its cost.
DEFAULT_RUNS = [f"cpu:{p:g}" for p in (9.4e4, 1.875e5, 3.75e5, 7.5e5, 1.5e6, 3e6, 6e6)] + \
    [f"wide:{p:g}" for p in (4.7e4, 9.4e4, 1.875e5, 3.75e5, 7.5e5, 1.5e6)]
FIELDS = ["scenario", "network", "variant", "n_parameters", "pair_passes", "epochs", "selected_epoch", "data_s", "training_s",
          "heldout", "heldout_success", "euclid_tangent_success", "loss_beta1", "speed_high", "speed_low",
          "contrast", "label_contrast", "final_train_loss", "checkpoint"]


def heldout_queries(scenario, checkpoint_ids: set[str]):
    return [q for q in scenario.queries("train") if q.id not in checkpoint_ids]


def success(scenario, planner, queries) -> float:
    results = planner.solve_batch(queries, Budget(time_s=10.0 * len(queries)))
    return float(np.mean([validate(scenario, q, r.waypoints, r.claimed_solved).status == "success"
                          for q, r in zip(queries, results)]))


def parse_run(text: str) -> tuple[str, float]:
    network, _, pairs = text.partition(":")
    if network not in NETWORKS or not pairs:
        raise SystemExit(f"bad run {text!r}: write NETWORK:PAIRS with NETWORK one of {', '.join(NETWORKS)}, e.g. cpu:1.5e6")
    return network, float(pairs)


def epochs_for(scenario_id: str, network: str, pairs: float) -> tuple[int, int]:
    """Epochs of the run closest to ``pairs`` pair passes (at least 10), and pairs per epoch."""
    base = config_for(scenario_id, "cntfields", **NETWORKS[network])
    per_epoch = base.batch_size * base.batches_per_epoch
    return max(10, int(round(pairs / per_epoch))), per_epoch


def parse_overrides(items: list[str]) -> dict:
    """``name=value`` config overrides (values as JSON: numbers, true/false, strings in quotes)."""
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"bad --set {item!r}: write NAME=VALUE, e.g. beta_ramp_end=0.3")
        out[name] = json.loads(value)
    return out


def variant_name(overrides: dict) -> str:
    return ";".join(f"{k}={v}" for k, v in sorted(overrides.items())) or "recipe"


def run_one(scenario_id: str, network: str, pairs: float, out: Path, threads: int, overrides: dict) -> dict:
    epochs, per_epoch = epochs_for(scenario_id, network, pairs)
    settings = NETWORKS[network] | overrides
    base = config_for(scenario_id, "cntfields", **settings)
    variant = variant_name(overrides)
    tag = "" if not overrides else "-" + "-".join(f"{k}{v}" for k, v in sorted(overrides.items()))
    ckpt = out / f"{scenario_id}-{network}-{epochs * per_epoch:.0f}{tag}.pt"
    CNTFieldsPlanner.train(scenario_id, out=ckpt, epochs=epochs, val_every=max(5, epochs // 5), threads=threads,
                           progress=True, **settings)
    content = load_checkpoint(ckpt)
    scenario = make_scenario(scenario_id)
    planner = make_planner("cntfields", checkpoint=str(ckpt))
    planner.setup(scenario, seed=0)
    queries = heldout_queries(scenario, planner.training_query_ids())
    fit = fit_report(build_model(content), probe_data(scenario, base))
    return {"scenario": scenario_id, "network": network, "variant": variant, "n_parameters": content["n_parameters"],
            "pair_passes": epochs * per_epoch, "epochs": epochs, "selected_epoch": content["selected_epoch"],
            "data_s": round(content["data_generation_s"], 1), "training_s": round(content["training_s"], 1),
            "heldout": len(queries), "heldout_success": success(scenario, planner, queries),
            "loss_beta1": fit["loss_beta1"], "speed_high": fit.get("speed_high"), "speed_low": fit.get("speed_low"),
            "contrast": fit.get("contrast"), "label_contrast": fit.get("label_contrast"),
            "final_train_loss": content["loss_history"][-1], "checkpoint": ckpt.name}


def committed_row(scenario_id: str) -> dict:
    """The committed checkpoint (the scenario's recipe, trained by ``cmpbench train``) scored as a
    run of the sweep: the recipe's own budget, with the selection steps it was trained with."""
    ckpt = CNTFieldsPlanner.checkpoint_path(scenario_id)
    content = load_checkpoint(ckpt)
    config = CNTFieldsConfig.from_dict(content["config"])
    scenario = make_scenario(scenario_id)
    planner = make_planner("cntfields")
    planner.setup(scenario, seed=0)
    queries = heldout_queries(scenario, planner.training_query_ids())
    fit = fit_report(build_model(content), probe_data(scenario, config))
    widths = {k: config.as_dict()[k] for k in ("width", "head_width")}
    network = next((name for name, w in NETWORKS.items() if w == widths), str(widths))
    return {"scenario": scenario_id, "network": network, "variant": "committed", "n_parameters": content["n_parameters"],
            "pair_passes": config.epochs * config.batch_size * config.batches_per_epoch, "epochs": config.epochs,
            "selected_epoch": content["selected_epoch"], "data_s": round(content["data_generation_s"], 1),
            "training_s": round(content["training_s"], 1), "heldout": len(queries),
            "heldout_success": success(scenario, planner, queries), "loss_beta1": fit["loss_beta1"],
            "speed_high": fit.get("speed_high"), "speed_low": fit.get("speed_low"), "contrast": fit.get("contrast"),
            "label_contrast": fit.get("label_contrast"), "final_train_loss": content["loss_history"][-1],
            "checkpoint": f"committed {ckpt.name}"}


def euclid_tangent(scenario_id: str, checkpoint_ids: set[str]) -> float:
    scenario = make_scenario(scenario_id)
    planner = make_planner("euclid-tangent")
    planner.setup(scenario, seed=0)
    return success(scenario, planner, heldout_queries(scenario, checkpoint_ids))


def append_row(table: Path, row: dict) -> None:
    new = not table.exists()
    with table.open("a", newline="") as fh:
        writer = csv.DictWriter(fh, FIELDS)
        if new:
            writer.writeheader()
        writer.writerow(row)
        fh.flush()
        os.fsync(fh.fileno())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", nargs="+", default=["cup-v1", "geometric-obstacles-v1"])
    ap.add_argument("--runs", nargs="+", default=DEFAULT_RUNS, metavar="NETWORK:PAIRS",
                    help=f"network ({', '.join(NETWORKS)}) and pair-pass budget of each run")
    ap.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE",
                    help="config overrides of every run (a variant of the recipe), e.g. beta_ramp_end=0.3")
    ap.add_argument("--committed", action="store_true",
                    help="instead of training, score each scenario's committed checkpoint as a row")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path("build/cntfields_compute"))
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    args.out.mkdir(parents=True, exist_ok=True)
    table = args.out / "compute.csv"
    done = set()
    if table.exists():
        with table.open() as fh:
            done = {(r["scenario"], r["network"], r.get("variant") or "recipe", float(r["pair_passes"]))
                    for r in csv.DictReader(fh)}
    overrides = parse_overrides(args.set)
    variant = variant_name(overrides)
    runs = sorted(((s, *parse_run(r)) for s in args.scenario for r in args.runs),
                  key=lambda r: (COST[r[1]] * r[2], r[0]))
    baselines: dict[str, float] = {}
    if args.committed:
        for scenario_id in args.scenario:
            row = committed_row(scenario_id)
            ids = set(json.loads(CNTFieldsPlanner.checkpoint_path(scenario_id).with_suffix(".json").read_text())
                      ["validation_query_ids"])
            row["euclid_tangent_success"] = euclid_tangent(scenario_id, ids)
            append_row(table, row)
        return
    for scenario_id, network, pairs in runs:
        epochs, per_epoch = epochs_for(scenario_id, network, pairs)
        if (scenario_id, network, variant, float(epochs * per_epoch)) in done:
            continue
        t0 = time.perf_counter()
        row = run_one(scenario_id, network, pairs, args.out, args.threads, overrides)
        if scenario_id not in baselines:
            ids = set(json.loads((args.out / row["checkpoint"]).with_suffix(".json").read_text())["validation_query_ids"])
            baselines[scenario_id] = euclid_tangent(scenario_id, ids)
        row["euclid_tangent_success"] = baselines[scenario_id]
        append_row(table, row)
        print(f"{scenario_id} {network} {row['pair_passes']:.3g} pairs: held-out {row['heldout_success']:.2f} "
              f"(euclid-tangent {row['euclid_tangent_success']:.2f}), contrast {row['contrast']}, "
              f"{time.perf_counter() - t0:.0f} s", flush=True)


if __name__ == "__main__":
    main()
