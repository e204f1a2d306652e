"""Training data: configurations on and near the manifold, start/goal pairs and speed labels.

No expert paths: only samples and their distances. Pairs mix on–on, on–off and off–off
endpoints; a fraction of them are *local* (the goal is one of the start's nearest samples),
because the CPU probe found that with uniformly random pairs almost no pair is short, τ(q, q)
collapses and T overestimates the geodesic 1.5–15×.

The obstacles must appear in the data, or the field cannot learn them: ``sample_on_manifold``
keeps only collision-free configurations, so on geometric-obstacles 0.6 % of its endpoints
lay inside a box and the learned T ignored the walls. A share ``obstacle_fraction`` of the
manifold samples is therefore drawn on the manifold *without* the collision check, in a band
around and inside the obstacles (P-NTFields' ``offset < d_c < margin`` rule, here
``-margin < d_c < margin`` with ``margin = obstacle_margin · ε``; ``d_c`` is
:meth:`Scenario.obstacle_distance`, on the arms pybullet's distance), and a share ``crossing_fraction`` of the pairs joins endpoints
whose straight segment passes through an obstacle (the long-range pairs that teach a detour).
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np
import torch

from cmpbench.scenario import Scenario
from cmpbench.types import CmpbenchError
from cmpbench.planners.cntfields.config import CNTFieldsConfig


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
    return _labels_and_clearance(scenario, q, config, chunk)[0]


def _labels_and_clearance(scenario: Scenario, q: np.ndarray, config: CNTFieldsConfig,
                          chunk: int = 4096) -> tuple[np.ndarray, np.ndarray]:
    """``S*`` and ``d_c`` in one pass. ``d_c`` is :meth:`Scenario.obstacle_distance`, capped
    where it no longer changes the label (``max(ε, d_max)``): on the arms pybullet's distance,
    about 0.6 ms per state, because the conservative torch bound labelled 21–28 % of valid
    manifold samples as colliding."""
    out, clear = [], []
    cap = max(config.epsilon, config.d_max)
    with torch.no_grad():
        for i in range(0, len(q), chunk):
            qt = torch.as_tensor(q[i:i + chunk], dtype=torch.float64)
            dm = torch.as_tensor(scenario.manifold_distance_torch(qt), dtype=torch.float64).reshape(-1)
            dc = torch.as_tensor(scenario.obstacle_distance(q[i:i + chunk], cap), dtype=torch.float64).reshape(-1)
            if config.speed_model == "cntfields":
                s = speed_cntfields(dm, dc, config.epsilon, config.lam, config.speed_floor)
            else:
                s = speed_pntfields(dm, dc, config.d_min, config.d_max)
            out.append(s.numpy())
            clear.append(dc.numpy())
    return np.concatenate(out), np.concatenate(clear)


@dataclasses.dataclass
class Dataset:
    starts: np.ndarray        # [P, m]
    goals: np.ndarray         # [P, m]
    speed_start: np.ndarray   # [P]
    speed_goal: np.ndarray    # [P]
    seconds: float            # data generation time
    stats: dict = dataclasses.field(default_factory=dict)   # what the data covers (checkpoint JSON)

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


def _nearest(points: np.ndarray, queries: np.ndarray, k: int) -> np.ndarray:
    """Indices ``[Q, k]`` of the ``k`` nearest ``points`` of each query (k-d tree). IK samplers
    return many identical configurations, on which a k-d tree can recurse until the stack
    overflows (seen on cup-v1), so the tree is built on points moved by a jitter far below any
    scenario's resolution (1e-9 of the bounds' scale); brute force took 10 s for 30k × 20k."""
    from scipy.spatial import cKDTree

    scale = float(np.ptp(points, axis=0).max()) or 1.0
    jitter = np.random.default_rng(0).normal(scale=1e-9 * scale, size=points.shape)
    return cKDTree(points + jitter).query(queries, k=k)[1].reshape(len(queries), k)


def near_obstacles(scenario: Scenario, on: np.ndarray, n: int, config: CNTFieldsConfig,
                    rng: np.random.Generator) -> np.ndarray:
    """Up to ``n`` manifold configurations with ``|d_c| < margin``, collisions allowed: valid
    samples moved along a random tangent direction by up to ``obstacle_step`` and projected
    back onto the manifold (``scenario.project``, which ignores obstacles). Empty where the
    scenario has no obstacles (``d_c = +inf``)."""
    margin = config.obstacle_margin * config.epsilon
    if n <= 0 or not np.isfinite(scenario.clearance_numpy(on[:8])).any():
        return np.empty((0, scenario.dim))
    lo, hi = scenario.bounds[:, 0], scenario.bounds[:, 1]
    found: list[np.ndarray] = []
    count = 0
    for _ in range(config.obstacle_rounds):
        base = on[rng.integers(len(on), size=2 * n)]
        direction = scenario.tangent_projection(base, rng.normal(size=base.shape))
        direction /= np.maximum(np.linalg.norm(direction, axis=1, keepdims=True), 1e-12)
        moved = np.clip(base + config.obstacle_step * rng.random((len(base), 1)) * direction, lo, hi)
        projected = [scenario.project(q) for q in moved]
        cand = np.array([q for q, ok in projected if ok]).reshape(-1, scenario.dim)
        cand = cand[scenario.in_bounds(cand)]
        if len(cand):
            cand = cand[np.abs(scenario.obstacle_distance(cand, margin)) < margin]
        found.append(cand)
        count += len(cand)
        if count >= n:
            break
    return np.concatenate(found)[:n]


def _crossing_pairs(scenario: Scenario, points: np.ndarray, n: int, rng: np.random.Generator,
                    checks: int = 16, rounds: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Up to ``n`` index pairs into ``points`` whose straight segment enters an obstacle
    (``d_c < 0`` at one of ``checks`` interior points): endpoints on opposite sides of a wall."""
    got_a, got_b, count = [], [], 0
    t = np.linspace(0, 1, checks + 2)[1:-1]
    for _ in range(rounds):
        if count >= n:
            break
        ia, ib = rng.integers(len(points), size=(2, 4 * n))
        seg = points[ia, None] + t[None, :, None] * (points[ib] - points[ia])[:, None]
        inside = (scenario.obstacle_distance(seg.reshape(-1, scenario.dim), 1.0).reshape(len(ia), checks) < 0).any(1)
        got_a.append(ia[inside])
        got_b.append(ib[inside])
        count += int(inside.sum())
    if not got_a:
        return np.empty(0, int), np.empty(0, int)
    return np.concatenate(got_a)[:n], np.concatenate(got_b)[:n]


def speed_histogram(speeds: np.ndarray) -> dict:
    """Share of training endpoints with ``S*`` below 0.1 and 0.5, and a 10-bin histogram."""
    counts, _ = np.histogram(speeds, bins=10, range=(0.0, 1.0))
    return {"share_below_0.1": float(np.mean(speeds < 0.1)), "share_below_0.5": float(np.mean(speeds < 0.5)),
            "histogram_0_to_1_10_bins": [int(c) for c in counts]}


def generate(scenario: Scenario, config: CNTFieldsConfig, rng: np.random.Generator) -> Dataset:
    """Sample, pair and label; the whole of it is the "data generation time"."""
    t0 = time.perf_counter()
    n_obstacle = int(round(config.obstacle_fraction * config.n_samples))
    on = scenario.sample_on_manifold(config.n_samples - n_obstacle, rng)
    if len(on) < 2:
        raise CmpbenchError(f"{scenario.id}.sample_on_manifold returned {len(on)} samples; need at least 2")
    near = near_obstacles(scenario, on, n_obstacle, config, rng)
    pool = np.concatenate([on, near])
    n = config.n_pairs
    i_start = rng.integers(len(pool), size=n)
    i_goal = rng.integers(len(pool), size=n)
    n_local = int(round(config.local_fraction * n))
    if n_local:
        k = min(config.local_neighbours + 1, len(pool))
        nbrs = _nearest(pool, pool[i_start[:n_local]], k)
        i_goal[:n_local] = nbrs[np.arange(n_local), rng.integers(1, k, size=n_local)]
    n_cross = 0
    if config.crossing_fraction > 0 and len(near):
        ca, cb = _crossing_pairs(scenario, pool, int(round(config.crossing_fraction * n)), rng)
        n_cross = len(ca)
        i_start[n_local:n_local + n_cross], i_goal[n_local:n_local + n_cross] = ca, cb
    starts, goals = pool[i_start].copy(), pool[i_goal].copy()
    for ends in (starts, goals):
        off = rng.random(n) < config.off_fraction
        ends[off] = _perturb(scenario, ends[off], config, rng)
    speeds, clearance = _labels_and_clearance(scenario, np.concatenate([starts, goals]), config)
    stats = {"n_manifold_valid": len(on), "n_near_obstacles": len(near), "n_local_pairs": n_local,
             "n_crossing_pairs": n_cross, "share_endpoints_in_collision": float(np.mean(clearance <= 0)),
             "pair_length_quartiles": [float(x) for x in np.quantile(np.linalg.norm(starts - goals, axis=1), [0.25, 0.5, 0.75])],
             **speed_histogram(speeds)}
    return Dataset(starts, goals, speeds[:n], speeds[n:], time.perf_counter() - t0, stats)
