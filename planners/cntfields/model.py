"""The C-NTFields network (paper eq. 11-12) with exact forward-mode derivatives.

``τ(q0, qT) = sigmoid(0.1 · g(γ(F(q0)) ⊗ γ(F(qT))))`` with fixed random Fourier features ``F``,
a ResNet encoder ``γ``, the symmetric operator ``a ⊗ b = [max(a, b), min(a, b)]`` (smooth
log-sum-exp max/min, as in P-NTFields, so that the Laplacian exists everywhere) and a ResNet
time head ``g``. ``T = ‖q0 − qT‖ / τ``.

The speed needs ``∇τ`` and ``Δτ`` with respect to one endpoint. Instead of nested autograd we
push value, Jacobian and Laplacian through every layer in one forward pass ("forward mode"):
for a linear layer all three are multiplied by ``W``; for an elementwise ``σ``
``J' = σ'(z) J`` and ``Δ' = σ''(z) ‖∇z‖² + σ'(z) Δz`` — exact, because the Laplacian of a unit
only needs the sum over input dimensions of the diagonal second derivatives. The CPU probe found
this the fastest exact Laplacian; training back-propagates through it with ordinary autograd.
Each layer passes value ``[N, H]``, Jacobian ``[N, m, H]`` and Laplacian ``[N, H]`` as
separate tensors (:class:`_Dual`). An earlier version packed them into one ``[N, m + 2, H]``
tensor and sliced it apart in every activation: the backward of each slice writes a zero-filled
copy of the whole tensor, which took a third of a training step and, at batch 10 000, tensors
too large for the allocator to reuse (planners/cntfields/RESULTS.md, "Training throughput").
"""
from __future__ import annotations

import math
from typing import NamedTuple

import torch
from torch import nn

from cmpbench.planners.cntfields.config import CNTFieldsConfig


class _Dual(NamedTuple):
    """A layer's activations with their derivatives w.r.t. the moving endpoint: value ``[N, H]``,
    Jacobian ``[N, m, H]`` and Laplacian ``[N, H]``."""
    v: torch.Tensor
    j: torch.Tensor
    l: torch.Tensor


def _linear(x: _Dual, layer: nn.Linear) -> _Dual:
    """Forward-mode linear layer: all three are multiplied by ``W``; the bias only shifts the value."""
    w = layer.weight.T
    return _Dual(torch.addmm(layer.bias, x.v, w), x.j @ w, x.l @ w)


def _softplus(x: _Dual, beta: float) -> _Dual:
    s = torch.sigmoid(beta * x.v)                   # σ'
    d2 = beta * s * (1 - s)                         # σ''
    jac = s[:, None] * x.j
    return _Dual(nn.functional.softplus(x.v, beta=beta), jac, d2 * (x.j * x.j).sum(1) + s * x.l)


class _ResBlock(nn.Module):
    """``h ← σ(h + W2 σ(W1 h))``."""

    def __init__(self, width: int, beta: float) -> None:
        super().__init__()
        self.fc1, self.fc2, self.beta = nn.Linear(width, width), nn.Linear(width, width), beta

    def forward(self, x: _Dual) -> _Dual:
        y = _linear(_softplus(_linear(x, self.fc1), self.beta), self.fc2)
        return _softplus(_Dual(x.v + y.v, x.j + y.j, x.l + y.l), self.beta)


class TimeField(nn.Module):
    """``τ(q0, qT)`` on normalised configurations, with ``∇τ``/``Δτ`` w.r.t. ``qT``.

    ``center`` and ``scale`` map C-space into the network's box ``[-0.5, 0.5]`` (isotropic, so the
    speed is unit-free); they are buffers, saved with the weights like the Fourier matrix.
    """

    def __init__(self, dim: int, config: CNTFieldsConfig, center, scale: float, generator: torch.Generator | None = None) -> None:
        super().__init__()
        c = config
        self.dim, self.beta, self.k, self.eta = dim, c.softplus_beta, c.symmetric_scale, c.eta
        self.register_buffer("fourier", torch.randn(dim, c.fourier_features, generator=generator) * c.fourier_sigma)
        self.register_buffer("center", torch.as_tensor(center, dtype=torch.float32).reshape(dim))
        self.register_buffer("scale", torch.tensor(float(scale)))
        self.enc_in = nn.Linear(2 * c.fourier_features, c.width)
        self.enc_blocks = nn.ModuleList(_ResBlock(c.width, c.softplus_beta) for _ in range(c.encoder_blocks))
        self.head_in = nn.Linear(2 * c.width, c.head_width)
        self.head_blocks = nn.ModuleList(_ResBlock(c.head_width, c.softplus_beta) for _ in range(c.head_blocks))
        self.head_out = nn.Linear(c.head_width, 1)

    # ------------------------------------------------------------------ building blocks
    def normalise(self, q: torch.Tensor) -> torch.Tensor:
        return (q - self.center.to(q.dtype)) / self.scale.to(q.dtype)

    def _encode(self, x: torch.Tensor) -> _Dual:
        """Fourier features ``[cos 2πZᵀx, sin 2πZᵀx]`` and the first linear layer in one step.

        The features' Jacobian is ``[−sin ⊙ w_i, cos ⊙ w_i]`` and their Laplacian
        ``−‖2πZ_f‖² [cos, sin]``, so after ``W`` they are ``[−sin, cos] (w_i ⊙ W)ᵀ`` and
        ``[cos, sin] (−‖2πZ‖² ⊙ W)ᵀ``: the ``[N, m + 2, 2F]`` feature tensor — the largest of the
        step, with its copy for the backward pass — is never formed; the multiplications are the same."""
        w = 2 * math.pi * self.fourier.to(x.dtype)                # [m, F]
        phase = x @ w                                             # [N, F]
        cos, sin = torch.cos(phase), torch.sin(phase)
        w2 = torch.cat([w, w], dim=1)                             # [m, 2F]: cos and sin halves
        weight_t = self.enc_in.weight.T                           # [2F, H]
        wj = (w2.T[:, :, None] * weight_t[:, None, :]).reshape(len(weight_t), -1)   # [2F, m H]
        wl = -(w2 * w2).sum(0)[:, None] * weight_t
        feat = torch.cat([cos, sin], dim=1)
        jac = (torch.cat([-sin, cos], dim=1) @ wj).reshape(len(x), self.dim, -1)
        h = _softplus(_Dual(torch.addmm(self.enc_in.bias, feat, weight_t), jac, feat @ wl), self.beta)
        for block in self.enc_blocks:
            h = block(h)
        return h

    def _symmetric(self, a: torch.Tensor, b: _Dual) -> _Dual:
        """``[smax(a, b), smin(a, b)]``; ``a`` is the other endpoint's value (a constant), ``b``
        carries derivatives. Values use logaddexp, which is exactly symmetric in its arguments."""
        k = self.k
        smax = torch.logaddexp(k * a, k * b.v) / k
        smin = -torch.logaddexp(-k * a, -k * b.v) / k
        p = torch.sigmoid(k * (b.v - a))                          # ∂smax/∂b
        q = 1 - p
        curv = k * p * q * (b.j * b.j).sum(1)
        return _Dual(torch.cat([smax, smin], dim=1), torch.cat([p[:, None] * b.j, q[:, None] * b.j], dim=2),
                     torch.cat([curv + p * b.l, q * b.l - curv], dim=1))

    # ---------------------------------------------------------------------- public API
    def tau(self, q0: torch.Tensor, qT: torch.Tensor) -> torch.Tensor:
        """``τ`` only (no derivatives), ``[N]``."""
        return self.tau_derivatives(q0, qT)[0]

    def tau_derivatives(self, q0: torch.Tensor, qT: torch.Tensor):
        """``τ [N]``, ``∇_{qT} τ [N, m]`` and ``Δ_{qT} τ [N]``, both w.r.t. the *normalised*
        goal ``x_T``."""
        return self._head(self._encode(self.normalise(q0)).v, self._encode(self.normalise(qT)))

    def _head(self, a: torch.Tensor, b: _Dual):
        h = _softplus(_linear(self._symmetric(a, b), self.head_in), self.beta)
        for block in self.head_blocks:
            h = block(h)
        y = _linear(h, self.head_out)
        yv, yj, yl = y.v[:, 0], y.j[:, :, 0], y.l[:, 0]
        tau = torch.sigmoid(0.1 * yv)
        d1 = 0.1 * tau * (1 - tau)
        d2 = 0.1 * d1 * (1 - 2 * tau)
        return tau, d1[:, None] * yj, d2 * (yj * yj).sum(1) + d1 * yl

    def _speed(self, tau, g, lap, diff):
        """Paper eq. 10: ``‖∇T‖² = [τ² − 2τ (x_T − x_0)·∇τ + ‖x_0 − x_T‖² ‖∇τ‖²] / τ⁴`` (the
        paper prints ``∇_{q0}τ`` in the last term; the chain rule gives the moving endpoint's
        ``∇τ``, used here) and ``S = 1 / (‖∇T‖ + η Δτ)``, the denominator clamped away from 0.
        Also returns ``∇T = diff / (r τ) − r ∇τ / τ²``; in normalised units it equals ``∇T`` in
        C-space units because the normalisation is isotropic."""
        r = diff.norm(dim=1)
        grad_t = diff / (r * tau).clamp_min(1e-12)[:, None] - (r / tau ** 2)[:, None] * g
        sq = (tau ** 2 - 2 * tau * (diff * g).sum(1) + r ** 2 * (g * g).sum(1)) / tau ** 4
        speed = 1.0 / (sq.clamp_min(1e-12).sqrt() + self.eta * lap).clamp_min(1e-2)
        return speed, grad_t

    def both_endpoints(self, q0: torch.Tensor, qT: torch.Tensor):
        """``(S(q0), S(qT), ∇_{q0}T, ∇_{qT}T, τ)`` in one pass: each endpoint is encoded once
        with its derivatives, and the head runs on the stacked pairs ``(q0 → qT)`` and
        ``(qT → q0)`` (by the symmetry of ``τ`` the second gives the ``q0`` derivatives)."""
        n = len(q0)
        x0, xT = self.normalise(q0), self.normalise(qT)
        e = self._encode(torch.cat([x0, xT]))       # one pass: small batches cost per op, not per row
        tau, g, lap = self._head(torch.cat([e.v[n:], e.v[:n]]), e)
        speed, grad_t = self._speed(tau, g, lap, torch.cat([x0 - xT, xT - x0]))
        return speed[:n], speed[n:], grad_t[:n], grad_t[n:], tau[:n]

    def n_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())
