"""The training loss against the loss at β = 1, for checkpoints trained with different β schedules.

The training loss is measured against the scheduled targets ``S*_β = 1 − β + β S*``, so it
rises while β ramps to 1 even when the fit to the final labels improves. Each checkpoint's JSON
(written by ``cmpbench train cntfields`` since the fit probe) also holds, at every selection
step, the loss against the β = 1 labels on fresh samples and the speed contrast
(:mod:`cmpbench.planners.cntfields.fit`); for an older checkpoint the probe of its stored
weights is computed here. This draws both, per checkpoint, on one axis.

    .venv/bin/python benchmarks/cntfields_beta_figure.py A.json B.json --label recipe "early ramp" --out F.png
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def final_probe(file: Path, meta: dict) -> dict:
    """For a checkpoint trained before the probe existed: the probe of its stored (selected) weights."""
    from cmpbench import make_scenario
    from cmpbench.planners.cntfields.config import CNTFieldsConfig
    from cmpbench.planners.cntfields.fit import fit_report, probe_data
    from cmpbench.planners.cntfields.training import build_model, load_checkpoint

    content = load_checkpoint(file.with_suffix(".pt"))
    probe = probe_data(make_scenario(meta["scenario"]), CNTFieldsConfig.from_dict(meta["config"]))
    return {"epoch": meta["selected_epoch"], "fit": fit_report(build_model(content), probe)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoints", type=Path, nargs="+", help="checkpoint .json files")
    ap.add_argument("--label", nargs="+", help="one legend label per checkpoint")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    labels = args.label or [p.stem for p in args.checkpoints]
    if len(labels) != len(args.checkpoints):
        raise SystemExit(f"give one --label per checkpoint ({len(args.checkpoints)}), got {len(labels)}")
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(7.5, 3.0))
    for i, (file, label) in enumerate(zip(args.checkpoints, labels)):
        meta = json.loads(file.read_text())
        probed = [v for v in meta["validation"] if "fit" in v] or [final_probe(file, meta)]
        history = [h / 2 for h in meta["loss_history"]]          # per endpoint, as the probe's
        ax.semilogy(history, c=f"C{i}", lw=0.7, alpha=0.6, label=f"{label}: training loss (scheduled β)")
        ax.semilogy([v["epoch"] for v in probed], [v["fit"]["loss_beta1"] for v in probed], "o-", c=f"C{i}", ms=3,
                    label=f"{label}: loss at β = 1, fresh samples")
        bx.plot([v["epoch"] for v in probed], [v["fit"]["contrast"] for v in probed], "o-", c=f"C{i}", ms=3, label=label)
        bx.axhline(probed[-1]["fit"]["label_contrast"], c="grey", ls=":", lw=0.8)
    ax.set_xlabel("epoch")
    ax.set_ylabel("isotropic loss per endpoint")
    ax.legend(fontsize=6)
    bx.set_xlabel("epoch")
    bx.set_ylabel("speed contrast (labels dotted)")
    bx.set_yscale("log")
    bx.legend(fontsize=6)
    fig.suptitle(f"C-NTFields on {meta['scenario']}", fontsize=9)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=100)


if __name__ == "__main__":
    main()
