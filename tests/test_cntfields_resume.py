"""A C-NTFields training run stopped and resumed from its saved state continues the
uninterrupted run exactly (tiny preset, eager step, one thread: the same float operations)."""
import pytest
import torch

from cmpbench import make_scenario
from cmpbench.planners.cntfields.config import config_for
from cmpbench.planners.cntfields.training import Training

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_resumed_run_matches_the_uninterrupted_one(tmp_path):
    scenario = make_scenario("sphere-v1")
    config = config_for("sphere-v1", "cntfields", "tiny", epochs=8, val_every=3, threads=1)
    whole = Training(scenario, config)
    whole.advance(config.epochs, progress=False)

    first = Training(scenario, config)
    first.advance(4, progress=False)
    first.save(tmp_path / "run")
    del first
    resumed = Training.resume(scenario, tmp_path / "run")
    assert resumed.epoch == 4
    resumed.advance(config.epochs, progress=False)

    assert resumed.history == whole.history
    for name, value in whole.model.state_dict().items():
        assert torch.equal(resumed.model.state_dict()[name], value), name
    assert resumed.best_key == whole.best_key
    a, b = resumed.content(), whole.content()
    assert a["selected_epoch"] == b["selected_epoch"] and a["n_pairs"] == b["n_pairs"]
    assert [v["success"] for v in a["validation"]] == [v["success"] for v in b["validation"]]


def test_resume_refuses_another_scenarios_run(tmp_path):
    scenario = make_scenario("sphere-v1")
    run = Training(scenario, config_for("sphere-v1", "cntfields", "tiny", epochs=2, threads=1))
    run.save(tmp_path / "run")
    with pytest.raises(Exception, match="training run of sphere-v1"):
        Training.resume(make_scenario("bunny-v1"), tmp_path / "run")
