"""The fit probe (planners/cntfields/fit.py) and the report's cntfields_compute section."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import torch

from cmpbench.planners.cntfields.data import Dataset
from cmpbench.planners.cntfields.fit import fit_report
from cmpbench.report.cntfields_compute import contrast_trend, write_cntfields_compute


class _Echo:
    """A "model" whose predicted speed is a fixed function of the label it is asked about."""

    def __init__(self, data: Dataset, scale=lambda s: s) -> None:
        self.lookup = {tuple(q): scale(s) for q, s in zip(np.concatenate([data.starts, data.goals]),
                                                          np.concatenate([data.speed_start, data.speed_goal]))}

    def both_endpoints(self, q0, q_t):
        s0 = torch.tensor([self.lookup[tuple(q)] for q in q0.double().numpy()])
        s_t = torch.tensor([self.lookup[tuple(q)] for q in q_t.double().numpy()])
        return s0, s_t, None, None, None


def _data(n=50) -> Dataset:
    rng = np.random.default_rng(0)
    starts, goals = rng.integers(0, 10**6, size=(n, 3)).astype(np.float32), rng.integers(0, 10**6, size=(n, 3)).astype(np.float32)
    speed = np.where(np.arange(2 * n) % 2 == 0, 1.0, 0.05)
    return Dataset(starts.astype(np.float64), goals.astype(np.float64), speed[:n], speed[n:], 0.0)


def test_a_perfect_field_has_zero_loss_and_the_labels_contrast():
    data = _data()
    report = fit_report(_Echo(data), data, chunk=7)       # chunks that do not divide the data
    assert report["loss_beta1"] == pytest.approx(0.0, abs=1e-12)
    assert report["contrast"] == pytest.approx(20.0) == report["label_contrast"]


def test_a_flat_field_has_contrast_one_and_the_isotropic_loss():
    data = _data()
    report = fit_report(_Echo(data, scale=lambda s: 0.5), data)
    assert report["contrast"] == pytest.approx(1.0)
    # half the endpoints at S* = 1 (loss 1/0.5 + 0.5 - 2 = 0.5), half at 0.05 (0.1 + 10 - 2 = 8.1)
    assert report["loss_beta1"] == pytest.approx((0.5 + 8.1) / 2)


def test_contrast_trend_recovers_a_power_law():
    pairs = np.array([1e5, 2e5, 4e5, 8e5, 1.6e6])
    rows = pd.DataFrame({"pair_passes": pairs, "contrast": 2.0 * (pairs / 1e5) ** 0.25, "label_contrast": 20.0})
    k, reach = contrast_trend(rows)
    assert k == pytest.approx(0.25)
    assert reach == pytest.approx(1e5 * 10 ** 4)          # 2 · x^0.25 = 20  ⇔  x = 10⁴ · 10⁵
    flat = rows.assign(contrast=1.5)
    assert contrast_trend(flat)[1] == math.inf


def test_the_section_writes_its_table_and_figure_and_is_empty_without_data(tmp_path):
    assert write_cntfields_compute(tmp_path, pd.DataFrame(), tmp_path, table=tmp_path / "absent.csv") == []
    rows = [dict(scenario="cup-v1", network="cpu", variant="recipe", n_parameters=49729, pair_passes=p, epochs=p // 1000,
                 selected_epoch=p // 1000 - 1, data_s=20.0, training_s=p / 4000, heldout=170, heldout_success=s,
                 euclid_tangent_success=0.0, loss_beta1=0.9, speed_high=0.6, speed_low=0.6 / c, contrast=c,
                 label_contrast=20.0, final_train_loss=1.0, checkpoint="x.pt")
            for p, s, c in ((94000, 0.0, 1.1), (375000, 0.0, 1.3), (1500000, 0.0, 2.7))]
    pd.DataFrame(rows).to_csv(tmp_path / "compute.csv", index=False)
    written = write_cntfields_compute(tmp_path, pd.DataFrame(), tmp_path, table=tmp_path / "compute.csv",
                                      long_runs=tmp_path / "no-long-runs")
    text = (tmp_path / "cntfields_compute.md").read_text()
    assert "0/170" in text and "2.70 (20)" in text and "(pair passes)^" in text and "long run" not in text.split("\n", 3)[3]
    assert (tmp_path / "figures" / "cntfields_compute.png").exists() and len(written) == 2    # the table, the PNG
    # a long run's milestones join the table as their own curve, with its own contrast trend
    (tmp_path / "long" / "cup-v1").mkdir(parents=True)
    pd.DataFrame([dict(scenario="cup-v1", pair_passes=p, n_parameters=164993, heldout=170, heldout_success_current=0.0,
                       contrast=c, label_contrast=20.0, loss_beta1=0.5, training_s=p / 1000)
                  for p, c in ((1.25e6, 1.6), (2.5e6, 2.0), (5e6, 3.9))]).to_csv(
        tmp_path / "long" / "cup-v1" / "milestones.csv", index=False)
    write_cntfields_compute(tmp_path, pd.DataFrame(), tmp_path, table=tmp_path / "compute.csv", long_runs=tmp_path / "long")
    text = (tmp_path / "cntfields_compute.md").read_text()
    assert "| cup-v1 | wide, long run (164,993 parameters) | 5e+06 | 0/170 | 0/170 | 3.90 (20) |" in text
    assert "cup-v1, wide, long run (success still at the null baseline's)" in text
