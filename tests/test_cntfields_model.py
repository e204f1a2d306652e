"""C-NTFields network, speed models and data: exact derivatives against autograd, symmetry,
the closed form of paper eq. 10, and eq. 7-8 on hand-computed cases."""
import math

import numpy as np
import pytest
import torch

from cmpbench import make_scenario
from cmpbench.types import CmpbenchError
from cmpbench.planners.cntfields.config import CNTFieldsConfig, config_for
from cmpbench.planners.cntfields.data import generate, speed_cntfields, speed_pntfields
from cmpbench.planners.cntfields.model import TimeField
from cmpbench.planners.cntfields.training import beta_schedule, isotropic_loss


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _field(dim: int, seed: int = 0, **cfg) -> TimeField:
    gen = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    center = torch.linspace(-0.3, 0.2, dim)
    return TimeField(dim, CNTFieldsConfig(**cfg), center, 2.5, generator=gen).double()


def _autograd_tau_derivatives(f: TimeField, q0: torch.Tensor, qT: torch.Tensor):
    """∇τ and Δτ w.r.t. the normalised goal by nested autograd (reference)."""
    x = f.normalise(qT).detach().requires_grad_(True)
    tau = f.tau(q0, x * f.scale.double() + f.center.double())
    grad = torch.autograd.grad(tau.sum(), x, create_graph=True)[0]
    lap = sum(torch.autograd.grad(grad[:, i].sum(), x, retain_graph=True)[0][:, i] for i in range(x.shape[1]))
    return tau, grad, lap


@pytest.mark.parametrize("dim", [3, 6])
def test_forward_mode_gradient_and_laplacian_equal_autograd(dim):
    f = _field(dim, seed=dim)
    gen = torch.Generator().manual_seed(1)
    q0, qT = (torch.randn(16, dim, generator=gen, dtype=torch.float64) for _ in range(2))
    tau, grad, lap = f.tau_derivatives(q0, qT)
    ref_tau, ref_grad, ref_lap = _autograd_tau_derivatives(f, q0, qT)
    assert torch.allclose(tau, ref_tau, atol=1e-12)
    assert (grad - ref_grad).abs().max() < 1e-5
    assert (lap - ref_lap).abs().max() < 1e-5
    assert lap.abs().max() > 1e-3   # the comparison is not between zeros


@pytest.mark.parametrize("dim", [3, 6])
def test_tau_is_exactly_symmetric(dim):
    f = _field(dim)
    q0, qT = torch.randn(64, dim, dtype=torch.float64), torch.randn(64, dim, dtype=torch.float64)
    assert torch.equal(f.tau(q0, qT), f.tau(qT, q0))


def test_untrained_speed_equals_closed_form_of_eq10():
    """S = 1 / (‖∇T‖ + η Δτ) with T = ‖x0 − xT‖/τ differentiated by autograd (not the
    expansion the model uses), at both endpoints."""
    dim, eta = 3, 0.05   # a large η so that the viscous term matters in the comparison
    f = _field(dim, eta=eta)
    gen = torch.Generator().manual_seed(3)
    q0, qT = (torch.randn(10, dim, generator=gen, dtype=torch.float64) for _ in range(2))
    s0, s_t, g0, g_t, _ = f.both_endpoints(q0, qT)
    for moving, fixed, speed, grad in ((qT, q0, s_t, g_t), (q0, qT, s0, g0)):
        x = f.normalise(moving).detach().requires_grad_(True)
        xf = f.normalise(fixed)
        tau = f.tau(fixed, x * f.scale.double() + f.center.double())
        big_t = (x - xf).norm(dim=1) / tau
        grad_t = torch.autograd.grad(big_t.sum(), x, retain_graph=True)[0]
        _, _, lap = _autograd_tau_derivatives(f, fixed, moving)
        expected = 1.0 / (grad_t.norm(dim=1) + eta * lap)
        assert torch.allclose(grad, grad_t, atol=1e-9)
        assert torch.allclose(speed, expected, atol=1e-9)


def test_speed_model_eq7_eq8_hand_computed():
    eps, lam = 0.1, 0.25                        # λ ε² = 0.0025
    dm = torch.tensor([0.0, 0.05, 0.02, 0.0, 0.0], dtype=torch.float64)
    dc = torch.tensor([math.inf, math.inf, 0.2, 0.05, -0.1], dtype=torch.float64)
    got = speed_cntfields(dm, dc, eps, lam)
    # d = max(d_M, ε − d_c) = [0, 0.05, 0.02, 0.05, 0.2]
    want = torch.tensor([1.0, math.exp(-1.0), math.exp(-0.16), math.exp(-1.0), math.exp(-16.0)], dtype=torch.float64)
    assert torch.allclose(got, want, rtol=1e-12)
    assert speed_cntfields(dm, dc, eps, lam, floor=0.01)[-1] == 0.01


def test_pntfields_speed_is_low_on_the_manifold():
    dm = torch.tensor([0.0, 0.01, 0.05, 0.3], dtype=torch.float64)
    got = speed_pntfields(dm, torch.full_like(dm, math.inf), d_min=0.005, d_max=0.1)
    assert torch.allclose(got, torch.tensor([0.05, 0.1, 0.5, 1.0], dtype=torch.float64))


def test_schedule_and_loss():
    cfg = CNTFieldsConfig(epochs=101, beta_start=0.5, beta_end=1.0, beta_flat=0.2, beta_ramp_end=0.9)
    assert beta_schedule(0, cfg) == 0.5 and beta_schedule(20, cfg) == 0.5
    assert beta_schedule(55, cfg) == pytest.approx(0.75) and beta_schedule(100, cfg) == 1.0
    s = torch.tensor([0.5, 1.0, 2.0])
    assert torch.equal(isotropic_loss(s, s), torch.zeros(3))
    assert isotropic_loss(torch.tensor([1.0]), torch.tensor([0.5])).item() == pytest.approx(0.5)


def test_config_rejects_unknown_fields_and_bad_values():
    with pytest.raises(CmpbenchError, match="unknown C-NTFields config fields"):
        config_for("sphere-v1", "cntfields", epsilonn=1.0)
    with pytest.raises(CmpbenchError, match="epsilon"):
        CNTFieldsConfig(epsilon=0.0)


def test_data_generation_sphere():
    sc = make_scenario("sphere-v1")
    cfg = config_for("sphere-v1", "cntfields", n_samples=2000, n_pairs=4000)
    data = generate(sc, cfg, np.random.default_rng(0))
    ends = np.concatenate([data.starts, data.goals])
    d_m = sc.manifold_distance(ends)
    assert d_m.max() < cfg.delta_sample
    assert 0.3 < np.mean(d_m > 1e-9) < 0.7                      # on and off the manifold
    n_local = int(cfg.local_fraction * len(data))
    sep = np.linalg.norm(data.starts - data.goals, axis=1)
    assert np.median(sep[:n_local]) < 0.5 * np.median(sep[n_local:])   # local pairs are short
    speeds = np.concatenate([data.speed_start, data.speed_goal])
    assert speeds.max() <= 1.0 and speeds.min() >= cfg.speed_floor
    assert data.seconds > 0
