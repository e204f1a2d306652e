"""What the sampling planners share, in one place: the edge check they prove paths with, the
projection of a scenario or stage, the search tree, and the sequence of stage problems on a
sequenced manifold.

*Edges.* The validator judges every straight segment between consecutive waypoints with the
scenario's certified check (:meth:`cmpbench.scenario.Scenario.certify_segments`); a planner
whose edges passed the same check returns paths the judge accepts. :func:`edge_failures` and
:func:`edges_free` are that check, batched.

*Sequenced manifolds* (a scenario declaring the ``staged`` capability, e.g. ``geometric-v1``,
a union of surfaces): the union is not a manifold (its Jacobian jumps where two stages meet,
which breaks charts and stalls Newton projection there), so :func:`plan_stages` plans it as one
problem per stage, from the stage of the start to the stage of the goal, each from the current
state to a few valid points where the stage meets the next (:func:`transition_points`); the
point reached starts the next stage.

Path length and linear densification belong to the judge (:mod:`cmpbench.validator`): planners
use the same functions, re-exported here.
"""
from __future__ import annotations

import inspect
import math
import time
from typing import Any, Callable

import numpy as np

from cmpbench.scenario import Scenario
from cmpbench.validator import densify, path_length

__all__ = ["EDGE_BATCH", "TRANSITION_ATTEMPTS", "Projector", "Tree", "densify", "edge_failures", "edges_free",
           "path_length", "plan_stages", "projector", "stage_sequence", "transition_points"]

#: Edges proven per call of the scenario's segment check: batches amortise its per-call cost,
#: and a refuted edge early in a long walk spares proving the rest.
EDGE_BATCH = 16
#: Draws of transition points for one stage problem before giving up.
TRANSITION_ATTEMPTS = 20

Projector = Callable[[np.ndarray], tuple[np.ndarray, bool]]


# ------------------------------------------------------------------------------ edges
def edge_failures(scenario: Scenario, states: np.ndarray, edges) -> list[bool]:
    """Whether the scenario's certified segment check refutes the edges ``states[k] →
    states[k + 1]`` for ``k`` in ``edges`` (one batched call): True where refuted or not
    certifiable."""
    states, edges = np.asarray(states, dtype=np.float64), np.asarray(list(edges), dtype=np.int64)
    if not len(edges):
        return []
    return [bool(reason) for reason in scenario.certify_segments(states[edges], states[edges + 1])]


def edges_free(scenario: Scenario, states: np.ndarray, deadline: float = math.inf) -> bool:
    """Whether every edge between consecutive ``states`` passes the certified segment check, in
    batches of :data:`EDGE_BATCH` along the walk, stopping at the first refuted one; False once
    ``deadline`` has passed."""
    n = len(states) - 1
    for c in range(0, n, EDGE_BATCH):
        if time.perf_counter() > deadline or any(edge_failures(scenario, states, range(c, min(c + EDGE_BATCH, n)))):
            return False
    return True


# ------------------------------------------------------------------------- projection
def projector(source: Any, tol: float, max_iter: int = 50) -> Projector:
    """``q → (q', converged)`` for a scenario or a stage: its own ``project``, called with the
    ``tol`` and ``max_iter`` it takes (a stage's closed form takes neither); one state ``[m]``
    at a time."""
    params = inspect.signature(source.project).parameters
    kwargs = {k: v for k, v in (("tol", tol), ("max_iter", max_iter)) if k in params}
    project = source.project

    def run(q: np.ndarray) -> tuple[np.ndarray, bool]:
        out = project(q, **kwargs)
        q_new, ok = out if isinstance(out, tuple) else (out, True)
        return np.asarray(q_new, dtype=np.float64), bool(ok)
    return run


# ------------------------------------------------------------------------------- tree
class Tree:
    """A search tree: nodes in a growing array with parent links (−1 at roots; a goal tree may
    have several roots) and, per node, whether the edge to its parent has been proven (lazy
    planners prove edges only when a path uses them). Nearest neighbours by brute force, which
    beats building an index at the thousands of nodes these trees reach."""

    def __init__(self, roots: np.ndarray) -> None:
        roots = np.atleast_2d(np.asarray(roots, dtype=np.float64))
        self.nodes = np.empty((max(256, 2 * len(roots)), roots.shape[1]))
        self.parent = np.full(len(self.nodes), -1, dtype=np.int64)
        self.proven = np.ones(len(self.nodes), dtype=bool)
        self.nodes[: len(roots)] = roots
        self.n = self.n_roots = len(roots)

    def add(self, q: np.ndarray, parent: int, proven: bool = True) -> int:
        """Append ``q`` below ``parent``; returns its index."""
        if self.n == len(self.nodes):
            self.nodes = np.concatenate([self.nodes, np.empty_like(self.nodes)])
            self.parent = np.concatenate([self.parent, np.full(len(self.parent), -1, dtype=np.int64)])
            self.proven = np.concatenate([self.proven, np.ones(len(self.proven), dtype=bool)])
        self.nodes[self.n], self.parent[self.n], self.proven[self.n] = q, parent, proven
        self.n += 1
        return self.n - 1

    def add_chain(self, states: list[np.ndarray], parent: int, proven: bool = True) -> int:
        """Append ``states`` as a chain below ``parent``; returns the last one's index."""
        for q in states:
            parent = self.add(q, parent, proven)
        return parent

    @property
    def newest(self) -> np.ndarray:
        return self.nodes[self.n - 1]

    def nearest(self, q: np.ndarray) -> int:
        diff = self.nodes[: self.n] - q
        return int(np.einsum("ij,ij->i", diff, diff).argmin())

    def prune(self, i: int) -> None:
        """Cut node ``i`` and everything below it out of the tree (its edge was refuted): they
        move to infinity, where no nearest-neighbour query finds them."""
        cut = np.zeros(self.n, dtype=bool)
        cut[i] = True
        while True:
            below = cut[self.parent[: self.n]] & (self.parent[: self.n] >= 0) & ~cut
            if not below.any():
                break
            cut |= below
        self.nodes[: self.n][cut] = np.inf

    def branch(self, i: int) -> list[int]:
        """Node indices from ``i`` up to its root."""
        out = []
        while i >= 0:
            out.append(i)
            i = int(self.parent[i])
        return out

    def states_to(self, i: int) -> np.ndarray:
        """The states from the root down to node ``i``, ``[T, m]``."""
        return self.nodes[self.branch(i)[::-1]]


# ---------------------------------------------------------------- sequenced manifolds
def stage_sequence(scenario: Scenario, start: np.ndarray, goal: np.ndarray) -> list[int]:
    """Indices of the stages from the start's to the goal's, in order."""
    a, b = (int(i) for i in np.asarray(scenario.stage_index(np.stack([start, goal]))).reshape(-1))
    return list(range(a, b + 1)) if b >= a else list(range(a, b - 1, -1))


def transition_points(scenario: Scenario, i: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """Up to ``n`` valid points where stage ``i`` meets stage ``i + 1`` (``[k, m]``, ``k = 0``
    when :data:`TRANSITION_ATTEMPTS` draws of ``4 n`` found none)."""
    for _ in range(TRANSITION_ATTEMPTS):
        pts = np.asarray(scenario.sample_transition(i, 4 * n, rng), float)
        pts = pts[scenario.is_valid(pts)][:n]
        if len(pts):
            return pts
    return np.empty((0, scenario.dim))


PieceSolver = Callable[[Any, np.ndarray, np.ndarray], tuple["np.ndarray | None", str]]


def plan_stages(scenario: Scenario, start: np.ndarray, goal: np.ndarray, rng: np.random.Generator, *,
                staged: bool, n_transitions: int, solve_piece: PieceSolver) -> tuple[list[np.ndarray], str]:
    """Plan ``start → goal`` as a sequence of stage problems (or as one problem on the whole
    scenario when ``staged`` is False). ``solve_piece(source, current, goals)`` plans on
    ``source`` (a stage, or the scenario) from ``current`` to any of ``goals`` and returns the
    path ``[T, m]`` (``current`` first, a goal last) or None with why not. Returns the pieces
    (each starting where the previous ended) and ``''``, or the pieces so far and why the
    sequence failed."""
    order, sources = [0], [scenario]
    if staged:
        order = stage_sequence(scenario, start, goal)
        sources = [scenario.stages[i] for i in order]
    pieces: list[np.ndarray] = []
    current = np.asarray(start, float)
    for n, source in enumerate(sources):
        if n == len(sources) - 1:
            goals = np.asarray(goal, float)[None]
        else:
            goals = transition_points(scenario, min(order[n], order[n + 1]), n_transitions, rng)
            if len(goals) == 0:
                return pieces, (f"no valid transition point between stages {order[n]} and {order[n + 1]} "
                                f"in {TRANSITION_ATTEMPTS} draws")
        piece, why = solve_piece(source, current, goals)
        if piece is None:
            return pieces, f"{why} on stage problem {n + 1} of {len(sources)}"
        pieces.append(piece)
        current = piece[-1]
    return pieces, ""
