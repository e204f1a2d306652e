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
Each layer works on one tensor ``[N, m + 2, H]`` (row 0 value, rows 1..m Jacobian, row m+1
Laplacian), so a linear layer is a single batched matmul.
"""
from __future__ import annotations

import math

import torch
from torch import nn

from cmpbench.planners.cntfields.config import CNTFieldsConfig


def _linear(x: torch.Tensor, layer: nn.Linear) -> torch.Tensor:
    """Forward-mode linear layer: the bias only shifts the value row."""
    out = x @ layer.weight.T
    return torch.cat([out[:, :1] + layer.bias, out[:, 1:]], dim=1)


def _softplus(x: torch.Tensor, beta: float) -> torch.Tensor:
    z, jac, lap = x[:, :1], x[:, 1:-1], x[:, -1:]
    s = torch.sigmoid(beta * z)                     # σ'
    d2 = beta * s * (1 - s)                         # σ''
    value = nn.functional.softplus(z, beta=beta)
    return torch.cat([value, s * jac, d2 * (jac * jac).sum(1, keepdim=True) + s * lap], dim=1)


class _ResBlock(nn.Module):
    """``h ← σ(h + W2 σ(W1 h))``."""

    def __init__(self, width: int, beta: float) -> None:
        super().__init__()
        self.fc1, self.fc2, self.beta = nn.Linear(width, width), nn.Linear(width, width), beta

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return _softplus(x + _linear(_softplus(_linear(x, self.fc1), self.beta), self.fc2), self.beta)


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

    def _fourier(self, x: torch.Tensor) -> torch.Tensor:
        """``[cos 2πZᵀx, sin 2πZᵀx]`` with its Jacobian and Laplacian w.r.t. ``x``."""
        w = 2 * math.pi * self.fourier.to(x.dtype)                # [m, F]
        phase = x @ w                                             # [N, F]
        cos, sin = torch.cos(phase)[:, None], torch.sin(phase)[:, None]
        wsq = (w * w).sum(0)                                      # ‖2πZ_f‖²
        value = torch.cat([cos, sin], dim=2)
        jac = torch.cat([-sin * w, cos * w], dim=2)               # [N, m, 2F]
        lap = torch.cat([-cos * wsq, -sin * wsq], dim=2)
        return torch.cat([value, jac, lap], dim=1)

    def _encode(self, x: torch.Tensor) -> torch.Tensor:
        h = _softplus(_linear(self._fourier(x), self.enc_in), self.beta)
        for block in self.enc_blocks:
            h = block(h)
        return h

    def _symmetric(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        """``[smax(a, b), smin(a, b)]``; ``a`` is the other endpoint (a constant), ``b`` carries
        derivatives. Values use logaddexp, which is exactly symmetric in its arguments."""
        k = self.k
        bv, bj, bl = b[:, :1], b[:, 1:-1], b[:, -1:]
        smax = torch.logaddexp(k * a, k * bv) / k
        smin = -torch.logaddexp(-k * a, -k * bv) / k
        p = torch.sigmoid(k * (bv - a))                           # ∂smax/∂b
        curv = k * p * (1 - p) * (bj * bj).sum(1, keepdim=True)
        hi = torch.cat([smax, p * bj, curv + p * bl], dim=1)
        lo = torch.cat([smin, (1 - p) * bj, (1 - p) * bl - curv], dim=1)
        return torch.cat([hi, lo], dim=2)

    # ---------------------------------------------------------------------- public API
    def tau(self, q0: torch.Tensor, qT: torch.Tensor) -> torch.Tensor:
        """``τ`` only (no derivatives), ``[N]``."""
        return self.tau_derivatives(q0, qT)[0]

    def tau_derivatives(self, q0: torch.Tensor, qT: torch.Tensor):
        """``τ [N]``, ``∇_{qT} τ [N, m]`` and ``Δ_{qT} τ [N]``, both w.r.t. the *normalised*
        goal ``x_T``."""
        a = self._encode(self.normalise(q0))[:, :1]
        return self._head(a, self._encode(self.normalise(qT)))

    def _head(self, a: torch.Tensor, b: torch.Tensor):
        h = _softplus(_linear(self._symmetric(a, b), self.head_in), self.beta)
        for block in self.head_blocks:
            h = block(h)
        y = _linear(h, self.head_out)[:, :, 0]                    # [N, m + 2]
        yv, yj, yl = y[:, 0], y[:, 1:-1], y[:, -1]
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
        e0, eT = e[:n], e[n:]
        tau, g, lap = self._head(torch.cat([eT[:, :1], e0[:, :1]]), torch.cat([e0, eT]))
        speed, grad_t = self._speed(tau, g, lap, torch.cat([x0 - xT, xT - x0]))
        return speed[:n], speed[n:], grad_t[:n], grad_t[n:], tau[:n]

    def n_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())
