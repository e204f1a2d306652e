"""``parallel-l{N}-c{C}-v{V}``: the implicit parallel mechanism of OMPL's constrained-planning demo
``ConstrainedPlanningImplicitParallel``, a benchmark problem of Kingston, Moll & Kavraki,
"Exploring implicit spaces for constrained sampling-based planning" (IJRR 2019). Page:
``scenarios/docs/chain.md``; the machinery shared with the chain is
:mod:`cmpbench.scenarios.ball_mechanism`.

``C`` chains of ``N`` balls (``N`` odd) hang from the unit points ``o_c`` of the xy-plane at angles
``2πc/C``; their tips ``t_c`` lie at distance 1 from their centroid and, for ``C ≥ 4``, every four
consecutive tips are coplanar (``(t_{i+1} − t_i) × (t_{i+2} − t_i) · (t_{i+3} − t_i) = 0``). The
demo's start and goal are query ``ompl-0``.

**Queries of version 2: a minimum route length.** Nothing but the ground and the balls
themselves is in the way, so difficulty comes from distance: a pair is a query when its
endpoints are at least :data:`MIN_ROUTE` apart (C-space norm) — every path between them is at
least that long — the demo's own query's distance, rounded down.
"""
from __future__ import annotations

import numpy as np

from cmpbench.scenarios.ball_kernels import LINK
from cmpbench.scenarios.ball_mechanism import BallMechanism
from cmpbench.types import CmpbenchError

QUERY_SHA256 = {
    "parallel-l3-c4-v1": "aa002955df5e0b5765d92b72d82d456a94078a966ac0ac4006aeca8b58443156",
    "parallel-l3-c4-v2": "a15523a9b0b9160dd321a579cdedab4c78723b264aa970ad886a1f5b63ebe2ab",
}
FROZEN_CLASS_NAMES = {"parallel-l3-c4-v1": "ParallelL3C4"}
#: Least C-space distance between a version-2 query's endpoints.
MIN_ROUTE = 5.0


class ParallelScenario(BallMechanism):
    """OMPL's parallel mechanism: ``n_chains`` chains of ``links`` balls sharing a platform, query
    set ``version`` (a registered variant sets these class attributes; see ``cmpbench.registry``)."""

    links: int
    n_chains: int

    dials = ("links", "n_chains")

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        if all(hasattr(cls, dial) for dial in cls.dials):
            cls._name_variant(f"parallel-l{cls.links}-c{cls.n_chains}-v{cls.version}",
                              20261218 + 100 * cls.links + cls.n_chains, QUERY_SHA256, FROZEN_CLASS_NAMES)

    def __init__(self) -> None:
        N, C = self.links, self.n_chains
        if N % 2 == 0 or C < 3:
            raise CmpbenchError(f"parallel dials N={N}, C={C}: the demo needs an odd number of links and ≥ 3 chains")
        self.n_balls = N * C
        angles = 2 * np.pi * np.arange(C) / C
        self.offsets = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(C)])
        self.anchors = self.offsets
        nb = self.n_balls
        m = np.zeros((nb + C, nb + C))
        for c in range(C):
            for i in range(N):
                r, ball = c * N + i, c * N + i
                m[r, ball] = 1.0
                m[r, ball - 1 if i else nb + c] -= 1.0
        tips = [c * N + N - 1 for c in range(C)]
        for c in range(C):
            m[nb + c, tips] += 1.0 / C
            m[nb + c, tips[c]] -= 1.0
        self.norm_m, self.norm_c = m, np.ones(nb + C)
        self.coplanar = np.array([[tips[i], tips[i + 1], tips[i + 2], tips[i + 3]] for i in range(C - 3)],
                                 dtype=int).reshape(-1, 4)
        self.chains = [(c, list(range(c * N, (c + 1) * N))) for c in range(C)]
        per_ball = np.tile(np.arange(2, N + 2, dtype=float), C)
        self.bounds = np.repeat(per_ball, 3)[:, None] * np.array([-1.0, 1.0])
        self._setup()

    def demo_start_goal(self) -> tuple[np.ndarray, np.ndarray]:
        """The demo's ``getStart``/``getGoal`` (its goal for ``links = 7`` is a special shape;
        the sizes here use its general one)."""
        N = self.links
        angle = np.pi / 16
        start, goal = np.zeros((self.n_chains, N, 3)), np.zeros((self.n_chains, N, 3))
        up = np.array([0.0, 0.0, LINK])
        for c, o in enumerate(self.offsets):
            axis = np.array([-o[1], o[0], 0.0])                  # o turned by π/2 about z
            joint = o + _rotate(up, axis, angle)
            for i in range(N):
                start[c, i] = joint
                joint = joint + (up if i < N - 2 else _rotate(up, axis, -angle))
            joint = 2 * o
            for i in range(N // 2):
                goal[c, i] = joint
                joint = joint + o
            joint = joint + up - o
            for i in range(N // 2, N):
                goal[c, i] = joint
                joint = joint - o
        return start.ravel(), goal.ravel()

    def meets_query_rule(self, start: np.ndarray, goal: np.ndarray) -> bool:
        """A minimum route length: the endpoints at least :data:`MIN_ROUTE` apart."""
        return float(np.linalg.norm(goal - start)) >= MIN_ROUTE


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' rotation of ``v`` about the unit ``axis``."""
    return v * np.cos(angle) + np.cross(axis, v) * np.sin(angle) + axis * (axis @ v) * (1 - np.cos(angle))
