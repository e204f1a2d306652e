"""Constrained extension and shortcutting along a manifold, shared by the sampling planners.

*ConstrainedExtend* (Berenson, Srinivasa, Ferguson & Kuffner, "Manipulation planning on
constraint manifolds", ICRA 2009) walks from a state towards a target one ``step`` at a time,
projecting every step onto the manifold and keeping it if it is valid; it stops when the
target is reached, when the walk gets farther from the target, when a step makes too little
progress, or when a projection jumps (more than ``2 × step``: it left for another sheet of the
manifold). Every kept step is joined to the previous one by an edge that the scenario's own
segment check accepts (:meth:`cmpbench.scenario.Scenario.segment_free`), so paths made of
these steps pass the validator.

*Shortcutting* (as in Berenson et al.'s CBiRRT and Englert et al.'s reference planners)
repeatedly picks two states of a path and replaces the stretch between them by a constrained
extension from one to the other when that extension reaches the other state and is shorter.
It works on any planner's path whose consecutive states the segment check accepts.
"""
from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from cmpbench.scenario import Scenario
from cmpbench.planners.common import EDGE_BATCH, Projector, edge_failures, path_length


def _norm(v: np.ndarray) -> float:
    """Euclidean norm of one vector (np.linalg.norm's per-call overhead dominates tiny vectors)."""
    return math.sqrt(v @ v)


#: Least length a shortcut must save, as a fraction of the step: walks along the same curve (a
#: 1-D manifold, a stretch already tight) differ only by chord rounding, and proving their edges
#: would buy nothing.
MIN_GAIN = 0.01


def walker(source, tol: float, max_iter: int = 50) -> Callable | None:
    """The source's compiled walk (an arm's :meth:`~cmpbench.scenarios.arm.scenario.ArmScenario.walk`:
    :meth:`ConstrainedExtender.extend`'s loop in one call) with the projection's tolerance and
    iterations bound, or None where the source has none."""
    walk = getattr(source, "walk", None)
    if walk is None:
        return None

    def run(q, target, *, step, min_progress, max_length, check_states, deadline):
        return walk(q, target, step=step, min_progress=min_progress, max_length=max_length, check_states=check_states,
                    tol=tol, max_iter=max_iter, deadline=deadline)
    return run


class ConstrainedExtender:
    """ConstrainedExtend on one scenario (edge checks, bounds) and one projection (the
    scenario's or a stage's). ``min_progress`` is the fraction of ``step`` by which a step must
    bring the walk closer to the target. ``walk``: the projection's compiled walk (:func:`walker`),
    which takes the place of :meth:`extend`'s loop wherever no step needs the segment check."""

    def __init__(self, scenario: Scenario, project: Projector, step: float, *, min_progress: float = 0.1,
                 walk: Callable | None = None) -> None:
        self.scenario, self.project, self.step, self.min_progress = scenario, project, step, min_progress
        self.walk = walk
        self.calls = {"project": 0, "segment": 0, "segment_s": 0.0}
        self._taken = dict(self.calls)

    def extend(self, q: np.ndarray, target: np.ndarray, deadline: float, *,
               max_length: float = math.inf, check: str = "segment") -> tuple[list[np.ndarray], bool]:
        """The kept states after ``q`` (not ``q`` itself) and whether the last one is
        ``target`` (which is then returned exactly, so trees and paths can be joined there).
        ``check``: ``"segment"`` proves every edge with the scenario's segment check;
        ``"state"`` only checks each new state (``is_valid``) and ``"none"`` nothing, leaving
        the edges to the caller (:meth:`edges_free`, one batch). The walk gives up once its
        length plus the straight distance left reaches ``max_length`` (it cannot end shorter)."""
        if self.walk is not None and check != "segment":
            states, reached, projections = self.walk(q, target, step=self.step, min_progress=self.min_progress,
                                                     max_length=max_length, check_states=check == "state",
                                                     deadline=deadline)
            self.calls["project"] += projections
            return states, reached
        states: list[np.ndarray] = []
        step, reach, min_progress = self.step, 1e-9 * max(1.0, self.step), self.min_progress
        diff = target - q
        dist, walked = math.sqrt(diff @ diff), 0.0
        while dist > reach:
            if time.perf_counter() > deadline:
                return states, False
            self.calls["project"] += 1
            candidate, ok = self.project(target if dist <= step else q + (step / dist) * diff)
            if not ok:
                break
            diff = target - candidate
            new_dist = math.sqrt(diff @ diff)
            if new_dist <= reach:
                # an on-manifold target is kept exactly, so that trees and paths join there
                candidate, new_dist = target, 0.0
            moved = candidate - q
            moved_sq = moved @ moved
            if moved_sq > 4 * step * step or dist - new_dist < min_progress * min(step, dist):
                break   # a jump to another sheet, farther from the target, or stalled
            walked += math.sqrt(moved_sq)
            if walked + new_dist >= max_length:
                break
            # bounds: part of both checks (and of the caller's, with check="none")
            if check == "segment" and not self.edges_free([q, candidate]):
                break
            if check == "state" and not self.scenario.is_valid(candidate[None])[0]:
                break
            states.append(candidate)
            q, dist = candidate, new_dist
        return states, dist <= reach

    def edges_free(self, states: list[np.ndarray] | np.ndarray, deadline: float = math.inf) -> bool:
        """Whether every edge between consecutive ``states`` passes the segment check (in
        batches of :data:`cmpbench.planners.common.EDGE_BATCH` along the walk, stopping at the
        first refuted one; False once ``deadline`` has passed)."""
        edges = range(len(states) - 1)
        for c in range(0, len(edges), EDGE_BATCH):
            if time.perf_counter() > deadline or any(self.edge_failures_of(states, edges[c:c + EDGE_BATCH])):
                return False
        return True

    def edge_failures_of(self, states: list[np.ndarray] | np.ndarray, edges) -> list[bool]:
        """Whether the segment check refutes the edges ``states[k] → states[k + 1]`` for ``k`` in
        ``edges`` (:func:`cmpbench.planners.common.edge_failures`), counted in :attr:`calls`."""
        edges = list(edges)
        self.calls["segment"] += len(edges)
        t0 = time.perf_counter()
        out = edge_failures(self.scenario, np.asarray(states, dtype=np.float64), edges)
        self.calls["segment_s"] += time.perf_counter() - t0
        return out

    def take_calls(self) -> dict[str, float]:
        """The calls counted since the last take (``project``, ``segment``, ``segment_s``)."""
        out = {key: self.calls[key] - self._taken[key] for key in self.calls}
        self._taken = dict(self.calls)
        return out


def shortcut(path: np.ndarray, extender: ConstrainedExtender, rng: np.random.Generator, *, iterations: int,
             deadline: float) -> tuple[np.ndarray, int]:
    """Shorten ``path [T, m]`` (consecutive states accepted by the segment check) by up to
    ``iterations`` constrained shortcuts between two random states, stopping at ``deadline``.
    Returns the new path (same endpoints) and the number of shortcuts taken."""
    path = np.asarray(path, dtype=np.float64)
    taken = 0
    for _ in range(iterations):
        if len(path) < 3 or time.perf_counter() > deadline:
            break
        i, j = sorted(rng.choice(len(path), size=2, replace=False))
        if j - i < 2:
            continue
        old = path_length(path[i:j + 1])
        if np.linalg.norm(path[j] - path[i]) >= old:   # the stretch is already straight
            continue
        # project the whole walk first and check its edges only if it is a shortcut: most
        # candidate walks are not, and the edge checks are the expensive part
        gain = MIN_GAIN * extender.step
        states, reached = extender.extend(path[i], path[j], deadline, max_length=old - gain, check="none")
        if not reached:
            continue
        walk = np.array([path[i], *states])
        if path_length(walk) < old - gain and extender.scenario.is_valid(walk[1:-1]).all() and \
                extender.edges_free(walk, deadline):
            path = np.concatenate([path[:i + 1], np.array(states[:-1]).reshape(-1, path.shape[1]), path[j:]])
            taken += 1
    return path, taken


def meeting_point(x: np.ndarray, first: Projector, second: Projector, *, tol: float,
                  max_iter: int = 50) -> tuple[np.ndarray, bool]:
    """A point near ``x`` on both manifolds (where two stages of a sequenced manifold meet), by
    alternating projections (von Neumann), which converge where the two meet transversally."""
    c = np.asarray(x, dtype=np.float64)
    for _ in range(max_iter):
        c, ok = first(c)
        if not ok:
            return c, False
        d, ok = second(c)
        if not ok:
            return c, False
        if _norm(d - c) < tol:
            return d, True
        c = d
    return c, False


def shortcut_transition(before: np.ndarray, after: np.ndarray, first: ConstrainedExtender,
                        second: ConstrainedExtender, rng: np.random.Generator, *, iterations: int,
                        deadline: float, tol: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Shortcuts across the meeting point of two consecutive stage pieces: ``before`` (on
    ``first``'s manifold) ends where ``after`` (on ``second``'s) starts. Each try picks a state
    of each piece, moves the meeting point to where both manifolds meet near the middle of
    those two states, and walks from the first state to it on the first manifold and from it to
    the second state on the second; it is taken when that is shorter and its edges are proven.
    The per-piece :func:`shortcut` cannot move the meeting point, which a first solution picks
    at random. Returns the two new pieces (still meeting in one state) and how many were taken."""
    taken, scenario = 0, first.scenario
    for _ in range(iterations):
        if len(before) < 2 or len(after) < 2 or time.perf_counter() > deadline:
            break
        i, j = int(rng.integers(len(before) - 1)), int(rng.integers(1, len(after)))
        old = path_length(before[i:]) + path_length(after[: j + 1])
        c, ok = meeting_point((before[i] + after[j]) / 2, first.project, second.project, tol=tol)
        if not ok or _norm(c - before[i]) + _norm(after[j] - c) >= old or not scenario.is_valid(c[None])[0]:
            continue
        walk_a, reached_a = first.extend(before[i], c, deadline, max_length=old - _norm(after[j] - c), check="none")
        if not reached_a:
            continue
        walked_a = path_length(np.array([before[i], *walk_a]))
        walk_b, reached_b = second.extend(c, after[j], deadline, max_length=old - walked_a, check="none")
        if not reached_b:
            continue
        new_a, new_b = np.array([before[i], *walk_a]), np.array([c, *walk_b])
        if path_length(new_a) + path_length(new_b) >= old - MIN_GAIN * min(first.step, second.step):
            continue
        if not (scenario.is_valid(new_a[1:]).all() and scenario.is_valid(new_b[1:-1]).all()
                and first.edges_free(new_a, deadline) and second.edges_free(new_b, deadline)):
            continue
        before = np.concatenate([before[:i], new_a])
        after = np.concatenate([new_b[:-1], after[j:]])
        taken += 1
    return before, after, taken
