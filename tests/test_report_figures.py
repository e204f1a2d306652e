"""Figures: legends outside the data, one panel per path, and byte-identical files on a rerun."""
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from cmpbench.registry import make_scenario  # noqa: E402
from cmpbench.report.figures import legend_outside, success_vs_budget, time_distributions  # noqa: E402


def _runs():
    rng = np.random.default_rng(3)
    rows = []
    for cfg in ("a", "b", "c"):
        for q in range(20):
            ok = rng.random() < 0.8
            rows.append({"scenario": "s", "config": cfg, "status": "success" if ok else "timeout",
                         "time_s": float(rng.lognormal(-3, 1)) if ok else 10.0, "budget_s": 10.0})
    return pd.DataFrame(rows)


def test_legend_sits_outside_the_axes():
    fig, ax = plt.subplots()
    for k in range(5):
        ax.plot([0, 1], [k, k], label=f"planner {k}")
    legend_outside(ax)
    fig.canvas.draw()
    assert ax.get_legend().get_window_extent().x0 >= ax.get_window_extent().x1
    plt.close(fig)


def test_run_figures_are_png_and_pdf_and_identical_on_a_rerun(tmp_path):
    for make in (time_distributions, success_vs_budget):
        first = make(_runs(), "s", tmp_path / "one" / make.__name__)
        second = make(_runs(), "s", tmp_path / "two" / make.__name__)
        assert [p.suffix for p in first] == [".png", ".pdf"]
        assert [p.read_bytes() for p in first] == [p.read_bytes() for p in second]


def test_path_pictures_draw_one_panel_per_path_and_are_reproducible(tmp_path, monkeypatch):
    scenario = make_scenario("sphere-v1")
    q = scenario.queries()[0]
    t = np.linspace(0, 1, 20)[:, None]
    paths = [q.start * (1 - t) + q.goal * t + 0.01 * k for k in range(3)]  # drawn, not judged
    axes_drawn = []
    savefig = matplotlib.figure.Figure.savefig
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig",
                        lambda fig, *a, **k: (axes_drawn.append(len(fig.axes)), savefig(fig, *a, **k))[1])
    for run in ("one", "two"):
        for suffix in (".png", ".pdf"):
            scenario.render(paths, tmp_path / run / f"paths{suffix}", labels=["a", "b", "c"], title="t")
    assert axes_drawn == [3] * 4
    for suffix in (".png", ".pdf"):
        assert (tmp_path / "one" / f"paths{suffix}").read_bytes() == (tmp_path / "two" / f"paths{suffix}").read_bytes()
