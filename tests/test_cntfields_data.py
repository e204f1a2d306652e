"""C-NTFields training data that sees the obstacles, and the named training presets."""
import numpy as np
import pytest
import torch

from cmpbench import make_planner, make_scenario
from cmpbench.types import CmpbenchError
from cmpbench.planners.cntfields.config import PRESETS, config_for
from cmpbench.planners.cntfields.data import _crossing_pairs, near_obstacles, generate, speed_histogram
from cmpbench.planners.cntfields.planner import CNTFieldsPlanner
from cmpbench.planners.cntfields.training import load_checkpoint

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _box_clearance(sc, q):
    return sc.clearance(torch.as_tensor(q, dtype=torch.float64)).numpy()


def test_near_obstacle_samples_lie_on_the_manifold_in_the_band_and_inside_the_boxes():
    sc = make_scenario("geometric-obstacles-v1")
    cfg = config_for(sc.id, "cntfields", obstacle_step=2.0)
    rng = np.random.default_rng(0)
    on = sc.sample_on_manifold(500, rng)
    near = near_obstacles(sc, on, 300, cfg, rng)
    d_c = _box_clearance(sc, near)
    assert len(near) == 300
    assert np.all(np.abs(d_c) < cfg.obstacle_margin * cfg.epsilon)
    assert np.all(sc.manifold_distance(near) < 1e-9)
    assert (d_c < 0).sum() > 10 and (d_c > 0).sum() > 10       # inside the boxes and around them


def test_no_near_obstacle_samples_where_there_are_no_obstacles():
    sc = make_scenario("geometric-v1")
    cfg = config_for(sc.id, "cntfields")
    rng = np.random.default_rng(0)
    assert len(near_obstacles(sc, sc.sample_on_manifold(100, rng), 50, cfg, rng)) == 0


def test_crossing_pairs_pass_through_an_obstacle():
    sc = make_scenario("geometric-obstacles-v1")
    rng = np.random.default_rng(1)
    pts = sc.sample_on_manifold(400, rng)
    ia, ib = _crossing_pairs(sc, pts, 50, rng)
    assert len(ia) == 50
    t = np.linspace(0, 1, 18)[1:-1]
    for a, b in zip(pts[ia], pts[ib]):
        assert _box_clearance(sc, a + t[:, None] * (b - a)).min() < 0


def test_speed_histogram_shares():
    stats = speed_histogram(np.array([0.05, 0.25, 0.75, 1.0]))
    assert stats["share_below_0.1"] == 0.25 and stats["share_below_0.5"] == 0.5
    assert stats["histogram_0_to_1_10_bins"] == [1, 0, 1, 0, 0, 0, 0, 1, 0, 1]


def test_obstacle_data_lowers_the_speed_of_many_more_endpoints():
    sc = make_scenario("geometric-obstacles-v1")
    small = dict(n_samples=1000, n_pairs=4000, obstacle_step=2.0)
    plain = generate(sc, config_for(sc.id, "cntfields", **small, obstacle_fraction=0.0), np.random.default_rng(0))
    seen = generate(sc, config_for(sc.id, "cntfields", **small, obstacle_fraction=0.3, crossing_fraction=0.2),
                    np.random.default_rng(0))
    assert seen.stats["n_near_obstacles"] == 300 and seen.stats["n_crossing_pairs"] == 800
    assert seen.stats["share_below_0.1"] > 5 * plain.stats["share_below_0.1"]


def test_presets():
    paper = config_for("cup-v1", "cntfields", preset="paper")
    assert (paper.width, paper.encoder_blocks, paper.head_width, paper.batch_size, paper.batches_per_epoch) == (128, 2, 256, 10000, 6)
    assert paper.epsilon == config_for("cup-v1", "cntfields").epsilon      # the scenario's values stay
    assert set(PRESETS) >= {"cpu", "paper", "tiny"}
    with pytest.raises(CmpbenchError, match="preset 'huge' is unknown"):
        config_for("cup-v1", "cntfields", preset="huge")
    with pytest.raises(CmpbenchError, match="obstacle_fraction must lie in"):
        config_for("cup-v1", "cntfields", obstacle_fraction=1.5)


def test_tiny_preset_trains_end_to_end_and_plans(tmp_path):
    """The command the GPU run uses (``CNTFieldsPlanner.train(..., preset=...)``), at a size
    that runs in seconds on a CPU: data, training, selection, checkpoint, planning."""
    out = CNTFieldsPlanner.train("geometric-obstacles-v1", out=tmp_path / "g.pt", progress=False, preset="tiny",
                                 obstacle_fraction=0.3, crossing_fraction=0.1, loss_normalise=True)
    content = load_checkpoint(out)
    assert content["config"]["width"] == 16 and content["data_stats"]["n_near_obstacles"] > 0
    assert 0 <= content["data_stats"]["share_below_0.1"] <= content["data_stats"]["share_below_0.5"] <= 1
    planner = make_planner("cntfields", checkpoint=str(out))
    sc = make_scenario("geometric-obstacles-v1")
    planner.setup(sc, seed=0)
    assert len(planner.solve_batch(sc.queries("train")[:2], __import__("cmpbench").Budget(time_s=10))) == 2


def test_checkpoint_configs_written_before_the_obstacle_fields_still_load():
    from cmpbench.planners.cntfields.config import ADDED_FIELDS, CNTFieldsConfig

    old = {k: v for k, v in CNTFieldsConfig().as_dict().items() if k not in ADDED_FIELDS}
    # their training was eager: a checkpoint without compile_step says so, not today's default
    assert CNTFieldsConfig.from_dict(old) == CNTFieldsConfig().replace(compile_step=False)
    with pytest.raises(CmpbenchError, match="extra \\['bogus'\\]"):
        CNTFieldsConfig.from_dict({**old, "bogus": 1})
    with pytest.raises(CmpbenchError, match="missing \\['width'\\]"):
        CNTFieldsConfig.from_dict({k: v for k, v in old.items() if k != "width"})


def test_train_command_takes_a_preset_for_the_field_planners_only(capsys):
    """`cmpbench train cntfields --scenario ID --preset paper --device cuda` is the GPU run's
    command; a preset on a planner that has none is a one-line error, before any work."""
    from cmpbench.cli import build_parser, main

    args = build_parser().parse_args(["train", "cntfields", "--scenario", "cup-v1", "--preset", "paper",
                                      "--device", "cuda"])
    assert (args.preset, args.device, args.scenario) == ("paper", "cuda", ["cup-v1"])
    with pytest.raises(SystemExit) as exit_info:
        main(["train", "compnetx", "--scenario", "cup-v1", "--preset", "paper"])
    assert exit_info.value.code == 2
    assert "--preset applies to cntfields and pntfields" in capsys.readouterr().err
