"""``sphere-v1``: the unit sphere in R³ with an equatorial band obstacle that has one gap.

The exact-answer scenario: geodesics are great-circle arcs, so a pole-to-pole path
through the gap has length π and margin 0. The band blocks most great circles between the
hemispheres, so a planner that ignores obstacles fails on most cross-hemisphere queries while a
planner that routes through the gap succeeds: tables on this scenario show both outcomes.

Obstacle: ``O = {|z| < BAND_HALF_HEIGHT} ∩ {|azimuth| > GAP_HALF_ANGLE} ∩ {0.8 < ‖q‖ < 1.2}``
(a thick ring around the equator, open between azimuths ±GAP_HALF_ANGLE around +x).
"""
from __future__ import annotations

from functools import cached_property

import numpy as np
import torch

from cmpbench.queries import query_record, random_pairs
from cmpbench.scenario import Scenario
from cmpbench.scenarios.hard_splits import band_blocks_great_circle, hard_queries

BAND_HALF_HEIGHT = 0.15
GAP_HALF_ANGLE = 0.35
SHELL = (0.8, 1.2)
QUERY_SEED = 20261214


class SphereScenario(Scenario):
    id = "sphere-v1"
    capabilities = frozenset({"implicit_constraint", "sphere", "obstacles", "own_projection"})
    manifold_lipschitz = 1.0     # d_M = |‖q‖ − 1| is 1-Lipschitz: certified segments (cmpbench.certify)
    query_sha256 = "4826d185df573f719241587cec216476389fe753634b01962035119b8be8703d"

    def __init__(self) -> None:
        self.dim, self.constraint_dim = 3, 1
        self.bounds = np.array([[-1.5, 1.5]] * 3)
        self.tolerance = 0.02
        self.resolution = 0.01
        self.goal_radius = 0.05

    def manifold_distance_torch(self, q: torch.Tensor) -> torch.Tensor:
        return (q.norm(dim=-1) - 1.0).abs()

    def manifold_distance_numpy(self, q: np.ndarray) -> np.ndarray:
        return np.abs(np.linalg.norm(q, axis=-1) - 1.0)

    def constraint(self, q: np.ndarray) -> np.ndarray:
        return np.linalg.norm(q, axis=-1, keepdims=True) - 1.0

    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        return (q / np.linalg.norm(q, axis=-1, keepdims=True))[..., None, :]

    def project(self, q, *, tol=None, max_iter=50):
        norm = float(np.linalg.norm(q))
        if norm < 1e-9:
            return np.asarray(q, float), False
        return np.asarray(q, float) / norm, True

    def clearance(self, q: torch.Tensor) -> torch.Tensor:
        """Max of the signed distances of the three sets whose intersection is ``O``: a lower
        bound on the true clearance outside ``O`` (conservative), negative inside."""
        rho_xy = q[..., :2].norm(dim=-1)
        azimuth = torch.atan2(q[..., 1], q[..., 0]).abs()
        out_band = q[..., 2].abs() - BAND_HALF_HEIGHT
        ang = (GAP_HALF_ANGLE - azimuth).clamp(-torch.pi / 2, torch.pi / 2)
        in_gap = rho_xy * torch.sin(ang)
        r = q.norm(dim=-1)
        out_shell = torch.maximum(SHELL[0] - r, r - SHELL[1])
        return torch.maximum(torch.maximum(out_band, in_gap), out_shell)

    def clearance_numpy(self, q: np.ndarray) -> np.ndarray:
        """:meth:`clearance` in numpy (the certified segment check's free radius): each of the
        three terms is a lower bound on the distance to its set, so their max bounds the
        distance to ``O``, their intersection."""
        azimuth = np.abs(np.arctan2(q[:, 1], q[:, 0]))
        in_gap = np.hypot(q[:, 0], q[:, 1]) * np.sin(np.clip(GAP_HALF_ANGLE - azimuth, -np.pi / 2, np.pi / 2))
        r = np.linalg.norm(q, axis=1)
        return np.maximum.reduce([np.abs(q[:, 2]) - BAND_HALF_HEIGHT, in_gap, np.maximum(SHELL[0] - r, r - SHELL[1])])

    def collision_free(self, q: np.ndarray) -> np.ndarray:
        azimuth = np.abs(np.arctan2(q[:, 1], q[:, 0]))
        r = np.linalg.norm(q, axis=1)
        inside = (np.abs(q[:, 2]) < BAND_HALF_HEIGHT) & (azimuth > GAP_HALF_ANGLE) & (r > SHELL[0]) & (r < SHELL[1])
        return ~inside

    def sample_on_manifold(self, n: int, rng: np.random.Generator) -> np.ndarray:
        out = np.empty((0, 3))
        while len(out) < n:
            x = rng.normal(size=(2 * n, 3))
            x /= np.linalg.norm(x, axis=1, keepdims=True)
            out = np.concatenate([out, x[self.collision_free(x)]])
        return out[:n]

    # ----------------------------------------------------------- hard split and references
    hard_min_separation = 0.5

    def is_hard_query(self, start: np.ndarray, goal: np.ndarray) -> bool:
        """*Band in the way*: the shorter great-circle arc crosses the band."""
        return band_blocks_great_circle(self, start, goal)

    def reference_method(self) -> dict:
        from cmpbench.references import SPHERE_SPACINGS

        return {"method": "great-circle arc where it is free (exact); else graph search on a 256 x 128 "
                          "azimuth/polar grid round the band, pulled taut", "spacing": SPHERE_SPACINGS[-1],
                "accuracy": "exact / chord polyline at 0.01 rad: -4e-6 relative on free pairs (tested)"}

    def reference_length(self, start: np.ndarray, goal: np.ndarray) -> float:
        from cmpbench.references import SPHERE_SPACINGS, graph_route_length, great_circle_length

        if not band_blocks_great_circle(self, start, goal):
            return great_circle_length(start, goal)
        return graph_route_length(self, self._reference_graph, start, goal, SPHERE_SPACINGS)

    @cached_property
    def _reference_graph(self):
        from cmpbench.references import sphere_graph

        return sphere_graph(self)

    def generate_queries(self) -> dict:
        rng = np.random.default_rng(QUERY_SEED)
        test = [query_record("pole-to-pole", [0, 0, 1], [0, 0, -1])]
        test += random_pairs(self, rng, 29, "test", min_separation=0.5)
        return {"scenario": self.id, "seed": QUERY_SEED, "generator": "scenarios.sphere:SphereScenario.generate_queries",
                "splits": {"test": test,
                           "train": random_pairs(self, rng, 50, "train", min_separation=0.5),
                           "warmup": random_pairs(self, rng, 5, "warmup", min_separation=0.5),
                           "hard": hard_queries(self, QUERY_SEED)}}
