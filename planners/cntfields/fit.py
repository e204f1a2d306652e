"""How well a trained field fits the speed labels, on samples training never saw.

The training loss cannot answer that: it is measured against the *scheduled* targets
``S*_β = 1 − β + β S*``, which change with β, so its rise while β goes from ½ to 1 mixes a
harder target with a worse fit. The probe holds the target fixed at β = 1 (the labels the
planner needs) on a fresh data set drawn with another seed (:func:`probe_data`), and reports

* ``loss_beta1``: the mean isotropic loss (paper eq. 13) against ``S*``;
* ``speed_high`` / ``speed_low``: the median predicted ``S`` where ``S* ≥ 0.95`` (free manifold)
  and where ``S* < 0.1`` (within ε of an obstacle, or off the manifold);
* ``contrast``: their ratio, against ``label_contrast``, the same ratio of the labels (a field
  that cannot slow down near the obstacles plans straight through them).
"""
from __future__ import annotations

import numpy as np
import torch

from cmpbench.planners.cntfields.config import CNTFieldsConfig
from cmpbench.planners.cntfields.data import Dataset, generate

#: A high label: the free manifold; a low one: near an obstacle or off the manifold.
HIGH, LOW = 0.95, 0.1
#: The probe seed is the training seed plus this offset, so its samples are not the training's.
PROBE_SEED_OFFSET = 7919


def probe_data(scenario, config: CNTFieldsConfig) -> Dataset:
    """A fresh data set with the training's recipe at a tenth of its samples (at least 200, at
    most the recipe's) and up to 4000 pairs, drawn from ``seed + PROBE_SEED_OFFSET``."""
    small = config.replace(n_samples=min(config.n_samples, max(200, config.n_samples // 10)),
                           n_pairs=min(4000, config.n_pairs), crossing_fraction=0.0)
    return generate(scenario, small, np.random.default_rng(config.seed + PROBE_SEED_OFFSET))


def isotropic_loss(speed: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """``S*/S + S/S* − 2`` per endpoint (≥ 0, zero iff ``S = S*``)."""
    return target / speed + speed / target - 2


def fit_report(model, data: Dataset, device: str = "cpu", chunk: int = 2000) -> dict:
    """The probe's numbers (module docstring) for ``model`` on ``data``."""
    starts, goals = [], []
    with torch.no_grad():
        for lo in range(0, len(data), chunk):
            q0, q_t = (torch.as_tensor(x[lo:lo + chunk], dtype=torch.float32, device=device)
                       for x in (data.starts, data.goals))
            s0, s_t, *_ = model.both_endpoints(q0, q_t)
            starts.append(s0)
            goals.append(s_t)
    speed = torch.cat(starts + goals).double().cpu().numpy()
    label = np.concatenate([data.speed_start, data.speed_goal])
    loss = isotropic_loss(torch.as_tensor(speed), torch.as_tensor(label)).mean().item()
    high, low = label >= HIGH, label < LOW
    out = {"loss_beta1": float(loss), "n_endpoints": int(len(label)), "share_low": float(low.mean())}
    if high.any() and low.any():
        s_high, s_low = float(np.median(speed[high])), float(np.median(speed[low]))
        out.update(speed_high=s_high, speed_low=s_low, contrast=s_high / s_low,
                   label_contrast=float(np.median(label[high]) / np.median(label[low])))
    return out
