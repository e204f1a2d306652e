"""A minimal scenario: copy this file into your package, rename the class and id, describe your
manifold. Its frozen queries live in ``queries/<id>.json`` inside your package (found beside
this module or in a package folder above it), so they ship with it.

Register it in your package's pyproject.toml (and ship the query file as package data)::

    [project.entry-points."cmpbench.scenarios"]
    my-circle-v1 = "my_package.my_scenario:MyCircleScenario"

    [tool.setuptools.package-data]
    my_package = ["queries/*.json"]

then install the package into cmpbench's environment (``.venv/bin/pip install -e .``), write the
queries, pin their sha256 and check the scenario before benchmarking::

    .venv/bin/cmpbench queries my-circle-v1 --write
    .venv/bin/cmpbench check scenario my-circle-v1
"""
import numpy as np
import torch

from cmpbench import Scenario
from cmpbench.queries import random_pairs


class MyCircleScenario(Scenario):
    """The unit circle in the plane: one implicit row ``F(q) = ‖q‖ − 1``, no obstacles."""

    id = "my-circle-v1"
    capabilities = frozenset({"implicit_constraint"})   # what planners may rely on
    manifold_lipschitz = 1.0                             # d_M is 1-Lipschitz: the validator certifies segments
    query_sha256 = None                                  # pin what `cmpbench queries my-circle-v1 --write` prints

    def __init__(self):
        self.dim, self.constraint_dim = 2, 1
        self.bounds = np.array([[-1.5, 1.5]] * 2)
        self.tolerance = 0.02      # max d_M along a path for success
        self.resolution = 0.01     # the validator's step along a path
        self.goal_radius = 0.05

    def manifold_distance_torch(self, q: torch.Tensor) -> torch.Tensor:
        return (q.norm(dim=-1) - 1.0).abs()

    def constraint(self, q: np.ndarray) -> np.ndarray:
        return np.linalg.norm(q, axis=-1, keepdims=True) - 1.0

    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        return (q / np.linalg.norm(q, axis=-1, keepdims=True))[..., None, :]

    def sample_on_manifold(self, n: int, rng: np.random.Generator) -> np.ndarray:
        angle = rng.uniform(-np.pi, np.pi, n)
        return np.stack([np.cos(angle), np.sin(angle)], axis=1)

    def generate_queries(self) -> dict:
        rng = np.random.default_rng(0)   # the file must regenerate byte for byte from this seed
        return {"scenario": self.id, "seed": 0, "generator": "random_pairs",
                "splits": {"test": random_pairs(self, rng, 5, "test", min_separation=0.5),
                           "train": random_pairs(self, rng, 5, "train")}}
