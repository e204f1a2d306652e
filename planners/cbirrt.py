"""``cbirrt``: the Constrained Bidirectional RRT of Berenson, Srinivasa, Ferguson & Kuffner,
"Manipulation planning on constraint manifolds" (ICRA 2009) — the paper's *CBiRRT* row.

Two trees grow from the start and the goal. Each iteration draws an *unconstrained* uniform
sample in the box ``Q`` (with probability ``goal_bias``: a root of the other tree), extends
the active tree's nearest node towards it with *ConstrainedExtend*
(:class:`cmpbench.planners._shortcut.ConstrainedExtender`: steps of ``step``, each projected onto the
manifold and kept if the edge is valid), then extends the other tree from its nearest node
towards the last state reached, the same way (the *connect*); the trees meet when that
extension reaches the state; then the trees swap roles. The joined path is shortened by
``shortcut_iterations`` constrained shortcuts (:func:`cmpbench.planners._shortcut.shortcut`; shared
among the stage pieces of a sequenced manifold by their lengths), inside the same budget;
``shortcut_iterations=0`` returns the first solution.

**Edges.** Every edge of a returned path has passed the scenario's segment check
(:meth:`cmpbench.scenario.Scenario.certify_segments`) — the check the validator judges
paths with. With ``lazy=True`` (the default) the trees grow with a check of
each new *state* only, and the edges of a path found are proven when it is found (in batches;
a refuted edge cuts its subtree out of the tree and the search goes on). Proving an edge on the
arm (pybullet distance bounds, bisected) costs many state checks, and most tree
edges never end up on a path: lazy checking (as in Bohlin & Kavraki's Lazy PRM) keeps the
search's cost where the path is. ``lazy=False`` proves every edge as it is grown, as the
original does.

**Sequenced manifolds** (``geometric-v1``, whose manifold is a union of stages) are planned as
the OMPL adapter does (see :mod:`cmpbench.planners.ompl_constrained`): one stage problem per stage from
the start's stage to the goal's, the goal tree of each rooted at ``n_transitions`` valid
points where the stage meets the next; the transition point reached starts the next stage.
Each stage's piece is shortcut on its own stage; then shortcuts across each meeting point
(:func:`cmpbench.planners._shortcut.shortcut_transition`, ``shortcut_iterations / 2`` tries each) move
the point where two pieces meet, which the first solution picks among random transition points.
``sequence="union"`` plans on the union at once instead, through the scenario's own projection
(the exact closest point on the union), as Englert et al.'s CBiRRT does with its
nearest-manifold projection; on the train queries of both geometric scenarios it gave no
shorter paths than the stage problems (7.77 vs 7.73, 10.20 vs 9.76), so it is not the default.

**What differs from the OpenRAVE implementation** (Berenson's ``cbirrt2`` plugin): the
projection is the scenario's own ``project`` (Newton with joint-limit clamping on the arm, a
closed form elsewhere) instead of the Task Space Region Jacobian pseudo-inverse; constraints
are the scenario's implicit rows instead of TSR chains; there is no TSR-based goal sampling
(the goal is a configuration); nearest neighbours use the Euclidean joint distance with no
joint weights; edges are proven lazily by default (above); shortcutting draws two random path
states (not random path parameters) and keeps a shortcut only when it is shorter.

Extras: ``first_solution_s`` and ``first_solution_length`` (before shortcutting),
``shortcut_s``, ``shortcuts`` (taken), ``nodes``, the extender's call counts (``project``,
``segment``) and the seconds spent in segment checks (``segment_s``).
"""
from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from cmpbench.planner import Planner
from cmpbench.scenario import Scenario
from cmpbench.types import Budget, CmpbenchError, PlanResult, Query
from cmpbench.planners._shortcut import ConstrainedExtender, shortcut, shortcut_transition, walker
from cmpbench.planners.common import Tree, path_length, plan_stages, projector

#: Seconds kept back from the budget for assembling the path.
TIME_MARGIN_S = 0.02
SEQUENCE_MODES = ("stages", "union")
#: Lazily grown edges proven per batch when a path is found.
PROOF_CHUNK = 16


class CBiRRTPlanner(Planner):
    id = "cbirrt"
    capabilities = frozenset({"implicit_constraint"})

    def __init__(self, *, step: float | None = None, goal_bias: float = 0.05, min_progress: float = 0.1,
                 tolerance: float | None = None, max_iterations: int = 50, shortcut_iterations: int = 100,
                 n_transitions: int = 8, lazy: bool = True, sequence: str = "stages") -> None:
        if step is not None and step <= 0:
            raise CmpbenchError(f"cbirrt: step must be > 0, got {step}")
        if not 0.0 <= goal_bias < 1.0:
            raise CmpbenchError(f"cbirrt: goal_bias must be in [0, 1), got {goal_bias}")
        if shortcut_iterations < 0:
            raise CmpbenchError(f"cbirrt: shortcut_iterations must be ≥ 0 (0: no shortcutting), "
                                f"got {shortcut_iterations}")
        if sequence not in SEQUENCE_MODES:
            raise CmpbenchError(f"cbirrt: sequence must be one of {', '.join(SEQUENCE_MODES)}, got {sequence!r}")
        self.step = step                        # extension step; None: the scenario's resolution
        self.goal_bias = goal_bias              # chance that a tree extends towards the other's root
        self.min_progress = min_progress        # least progress per step, as a fraction of step
        self.tolerance = tolerance              # ‖F‖ of a projection; None: min(1e-4, scenario tol / 100)
        self.max_iterations = max_iterations    # Newton iterations per projection
        self.shortcut_iterations = shortcut_iterations  # constrained shortcuts after the first solution; 0: none
        self.n_transitions = n_transitions      # sequenced manifolds: transition roots per stage problem
        self.lazy = lazy                        # prove edges when a path is found (True) or when grown
        self.sequence = sequence                # sequenced manifolds: "stages" problems or the "union" at once

    def setup(self, scenario: Scenario, *, seed: int, device: str = "cpu") -> None:
        super().setup(scenario, seed=seed, device=device)
        self._step = self.step if self.step is not None else scenario.resolution
        self._tol = self.tolerance if self.tolerance is not None else min(1e-4, scenario.tolerance / 100)
        self._staged = self.sequence == "stages" and "staged" in scenario.capabilities
        # load the scenario's compiled walk (and an arm's motion check with it) now, not inside the
        # first query's budget; a walk to where it stands proves nothing
        q = scenario.bounds.mean(axis=1)
        self._extender(scenario).extend(q, q, math.inf, check="state")

    def _extender(self, source: Any) -> ConstrainedExtender:
        return ConstrainedExtender(self.scenario, projector(source, self._tol, self.max_iterations), self._step,
                                   min_progress=self.min_progress, walk=walker(source, self._tol, self.max_iterations))

    # ------------------------------------------------------------------------ solve
    def solve(self, query: Query, budget: Budget) -> PlanResult:
        t0 = time.perf_counter()
        deadline = t0 + budget.time_s - TIME_MARGIN_S - 0.01 * budget.time_s
        rng = np.random.default_rng(query.seed)
        extras: dict[str, Any] = {"nodes": 0, "project": 0, "segment": 0, "segment_s": 0.0}
        extenders: list[ConstrainedExtender] = []

        def solve_piece(source, current, goals):
            extender = self._extender(source)
            extenders.append(extender)
            piece = self._connect(extender, current, goals, rng, deadline, extras)
            self._count(extender, extras)
            return piece, "budget spent" if piece is None and time.perf_counter() > deadline else "no path"

        pieces, failure = plan_stages(self.scenario, query.start, query.goal, rng, staged=self._staged,
                                      n_transitions=self.n_transitions, solve_piece=solve_piece)
        if failure:
            return PlanResult.failure(failure, **extras)
        extras["first_solution_s"] = time.perf_counter() - t0
        extras["first_solution_length"] = sum(path_length(p) for p in pieces)
        t1, taken = time.perf_counter(), 0
        if self.shortcut_iterations:   # shared among the stage pieces by length
            lengths = np.array([path_length(p) for p in pieces])
            shares = lengths / lengths.sum() if lengths.sum() > 0 else np.full(len(pieces), 1 / len(pieces))
            for k, (piece, extender) in enumerate(zip(pieces, extenders)):
                pieces[k], n_taken = shortcut(piece, extender, rng, deadline=deadline,
                                              iterations=int(np.ceil(self.shortcut_iterations * shares[k])))
                taken += n_taken
            for k in range(len(pieces) - 1):   # then move the meeting points of the stage pieces
                pieces[k], pieces[k + 1], n_taken = shortcut_transition(
                    pieces[k], pieces[k + 1], extenders[k], extenders[k + 1], rng, deadline=deadline,
                    iterations=int(np.ceil(self.shortcut_iterations / 2)), tol=self._tol)
                taken += n_taken
            for extender in extenders:
                self._count(extender, extras)
        extras["shortcut_s"], extras["shortcuts"] = time.perf_counter() - t1, taken
        waypoints = np.concatenate([pieces[0]] + [p[1:] for p in pieces[1:]])
        return PlanResult(waypoints, True, extras)

    @staticmethod
    def _count(extender: ConstrainedExtender, extras: dict) -> None:
        """Add the extender's calls since the last count to ``extras``."""
        for key, n in extender.take_calls().items():
            extras[key] += n

    def _joined_path(self, extender: ConstrainedExtender, trees: list[Tree], a: int, near: int, other_end: int,
                     join_edge: bool, deadline: float) -> np.ndarray | None:
        """The path start → goal through ``trees[a]``'s node ``near`` and the other tree's node
        ``other_end`` (joined by an edge of the last extension when ``join_edge``; else they
        are the same state). Lazily checked edges on it are proven now, in one batch; a refuted
        one prunes its subtree and the join is dropped (None)."""
        tree, other = trees[a], trees[1 - a]
        # (tree, node) per path state, start tree's root first
        mine = [(tree, i) for i in tree.branch(near)[::-1]]
        theirs = [(other, i) for i in (other.branch(other_end) if join_edge else other.branch(other_end)[1:])]
        seq = mine + theirs if a == 0 else theirs[::-1] + mine[::-1]
        path = np.array([t.nodes[i] for t, i in seq])
        if not self.lazy:
            return path
        # edge k joins seq[k] and seq[k + 1]; it belongs to whichever of them is the other's child
        owners, open_edges = [], []
        for k in range(len(seq) - 1):
            (ta, ia), (tb, ib) = seq[k], seq[k + 1]
            owner = None
            if ta is tb:
                owner = (ta, ia) if ta.parent[ia] == ib else (tb, ib) if tb.parent[ib] == ia else None
            if owner is None or not owner[0].proven[owner[1]]:
                owners.append(owner)
                open_edges.append(k)
        # in chunks along the path, stopping at the first refuted one: what was proven stays
        # proven (per node), so a later path through the same edges does not prove them again
        for c in range(0, len(open_edges), PROOF_CHUNK):
            if time.perf_counter() > deadline:
                return None
            ok = True
            chunk = slice(c, c + PROOF_CHUNK)
            for owner, bad in zip(owners[chunk], extender.edge_failures_of(path, open_edges[chunk])):
                if owner is None:
                    ok &= not bad
                elif bad:
                    owner[0].prune(owner[1])
                    ok = False
                else:
                    owner[0].proven[owner[1]] = True
            if not ok:
                return None
        return path

    def _connect(self, extender: ConstrainedExtender, start: np.ndarray, goals: np.ndarray,
                 rng: np.random.Generator, deadline: float, extras: dict) -> np.ndarray | None:
        """One bidirectional search from ``start`` to any of ``goals``: the path ``[T, m]``
        (start first, a goal last) or None when the deadline passes."""
        lo, hi = self.scenario.bounds[:, 0], self.scenario.bounds[:, 1]
        trees = [Tree(start), Tree(goals)]
        check = "state" if self.lazy else "segment"
        a = 0   # index of the active tree; trees[0] is always the start tree
        while time.perf_counter() < deadline:
            tree, other = trees[a], trees[1 - a]
            if rng.random() < self.goal_bias:
                target = other.nodes[int(rng.integers(other.n_roots))]
            else:
                target = rng.uniform(lo, hi)
            near = tree.nearest(target)
            states, _ = extender.extend(tree.nodes[near], target, deadline, check=check)
            if states:
                near = tree.add_chain(states, near, not self.lazy)
            reached_state = tree.nodes[near]
            other_near = other.nearest(reached_state)
            states, joined = extender.extend(other.nodes[other_near], reached_state, deadline, check=check)
            if joined:   # the last state is tree's node `near` itself: keep it once, in `tree`
                other_end = other.add_chain(states[:-1], other_near, not self.lazy)
                path = self._joined_path(extender, trees, a, near, other_end if states else other_near,
                                         bool(states), deadline)
                if path is not None:
                    extras["nodes"] += trees[0].n + trees[1].n
                    return path
            elif states:
                other.add_chain(states, other_near, not self.lazy)
            a = 1 - a
        extras["nodes"] += trees[0].n + trees[1].n
        return None
