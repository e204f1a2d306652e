"""Training data: configurations on and near the manifold, start/goal pairs and speed labels.

No expert paths: only samples and their distances. Pairs mix on–on, on–off and off–off
endpoints; a fraction of them are *local* (the goal is one of the start's nearest samples),
because the CPU probe found that with uniformly random pairs almost no pair is short, τ(q, q)
collapses and T overestimates the geodesic 1.5–15×.
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np
import torch

from cmpbench.scenario import Scenario
from cmpbench.types import CmpbenchError
from planners.cntfields.config import CNTFieldsConfig


def speed_cntfields(d_manifold: torch.Tensor, clearance: torch.Tensor, epsilon: float, lam: float,
                    floor: float = 0.0) -> torch.Tensor:
    """Paper eq. 7–8: ``d = max(d_M, ε − d_c)``, ``S* = exp(−d² / (λ ε²))`` (≥ ``floor``).
    High speed on the collision-free manifold, decaying off it and within ε of obstacles."""
    d = torch.maximum(d_manifold, epsilon - clearance)
    return torch.exp(-d ** 2 / (lam * epsilon ** 2)).clamp_min(floor)


def speed_pntfields(d_manifold: torch.Tensor, clearance: torch.Tensor, d_min: float, d_max: float) -> torch.Tensor:
    """P-NTFields' clipped linear speed ``S* = clip(d, d_min, d_max) / d_max`` where ``d`` is the
    distance to the nearest "obstacle" — here the manifold surface itself (and any real
    obstacle): *low* speed on the manifold, the reading of the paper's ablation."""
    d = torch.minimum(d_manifold, clearance)
    return d.clamp(d_min, d_max) / d_max


def speed_labels(scenario: Scenario, q: np.ndarray, config: CNTFieldsConfig, chunk: int = 4096) -> np.ndarray:
    """``S*`` for configurations ``[N, m]`` under the configured speed model."""
    out = []
    with torch.no_grad():
        for i in range(0, len(q), chunk):
            qt = torch.as_tensor(q[i:i + chunk], dtype=torch.float64)
            dm = torch.as_tensor(scenario.manifold_distance_torch(qt), dtype=torch.float64).reshape(-1)
            dc = torch.as_tensor(scenario.clearance(qt), dtype=torch.float64).reshape(-1)
            if config.speed_model == "cntfields":
                s = speed_cntfields(dm, dc, config.epsilon, config.lam, config.speed_floor)
            else:
                s = speed_pntfields(dm, dc, config.d_min, config.d_max)
            out.append(s.numpy())
    return np.concatenate(out)


@dataclasses.dataclass
class Dataset:
    starts: np.ndarray        # [P, m]
    goals: np.ndarray         # [P, m]
    speed_start: np.ndarray   # [P]
    speed_goal: np.ndarray    # [P]
    seconds: float            # data generation time

    def __len__(self) -> int:
        return len(self.starts)


def _perturb(scenario: Scenario, base: np.ndarray, config: CNTFieldsConfig, rng: np.random.Generator) -> np.ndarray:
    """Move each configuration by a random isotropic offset of norm < δ_sample, inside the
    bounds. Where ``d_M`` is not a Euclidean distance (an arm's tilt angle) the offset's norm
    does not bound it, so offsets with ``d_M ≥ δ_sample`` are halved until they comply."""
    direction = rng.normal(size=base.shape)
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    offset = config.delta_sample * rng.random((len(base), 1)) * direction
    lo, hi = scenario.bounds[:, 0], scenario.bounds[:, 1]
    out = np.clip(base + offset, lo, hi)
    bad = np.flatnonzero(scenario.manifold_distance(out) >= config.delta_sample)
    for _ in range(8):
        if not len(bad):
            break
        offset[bad] *= 0.5
        out[bad] = np.clip(base[bad] + offset[bad], lo, hi)
        bad = bad[scenario.manifold_distance(out[bad]) >= config.delta_sample]
    out[bad] = base[bad]
    return out


def _nearest(points: np.ndarray, queries: np.ndarray, k: int, chunk: int = 1024) -> np.ndarray:
    """Indices ``[Q, k]`` of the ``k`` nearest ``points`` of each query (brute force, chunked):
    IK samplers return many identical configurations, on which a k-d tree can recurse until
    the stack overflows (seen on cup-v1)."""
    pts = torch.as_tensor(points, dtype=torch.float64)
    out = [torch.cdist(torch.as_tensor(queries[i:i + chunk], dtype=torch.float64), pts).topk(k, largest=False).indices
           for i in range(0, len(queries), chunk)]
    return torch.cat(out).numpy()


def generate(scenario: Scenario, config: CNTFieldsConfig, rng: np.random.Generator) -> Dataset:
    """Sample, pair and label; the whole of it is the "data generation time"."""
    t0 = time.perf_counter()
    on = scenario.sample_on_manifold(config.n_samples, rng)
    if len(on) < 2:
        raise CmpbenchError(f"{scenario.id}.sample_on_manifold returned {len(on)} samples; need at least 2")
    n = config.n_pairs
    i_start = rng.integers(len(on), size=n)
    i_goal = rng.integers(len(on), size=n)
    n_local = int(round(config.local_fraction * n))
    if n_local:
        k = min(config.local_neighbours + 1, len(on))
        nbrs = _nearest(on, on[i_start[:n_local]], k)
        i_goal[:n_local] = nbrs[np.arange(n_local), rng.integers(1, k, size=n_local)]
    starts, goals = on[i_start].copy(), on[i_goal].copy()
    for ends in (starts, goals):
        off = rng.random(n) < config.off_fraction
        ends[off] = _perturb(scenario, ends[off], config, rng)
    speeds = speed_labels(scenario, np.concatenate([starts, goals]), config)
    return Dataset(starts, goals, speeds[:n], speeds[n:], time.perf_counter() - t0)
