"""The fast training step equals the plain formulation: loss and parameter gradients of
``training.train_step`` (forward-mode derivatives, chunked batch) against τ's input derivatives
by nested autograd on the whole batch at once, in float64; and the compiled loss equals the eager."""
import pytest
import torch

from cmpbench.planners.cntfields.config import CNTFieldsConfig
from cmpbench.planners.cntfields.model import TimeField
from cmpbench.planners.cntfields.training import compiled_pair_loss, isotropic_loss, pair_loss, train_step

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _reference_speed(f: TimeField, moving: torch.Tensor, fixed: torch.Tensor) -> torch.Tensor:
    """``S`` at ``moving`` with ``∇τ`` and ``Δτ`` by autograd with ``create_graph`` (differentiable
    in the parameters), through the model's eq. 10."""
    x = f.normalise(moving).detach().requires_grad_(True)
    tau = f.tau(fixed, x * f.scale.double() + f.center.double())
    grad = torch.autograd.grad(tau.sum(), x, create_graph=True)[0]
    lap = sum(torch.autograd.grad(grad[:, i].sum(), x, create_graph=True)[0][:, i] for i in range(x.shape[1]))
    return f._speed(tau, grad, lap, x - f.normalise(fixed))[0]


@pytest.mark.parametrize("chunk", [7, 1000])
def test_train_step_loss_and_gradients_equal_nested_autograd(chunk):
    dim, n, beta, divisor = 6, 20, 0.7, 0.3
    torch.manual_seed(0)
    cfg = CNTFieldsConfig(width=16, head_width=16, fourier_features=8, encoder_blocks=1, head_blocks=2)
    f = TimeField(dim, cfg, torch.linspace(-0.3, 0.2, dim), 2.5, generator=torch.Generator().manual_seed(0)).double()
    gen = torch.Generator().manual_seed(1)
    batch = [torch.randn(n, dim, generator=gen, dtype=torch.float64) for _ in range(2)]
    batch += [torch.rand(n, generator=gen, dtype=torch.float64) * 0.9 + 0.05 for _ in range(2)]
    q0, q_t, s0_star, st_star = batch

    s0, s_t = _reference_speed(f, q0, q_t), _reference_speed(f, q_t, q0)
    want = (isotropic_loss(s0, 1 - beta + beta * s0_star) + isotropic_loss(s_t, 1 - beta + beta * st_star)).mean()
    want_grads = torch.autograd.grad(want / divisor, list(f.parameters()))

    opt = torch.optim.SGD(f.parameters(), lr=0.0)   # lr 0: the step leaves the weights, keeps .grad
    got = train_step(f, opt, batch, beta, divisor, chunk=chunk)
    assert got == pytest.approx(want.item(), rel=1e-9)
    for (name, p), g in zip(f.named_parameters(), want_grads):
        assert g.abs().max() > 1e-6, name                      # the comparison is not between zeros
        assert torch.allclose(p.grad, g, rtol=1e-6, atol=1e-9 * g.abs().max().item()), name


def test_compiled_pair_loss_equals_the_eager_one_and_does_not_recompile_as_beta_moves():
    """torch.compile of the loss (``compile_step``, the recipes' default): loss and every parameter
    gradient equal the eager ones in float64, at two β-schedule targets through one compilation."""
    from torch._dynamo.utils import counters

    dim, n = 6, 20
    cfg = CNTFieldsConfig(width=16, head_width=16, fourier_features=8, encoder_blocks=1, head_blocks=1)
    f = TimeField(dim, cfg, torch.linspace(-0.3, 0.2, dim), 2.5, generator=torch.Generator().manual_seed(0)).double()
    gen = torch.Generator().manual_seed(1)
    q0, q_t = (torch.randn(n, dim, generator=gen, dtype=torch.float64) for _ in range(2))
    compiled = compiled_pair_loss()
    counters.clear()
    for beta in (0.5, 0.9):
        targets = [1 - beta + beta * torch.rand(n, generator=gen, dtype=torch.float64) for _ in range(2)]
        want = pair_loss(f, q0, q_t, *targets)
        got = compiled(f, q0, q_t, *targets)
        assert got.item() == pytest.approx(want.item(), rel=1e-12)
        for p, g, w in zip(f.parameters(), torch.autograd.grad(got, list(f.parameters())),
                           torch.autograd.grad(want, list(f.parameters()))):
            assert torch.allclose(g, w, rtol=1e-10, atol=1e-12 * w.abs().max().item())
    assert counters["stats"]["unique_graphs"] == 1
