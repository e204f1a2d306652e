"""Figures: legends outside the data, one panel per path, and byte-identical files on a rerun."""
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from cmpbench.registry import make_scenario  # noqa: E402
from cmpbench.report.figures import (FIGURE_FORMATS, PNG_COLOURS, legend_outside, success_vs_budget,  # noqa: E402
                                     time_distributions)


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


def test_run_figures_are_palette_pngs_pdf_on_request_and_identical_on_a_rerun(tmp_path):
    from PIL import Image

    for make in (time_distributions, success_vs_budget):
        png = make(_runs(), "s", tmp_path / "png" / make.__name__)
        token = FIGURE_FORMATS.set(("png", "pdf"))
        try:
            first = make(_runs(), "s", tmp_path / "one" / make.__name__)
            second = make(_runs(), "s", tmp_path / "two" / make.__name__)
        finally:
            FIGURE_FORMATS.reset(token)
        assert [p.suffix for p in png] == [".png"] and [p.suffix for p in first] == [".png", ".pdf"]
        assert [p.read_bytes() for p in first] == [p.read_bytes() for p in second]
        assert png[0].read_bytes() == first[0].read_bytes()
        with Image.open(png[0]) as image:
            assert image.mode == "P" and len(image.getcolors()) <= PNG_COLOURS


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


def test_the_path_figure_draws_paper_0_else_the_hard_query_most_planners_solved():
    from cmpbench.report import figure_query

    def rows(*solved):     # (split, query, configs that solved it)
        return pd.DataFrame([{"split": s, "query_id": q, "config": c} for s, q, configs in solved for c in configs])

    test = [("test", "test-0", "abc"), ("test", "test-1", "ab")]
    assert figure_query(rows(*test, ("test", "paper-0", "a"))) == ("test", "paper-0")     # even if few solve it
    assert figure_query(rows(*test, ("hard", "hard-0", "a"), ("hard", "hard-1", "ab"), ("hard", "hard-2", "ba"))) \
        == ("hard", "hard-1")                                                             # most solvers, first on a tie
    assert figure_query(rows(*test)) == ("test", "test-0")
    assert figure_query(rows()) is None


def test_a_configuration_whose_every_run_failed_keeps_its_place(tmp_path):
    from cmpbench.report.tables import summarize

    runs = _runs()
    crashed = runs[runs["config"] == "a"].assign(config="crashed", status="crash", time_s=np.nan)
    runs = pd.concat([runs.iloc[:20], crashed, runs.iloc[20:]], ignore_index=True).assign(
        group="g", planner=lambda r: r["config"], repetition=0, length=1.0, margin=0.0, setup_s=0.1, reason="",
        query_id=lambda r: [f"q{i % 20}" for i in range(len(r))])
    labels = []
    real_subplots = plt.subplots

    def spy(*args, **kwargs):
        fig, ax = real_subplots(*args, **kwargs)
        labels.append(ax)
        return fig, ax

    import cmpbench.report.figures as figures

    figures.plt.subplots = spy
    try:
        time_distributions(runs, "s", tmp_path / "time")
        ticks = [t.get_text() for t in labels[-1].get_xticklabels()]
        success_vs_budget(runs, "s", tmp_path / "ecdf")
        legend = [t.get_text() for t in labels[-1].get_legend().get_texts()]
    finally:
        figures.plt.subplots = real_subplots
    assert ticks == ["a", "crashed", "b", "c"] and "crashed (0 %)" in legend
    assert summarize(runs).set_index("config").loc["crashed", "n"] == 20


def test_the_palette_keeps_thin_coloured_paths_over_large_light_surfaces(tmp_path):
    """What a path figure is: a light manifold, grey boxes, and each planner's path in its colour."""
    from PIL import Image

    from cmpbench.report.figures import compact_png

    fig, ax = plt.subplots(figsize=(4, 4))
    ax.imshow(np.linspace(0.6, 1.0, 400 * 400).reshape(400, 400), cmap="Blues_r", extent=(0, 1, 0, 1))
    ax.add_patch(matplotlib.patches.Rectangle((0.3, 0.3), 0.4, 0.4, color="0.5", alpha=0.6))
    for k in range(10):
        ax.plot([0, 1], [0.05 + 0.09 * k, 0.1 + 0.09 * k], color=f"C{k}", lw=1.2)
    fig.savefig(tmp_path / "f.png", dpi=120)
    plt.close(fig)
    before = np.asarray(Image.open(tmp_path / "f.png").convert("RGB")).astype(int)
    after = np.asarray(Image.open(compact_png(tmp_path / "f.png")).convert("RGB")).astype(int)
    assert np.abs(after - before).max() <= 64          # a median cut to 64 colours: 128
