"""The compiled (numba) C-NTFields field agrees with the torch forward pass: random small
networks of several shapes, a committed checkpoint, and weights that change during training."""
import numpy as np
import pytest
import torch

from cmpbench import make_scenario
from cmpbench.planners.cntfields import CNTFieldsPlanner
from cmpbench.planners.cntfields._compiled_field import compiled_field
from cmpbench.planners.cntfields.config import CNTFieldsConfig
from cmpbench.planners.cntfields.model import TimeField
from cmpbench.planners.cntfields.training import _torch_field, build_model, load_checkpoint, model_field

SMALL = dict(width=16, head_width=24, fourier_features=8, eta=0.05)   # widths differ: a mix-up cannot pass

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _model(dim: int, seed: int = 0, **cfg) -> TimeField:
    """An untrained network. Its τ is nearly 0.5 everywhere, so the output layer is scaled 20×
    to make ∇τ and Δτ move S and ∇T by tens of per cent; η = 0.05 so that the Laplacian term
    counts in S."""
    config = CNTFieldsConfig().replace(**{**SMALL, **cfg})
    torch.manual_seed(seed)
    model = TimeField(dim, config, np.linspace(-0.3, 0.2, dim), 2.5, generator=torch.Generator().manual_seed(seed))
    with torch.no_grad():
        model.head_out.weight.mul_(20)
    return model


def _pairs(dim: int, n: int, seed: int = 1):
    """Start/goal pairs spread over the network's box (C-space centre ± scale / 2)."""
    rng = np.random.default_rng(seed)
    center = np.linspace(-0.3, 0.2, dim)
    return center + 2.5 * rng.uniform(-0.5, 0.5, (n, dim)), center + 2.5 * rng.uniform(-0.5, 0.5, (n, dim))


def _assert_agree(got, expected):
    """float64 kernels against the float32 forward pass: S [N], S [N], ∇T [N, m], ∇T [N, m]."""
    assert len(got) == 4
    for g, e in zip(got, expected):
        assert g.dtype == np.float64 and g.shape == e.shape
        np.testing.assert_allclose(g, e, rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("dim, encoder_blocks, head_blocks, n", [(3, 1, 2, 1), (3, 0, 1, 7), (6, 2, 0, 7), (6, 1, 3, 1)])
def test_compiled_field_equals_torch_field(dim, encoder_blocks, head_blocks, n):
    model = _model(dim, seed=dim + encoder_blocks, encoder_blocks=encoder_blocks, head_blocks=head_blocks)
    q0, qT = _pairs(dim, n)
    expected = _torch_field(model, "cpu")(q0, qT)
    _assert_agree(compiled_field(model)(q0, qT), expected)
    assert np.ptp(np.concatenate(expected[:2])) > 0.01   # the speed varies: the comparison tests the network


def test_compiled_field_clamps_as_torch_does():
    """Coincident endpoints (‖x0 − xT‖ = 0) and, with a large η, a viscous denominator below
    1e-2 where Δτ < 0 (the speed is clamped to 100)."""
    model = _model(3, eta=20.0)
    q0, qT = _pairs(3, 7)
    q0[0] = qT[0]
    expected = _torch_field(model, "cpu")(q0, qT)
    _assert_agree(compiled_field(model)(q0, qT), expected)
    assert np.all(expected[2][0] == 0) and np.isclose(np.concatenate(expected[:2]), 100).any()


def test_compiled_field_equals_torch_field_on_a_committed_checkpoint():
    model = build_model(load_checkpoint(CNTFieldsPlanner.checkpoint_path("geometric-v1")))
    bounds = make_scenario("geometric-v1").bounds
    rng = np.random.default_rng(0)
    q0, qT = (rng.uniform(bounds[:, 0], bounds[:, 1], (50, len(bounds))) for _ in range(2))
    expected = _torch_field(model, "cpu")(q0, qT)
    _assert_agree(compiled_field(model)(q0, qT), expected)
    assert np.ptp(expected[0]) > 0.1   # the trained speed varies over C-space


def test_model_field_on_cpu_reads_the_current_weights():
    """Validation during training calls ``model_field`` again on the weights of later epochs."""
    model = _model(3)
    q0, qT = _pairs(3, 5)
    before = model_field(model, "cpu")(q0, qT)
    with torch.no_grad():
        for p in model.parameters():
            p.mul_(1.1)
    after = model_field(model, "cpu")(q0, qT)
    _assert_agree(after, _torch_field(model, "cpu")(q0, qT))
    assert np.abs(after[2] - before[2]).max() > 1e-3


def test_compiled_field_accepts_float32_and_non_contiguous_input():
    model = _model(3)
    q0, qT = _pairs(3, 6)
    field = compiled_field(model)
    _assert_agree(field(q0[::2].astype(np.float32), qT[::2]), field(q0[::2].copy(), qT[::2].copy()))
