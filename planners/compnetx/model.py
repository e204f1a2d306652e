"""The CoMPNetX sample generator: an MLP ``(current, target, scenario code) → next state``.

CoMPNetX (Qureshi et al., T-RO 2021) feeds its planning network the current and target
configurations together with an environment encoding (a point-cloud encoder) and a constraint
encoding (a text embedding of the task). Every cmpbench scenario is one fixed environment with
one fixed constraint, so both encodings collapse to a constant per scenario. We keep that slot
in the input layout as a **learned per-scenario embedding vector** (``embed_dim`` numbers trained
with the weights): for a single scenario it is equivalent to an extra first-layer bias, and it
keeps the network's interface the one of the paper, should a checkpoint ever cover several
scenarios.

Like CoMPNetX (and MPNet before it) the hidden layers use PReLU and dropout, and dropout is
**kept active at planning time**: repeated calls with the same inputs give different samples,
which is what lets a tree escape when the most likely next state is blocked. Dropout masks can
be drawn from a caller's ``torch.Generator`` so that planning is reproducible from a query seed.

States are normalised to ``[-1, 1]`` by the scenario's bounds, and the network predicts the step
``next − current`` in those units (a residual), which is easier to fit than absolute states.
"""
from __future__ import annotations

import torch
from torch import nn


class SampleGenerator(nn.Module):
    def __init__(self, dim: int, bounds, *, hidden: tuple[int, ...] = (256, 256, 128, 64),
                 dropout: float = 0.1, embed_dim: int = 8) -> None:
        super().__init__()
        bounds = torch.as_tensor(bounds, dtype=torch.float32)
        self.register_buffer("lower", bounds[:, 0].clone())
        self.register_buffer("scale", (bounds[:, 1] - bounds[:, 0]).clone() / 2)
        self.dim, self.dropout = dim, float(dropout)
        self.scenario_code = nn.Parameter(torch.zeros(embed_dim))
        widths = (2 * dim + embed_dim, *hidden)
        self.hidden = nn.ModuleList(nn.Linear(a, b) for a, b in zip(widths[:-1], widths[1:]))
        self.activations = nn.ModuleList(nn.PReLU(b) for b in hidden)
        self.out = nn.Linear(widths[-1], dim)

    def normalise(self, q: torch.Tensor) -> torch.Tensor:
        return (q - self.lower) / self.scale - 1.0

    def denormalise(self, x: torch.Tensor) -> torch.Tensor:
        return (x + 1.0) * self.scale + self.lower

    def step(self, current: torch.Tensor, target: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """Predicted normalised step ``[N, m]`` from normalised ``current`` and ``target``."""
        code = self.scenario_code.expand(len(current), -1)
        h = torch.cat([current, target, code], dim=1)
        keep = 1.0 - self.dropout
        for layer, act in zip(self.hidden, self.activations):
            h = act(layer(h))
            if self.dropout > 0:  # always on, also at planning time (see module docstring)
                mask = torch.rand(h.shape, generator=generator, dtype=h.dtype, device=h.device) < keep
                h = h * mask / keep
        return self.out(h)

    @torch.no_grad()
    def sample(self, current, target, generator: torch.Generator | None = None) -> torch.Tensor:
        """Next states ``[N, m]`` in C-space units for ``current``/``target`` of shape ``[N, m]``."""
        cur = self.normalise(torch.as_tensor(current, dtype=torch.float32).reshape(-1, self.dim))
        tgt = self.normalise(torch.as_tensor(target, dtype=torch.float32).reshape(-1, self.dim))
        return self.denormalise(cur + self.step(cur, tgt, generator))
