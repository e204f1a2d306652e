"""Figures (PNG and PDF): time distributions, success rate versus time budget, scenario renders."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from cmpbench.report.tables import EXCLUDED  # noqa: E402


def reproducible_metadata(file) -> dict:
    """No creation date in PDFs, so regenerating a report does not change unchanged figures."""
    return {"CreationDate": None} if str(file).endswith(".pdf") else {}


def save(fig, stem: Path) -> list[Path]:
    """Write ``stem.png`` and ``stem.pdf``; returns both paths."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = [stem.with_suffix(".png"), stem.with_suffix(".pdf")]
    for p in paths:
        fig.savefig(p, dpi=150, bbox_inches="tight", metadata=reproducible_metadata(p))
    plt.close(fig)
    return paths


def time_distributions(runs: pd.DataFrame, scenario: str, stem: Path) -> list[Path]:
    """Planning time of every attempted run per planner, log scale; failures in grey."""
    cell = runs[(runs["scenario"] == scenario) & ~runs["status"].isin(EXCLUDED) & runs["time_s"].notna()]
    configs = list(dict.fromkeys(cell["config"]))
    fig, ax = plt.subplots(figsize=(max(4.0, 1.2 * len(configs) + 2), 3.2))
    rng = np.random.default_rng(0)
    for i, cfg in enumerate(configs):
        rows = cell[cell["config"] == cfg]
        ok = rows["status"] == "success"
        jitter = rng.uniform(-0.18, 0.18, len(rows))
        ax.scatter(i + jitter[~ok.to_numpy()], rows.loc[~ok, "time_s"], s=9, c="0.6", label="failed" if i == 0 else None)
        ax.scatter(i + jitter[ok.to_numpy()], rows.loc[ok, "time_s"], s=9, c="C0", label="success" if i == 0 else None)
        if ok.any():
            ax.hlines(rows.loc[ok, "time_s"].median(), i - 0.3, i + 0.3, colors="C3", lw=2)
    ax.set_yscale("log")
    ax.set_xticks(range(len(configs)), configs, rotation=20, ha="right", fontsize=8)
    ax.set_ylabel("planning time (s)")
    ax.set_title(f"{scenario}: time per query (red: median of successes)", fontsize=9)
    ax.legend(fontsize=7, loc="best")
    ax.grid(True, which="both", axis="y", alpha=0.3)
    return save(fig, stem)


def success_vs_budget(runs: pd.DataFrame, scenario: str, stem: Path) -> list[Path]:
    """Fraction of attempted runs solved within each time budget t (an anytime profile)."""
    cell = runs[(runs["scenario"] == scenario) & ~runs["status"].isin(EXCLUDED)]
    fig, ax = plt.subplots(figsize=(4.8, 3.2))
    times = cell.loc[cell["status"] == "success", "time_s"]
    lo = max(1e-4, float(times.min()) / 2) if len(times) else 1e-3
    hi = float(cell["budget_s"].max()) if len(cell) else 1.0
    grid = np.logspace(np.log10(lo), np.log10(max(hi, lo * 10)), 200)
    for cfg, rows in cell.groupby("config", sort=False):
        solved = np.sort(rows.loc[rows["status"] == "success", "time_s"].to_numpy(dtype=float))
        ax.step(grid, 100 * np.searchsorted(solved, grid, side="right") / max(1, len(rows)), where="post", label=cfg)
    ax.set_xscale("log")
    ax.set_ylim(0, 102)
    ax.set_xlabel("time budget (s)")
    ax.set_ylabel("success rate (%)")
    ax.set_title(f"{scenario}: success rate vs. budget", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    return save(fig, stem)


def draw_paths_3d(ax, paths: list[np.ndarray], labels: list[str] | None = None, *, axes=(0, 1, 2),
                  first_color: int = 0) -> None:
    """Paths as lines with a dot at the start and a star at the goal; ``axes`` reorders the
    coordinates for drawing (matplotlib's vertical axis is its third)."""
    for k, path in enumerate(paths):
        w, color = np.asarray(path, float)[:, list(axes)], f"C{(k + first_color) % 10}"
        ax.plot(*w.T, lw=1.8, color=color, label=labels[k] if labels else None)
        ax.scatter(*w[0], color=color, marker="o", s=18)
        ax.scatter(*w[-1], color=color, marker="*", s=40)


def finish_3d(fig, ax, file, *, title: str | None = None, legend: bool = False) -> None:
    """Cubic box, legend and title, then write ``file`` and close the figure."""
    ax.set_box_aspect((1, 1, 1))
    if legend:
        ax.legend(fontsize=7, loc="upper left")
    if title:
        ax.set_title(title, fontsize=9)
    Path(file).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(file, dpi=150, bbox_inches="tight", metadata=reproducible_metadata(file))
    plt.close(fig)


def render_point_scenario(scenario, paths: list[np.ndarray], file, *, title: str | None = None,
                          labels: list[str] | None = None, n_samples: int = 3000) -> None:
    """Default picture of a 3-D point scenario: manifold samples as a light cloud and the paths."""
    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(projection="3d")
    cloud = scenario.sample_on_manifold(n_samples, np.random.default_rng(0))
    ax.scatter(*cloud.T, s=1, c="0.75", alpha=0.4, depthshade=False)
    draw_paths_3d(ax, paths, labels)
    finish_3d(fig, ax, file, title=title or scenario.id, legend=bool(labels))
