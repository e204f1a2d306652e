"""Figures: time distributions, the ECDF of solve time, scenario renders.

Sized for a paper column (about 3.4 in wide) with legends outside the data; written without
a date, so that an unchanged figure regenerates byte for byte. A report's figures are PNG, each
with an adaptive palette (:func:`compact_png`): that is what the HTML page shows and what a
republish commits. Vector PDFs for a paper are written beside them on request
(``cmpbench report DIR --pdf``, which sets :data:`FIGURE_FORMATS` for the report's sections)."""
from __future__ import annotations

import contextvars
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Path3DCollection  # noqa: E402

from cmpbench.report.tables import EXCLUDED  # noqa: E402


def reproducible_metadata(file) -> dict:
    """No creation date in PDFs, so regenerating a report does not change unchanged figures."""
    return {"CreationDate": None} if str(file).endswith(".pdf") else {}


#: The file formats the report's figures are written in: PNG, and PDF too inside
#: ``cmpbench report --pdf`` (``write_report(..., pdf=True)``).
FIGURE_FORMATS: contextvars.ContextVar[tuple[str, ...]] = contextvars.ContextVar("FIGURE_FORMATS", default=("png",))
#: Colours of a report's PNG. Pillow's octree quantizer keeps every colour of a plot and of an
#: arm's shaded snapshot within a small error of the original (a median cut to fewer colours
#: greyed the thin coloured paths over large light surfaces), at about a third of matplotlib's
#: RGBA file.
PNG_COLOURS = 256
#: Resolution of a report's PNG (a 3.4-inch column is ~400 pixels: the HTML page's size) and of
#: the raster parts (manifold samples) of a PDF, which is for print.
DPI = {"png": 120, "pdf": 150}


def compact_png(file: Path) -> Path:
    """Rewrite the PNG ``file`` with an adaptive palette of :data:`PNG_COLOURS` colours, no
    dithering (deterministic: the same image gives the same bytes)."""
    from PIL import Image

    with Image.open(file) as image:
        rgba = image.convert("RGBA")
    flat = Image.alpha_composite(Image.new("RGBA", rgba.size, "white"), rgba).convert("RGB")
    flat.quantize(PNG_COLOURS, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE).save(file, optimize=True)
    return Path(file)


def figure_files(stem: Path) -> list[Path]:
    """The files a figure ``stem`` is written to, one per format in :data:`FIGURE_FORMATS`."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    return [stem.with_suffix(f".{fmt}") for fmt in FIGURE_FORMATS.get()]


def save(fig, stem: Path) -> list[Path]:
    """Write ``fig`` as ``stem.png`` (compacted) and, in a ``--pdf`` report, ``stem.pdf``;
    returns the files."""
    paths = figure_files(stem)
    for p in paths:
        fig.savefig(p, dpi=DPI[p.suffix[1:]], bbox_inches="tight", metadata=reproducible_metadata(p))
        if p.suffix == ".png":
            compact_png(p)
    plt.close(fig)
    return paths


def legend_outside(ax, **kwargs) -> None:
    """The legend to the right of the axes, so it never covers data (``save`` crops tight)."""
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, frameon=False, **kwargs)


def time_distributions(runs: pd.DataFrame, scenario: str, stem: Path, name: str | None = None) -> list[Path]:
    """Planning time of every attempted run per planner, log scale; failures in grey. ``name``
    (default: the scenario) heads the figure."""
    attempted = runs[(runs["scenario"] == scenario) & ~runs["status"].isin(EXCLUDED)]
    configs = list(dict.fromkeys(attempted["config"]))     # every configuration keeps its place, timed or not
    cell = attempted[attempted["time_s"].notna()]
    fig, ax = plt.subplots(figsize=(max(3.4, 0.9 * len(configs) + 1.2), 2.8))
    rng = np.random.default_rng(0)
    for i, cfg in enumerate(configs):
        rows = cell[cell["config"] == cfg]
        if rows.empty:   # every run crashed before its time was taken (a setup failure, a dead worker)
            ax.text(i, 0.5, "no timed run", transform=ax.get_xaxis_transform(), rotation=90, ha="center",
                    va="center", fontsize=6, color="0.4")
            continue
        ok = rows["status"] == "success"
        jitter = rng.uniform(-0.18, 0.18, len(rows))
        ax.scatter(i + jitter[~ok.to_numpy()], rows.loc[~ok, "time_s"], s=7, c="0.6", label="failed" if i == 0 else None)
        ax.scatter(i + jitter[ok.to_numpy()], rows.loc[ok, "time_s"], s=7, c="C0", label="success" if i == 0 else None)
        if ok.any():
            ax.hlines(rows.loc[ok, "time_s"].median(), i - 0.3, i + 0.3, colors="C3", lw=2,
                      label="median of successes" if i == 0 else None)
    ax.set_yscale("log")
    ax.set_xticks(range(len(configs)), configs, rotation=25, ha="right", fontsize=7)
    ax.set_ylabel("planning time (s)")
    ax.set_title(f"{name or scenario}: planning time of every attempt", fontsize=9)
    legend_outside(ax)
    ax.grid(True, which="both", axis="y", alpha=0.3)
    return save(fig, stem)


#: The caption the report and the HTML page give the ``success_vs_budget_*`` figures.
ECDF_CAPTION = ("Empirical CDF of solve time over all attempts: the share of attempted runs that a planner "
                "solved (validated path) within time t. Every run had one fixed budget (dotted line), so this is "
                "the distribution of solve times, not a sweep over budgets; a failed run counts as unsolved at "
                "every t, so each curve ends at the planner's success rate.")


def success_vs_budget(runs: pd.DataFrame, scenario: str, stem: Path, name: str | None = None) -> list[Path]:
    """ECDF of solve time over all attempted runs (failures never reach 1): see :data:`ECDF_CAPTION`.
    ``name`` (default: the scenario) heads the figure."""
    cell = runs[(runs["scenario"] == scenario) & ~runs["status"].isin(EXCLUDED)]
    fig, ax = plt.subplots(figsize=(3.4, 2.6))
    times = cell.loc[cell["status"] == "success", "time_s"]
    lo = max(1e-4, float(times.min()) / 2) if len(times) else 1e-3
    hi = float(cell["budget_s"].max()) if len(cell) else 1.0
    grid = np.logspace(np.log10(lo), np.log10(max(hi, lo * 10)), 400)
    for cfg, rows in cell.groupby("config", sort=False):
        solved = np.sort(rows.loc[rows["status"] == "success", "time_s"].to_numpy(dtype=float))
        rate = 100 * len(solved) / max(1, len(rows))
        ax.step(grid, 100 * np.searchsorted(solved, grid, side="right") / max(1, len(rows)), where="post",
                label=f"{cfg} ({rate:.0f} %)", lw=1.3)
    for budget in sorted(cell["budget_s"].dropna().unique()):
        ax.axvline(float(budget), color="0.3", ls=":", lw=1)
    ax.set_xscale("log")
    ax.set_ylim(0, 102)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("attempts solved within t (%)")
    ax.set_title(f"{name or scenario}: ECDF of solve time\n(all attempts; failures unsolved at the budget)", fontsize=8)
    legend_outside(ax)
    ax.grid(True, which="both", alpha=0.3)
    return save(fig, stem)


def draw_paths_3d(ax, paths: list[np.ndarray], labels: list[str] | None = None, *, axes=(0, 1, 2),
                  first_color: int = 0, lw: float = 1.8) -> None:
    """Paths as lines with a dot at the start and a star at the goal; ``axes`` reorders the
    coordinates for drawing (matplotlib's vertical axis is its third)."""
    for k, path in enumerate(paths):
        w, color = np.asarray(path, float)[:, list(axes)], f"C{(k + first_color) % 10}"
        ax.plot(*w.T, lw=lw, color=color, label=labels[k] if labels else None)
        ax.scatter(*w[0], color="k", marker="o", s=14, depthshade=False)
        ax.scatter(*w[-1], color="k", marker="*", s=34, depthshade=False)


def path_panels(paths: list[np.ndarray], file, background, *, labels: list[str] | None = None,
                title: str | None = None, axes=(0, 1, 2), view: tuple[float, float] = (20, -50),
                limits=None, axis_labels=("x", "y", "z"), first_color: int = 0) -> None:
    """Small multiples: one 3-D panel per path (titled by its label) over the same
    ``background(ax)``, so every planner's path is visible however much the paths overlap."""
    n = max(1, len(paths))
    ncols = min(3, n)
    nrows = -(-n // ncols)
    fig = plt.figure(figsize=(2.3 * ncols, 2.3 * nrows))
    for k in range(n):
        ax = fig.add_subplot(nrows, ncols, k + 1, projection="3d")
        background(ax)
        # The background (thousands of manifold samples or mesh faces) goes into the PDF as an
        # image, the paths stay vectors: a republished report then weighs a fraction as much.
        # (matplotlib cannot rasterize 3-D scatter collections; those stay vectors.)
        for artist in [*ax.collections, *ax.patches]:
            if not isinstance(artist, Path3DCollection):
                artist.set_rasterized(True)
        if paths:
            draw_paths_3d(ax, [paths[k]], axes=axes, first_color=first_color + k)
        if limits is not None:
            ax.set(xlim=limits[0], ylim=limits[1], zlim=limits[2])
        ax.set_xlabel(axis_labels[0], fontsize=6, labelpad=-12)
        ax.set_ylabel(axis_labels[1], fontsize=6, labelpad=-12)
        ax.set_zlabel(axis_labels[2], fontsize=6, labelpad=-12)
        ax.set_xticklabels([])
        ax.set_yticklabels([])
        ax.set_zticklabels([])
        ax.tick_params(length=0, pad=0)
        ax.view_init(elev=view[0], azim=view[1])
        ax.set_box_aspect((1, 1, 1))
        if labels:
            ax.set_title(labels[k], fontsize=7, color=f"C{(first_color + k) % 10}")
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.02, top=0.95, wspace=0.02, hspace=0.12)
    if title:  # above the panels' own titles (the tight crop keeps it)
        fig.suptitle(title, fontsize=9, y=1.0 + 0.2 / fig.get_figheight())
    Path(file).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(file, dpi=DPI.get(Path(file).suffix[1:], DPI["pdf"]), bbox_inches="tight",
                metadata=reproducible_metadata(file))
    plt.close(fig)


def render_point_scenario(scenario, paths: list[np.ndarray], file, *, title: str | None = None,
                          labels: list[str] | None = None, n_samples: int = 3000) -> None:
    """Default picture of a 3-D point scenario: manifold samples as a light cloud under each path."""
    cloud = scenario.sample_on_manifold(n_samples, np.random.default_rng(0))

    def background(ax):
        ax.scatter(*cloud.T, s=0.5, c="0.75", alpha=0.4, depthshade=False)

    path_panels(paths, file, background, labels=labels, title=title or scenario.id)
