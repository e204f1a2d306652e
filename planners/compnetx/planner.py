"""``compnetx``: bidirectional constrained tree search with a learned sample generator.

The planning loop of CoMPNetX (Qureshi et al., T-RO 2021) on cmpbench's interface. Two trees
grow from the start and the goal. In each iteration the active tree asks the network for the
next state from its newest node towards the *other* tree's newest node (dropout on, so
repeated asks give different samples), projects it onto the manifold and grows towards it with
a constrained extension; the other tree then tries to connect greedily to the new node; the
trees swap roles. With probability ``uniform_probability`` (default 0.1) an iteration uses a
uniform on-manifold sample (``scenario.sample_on_manifold``) instead, so that the planner
can still escape where the network keeps proposing blocked states (CoMPNetX likewise falls
back on classical samples to stay probabilistically complete).

Constrained extension (as in CBiRRT): move ``extend_step`` towards the sample, project with
``scenario.project``, and accept the new state only if the projection converged, the step made
progress and did not jump, and the straight chord from the previous state passes the edge
check. CoMPNetX checks every step of its extensions for collisions and constraint violation,
so by default (``edge_check="certified"``) that check is the scenario's certified segment
check (:meth:`cmpbench.scenario.Scenario.segment_free`, batched), the one the validator judges
paths with: every chord the trees join is proven. ``edge_check="sampled"`` instead checks
``is_valid`` and ``d_M ≤ tolerance`` at samples ``resolution`` apart along the chord (the
planner before certified edges, kept for comparison): a chord can then cut an obstacle's
corner between two samples, and the path is judged ``invalid_path``. The returned path is the
joined tree branches, densified so that no two states are more than ``resolution`` apart, every
inserted state projected onto the manifold where that keeps the segments proven.
With ``shortcut_iterations`` > 0 that path is then shortened by constrained shortcuts
(:func:`cmpbench.planners._shortcut.shortcut`, as CBiRRT does) within the same budget; the default 0
keeps the configuration the paper's rows use.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import ClassVar

import numpy as np
import torch

from cmpbench.planner import Planner
from cmpbench.scenario import Scenario
from cmpbench.types import Budget, CmpbenchError, PlanResult, Query
from cmpbench.planners.common import Tree, densify, edge_failures
from cmpbench.planners.compnetx import training


#: Extension steps projected before their chords are checked in one batch.
CHUNK = 16
#: Seconds kept back from the budget (plus 1 % of it) for assembling the path: densifying it and
#: proving the segments that densification moved.
TIME_MARGIN_S = 0.02
EDGE_CHECKS = ("certified", "sampled")


class CoMPNetXPlanner(Planner):
    id = "compnetx"
    capabilities: ClassVar[frozenset[str]] = frozenset({"implicit_constraint"})
    learned = True
    #: What ``cmpbench train compnetx`` trains when no ``--scenario`` is named.
    default_training_scenarios: ClassVar[list[str]] = ["geometric-v1", "geometric-obstacles-v1", "cup-v1", "door-v1"]

    def __init__(self, checkpoint: str | None = None, uniform_probability: float = 0.1,
                 extend_step: float | None = None, max_extend_steps: int = 50, shortcut: bool = True,
                 shortcut_iterations: int = 0, edge_check: str = "certified") -> None:
        if edge_check not in EDGE_CHECKS:
            raise CmpbenchError(f"compnetx: edge_check must be one of {', '.join(EDGE_CHECKS)}, got {edge_check!r}")
        self.checkpoint = checkpoint                    # None: planners/checkpoints/compnetx/<scenario>.pt
        self.uniform_probability = uniform_probability
        self.extend_step = extend_step                  # None: the value stored with the model
        self.max_extend_steps = max_extend_steps        # per extension (a connect may repeat them)
        self.shortcut = shortcut                        # lazy-states contraction of the found path
        self.shortcut_iterations = shortcut_iterations  # then constrained shortcuts (cmpbench.planners._shortcut); 0: none
        self.edge_check = edge_check                    # "certified": segment_free per chord; "sampled": at resolution

    # ------------------------------------------------------------------------- training
    @classmethod
    def train(cls, scenario_id: str, *, device: str = "cpu", out: str | Path | None = None,
              progress: bool = True, **overrides) -> Path:
        """Generate expert data on the scenario's training queries, train the sample generator
        and write its checkpoint (default ``planners/checkpoints/compnetx/<scenario>.pt``, or
        ``out``: a file, or a directory to put ``<scenario>.pt`` in). Training runs on CPU;
        ``device`` is accepted for the CLI's uniform signature."""
        from cmpbench.registry import make_scenario
        from cmpbench.planners.compnetx.data import generate_expert_paths, training_queries

        torch.set_num_threads(1)
        scenario = make_scenario(scenario_id)
        config = training.make_config(scenario_id, **overrides)
        queries = training_queries(scenario, config.n_queries, config.data_seed)
        expert = generate_expert_paths(scenario_id, queries, planner_id=config.expert_planner,
                                       planner_params=config.expert_params, time_s=config.expert_time_s,
                                       workers=config.workers, seed=config.data_seed, progress=progress)
        checkpoint = training.fit(scenario, config, expert, progress=progress)
        path = Path(out) if out is not None else training.default_checkpoint_path(scenario_id)
        if path.is_dir():
            path = path / f"{scenario_id}.pt"
        return training.save_checkpoint(checkpoint, path)

    # ------------------------------------------------------------------------- planning
    def setup(self, scenario: Scenario, *, seed: int, device: str = "cpu") -> None:
        super().setup(scenario, seed=seed, device=device)
        path = Path(self.checkpoint) if self.checkpoint else training.default_checkpoint_path(scenario.id)
        self.model, self.record = training.load_checkpoint(path, scenario)
        self._step = float(self.extend_step or self.record["config"]["extend_step"])
        getattr(scenario, "motion_certifier", None)     # an arm's motion check: loaded now, not in a budget

    def training_query_ids(self) -> set[str]:
        record = getattr(self, "record", None)
        return set(record["expert"]["query_ids"]) if record else set()

    def solve(self, query: Query, budget: Budget) -> PlanResult:
        deadline = time.perf_counter() + budget.time_s - TIME_MARGIN_S - 0.01 * budget.time_s
        rng = np.random.default_rng(query.seed)
        generator = torch.Generator().manual_seed(int(query.seed))
        trees = [Tree(np.asarray(query.start, float)), Tree(np.asarray(query.goal, float))]
        start_tree = trees[0]
        stats = {"iterations": 0, "network_samples": 0, "uniform_samples": 0, "projection_failures": 0}
        max_iter = budget.max_iterations
        while time.perf_counter() < deadline and (max_iter is None or stats["iterations"] < max_iter):
            stats["iterations"] += 1
            a, b = trees[0], trees[1]
            if rng.random() < self.uniform_probability:
                stats["uniform_samples"] += 1
                sample = self.scenario.sample_on_manifold(1, rng)[0]
            else:
                stats["network_samples"] += 1
                raw = self.model.sample(a.newest, b.newest, generator)[0].double().numpy()
                sample, ok = self.scenario.project(raw)
                if not ok:
                    stats["projection_failures"] += 1
                    trees.reverse()
                    continue
            i_new, grew, _ = self._extend(a, a.nearest(sample), sample, self.max_extend_steps, deadline)
            if grew:
                target = a.nodes[i_new]
                j, _, reached = self._extend(b, b.nearest(target), target, None, deadline)
                if reached:  # b's new node j equals a's node i_new: join without repeating it
                    path = np.concatenate([a.states_to(i_new), b.states_to(j)[::-1][1:]])
                    if a is not start_tree:
                        path = path[::-1]
                    extras = {**stats, "nodes": a.n + b.n, "tree_waypoints": len(path)}
                    if self.shortcut:
                        path = self._contract(path, deadline)
                        extras["contracted_waypoints"] = len(path)
                    path = self._densify(path)
                    if self.shortcut_iterations:
                        path = self._manifold_shortcuts(path, rng, deadline, extras)
                    return PlanResult(path, True, extras)
            trees.reverse()
        reason = "time budget exhausted" if time.perf_counter() >= deadline else "iteration budget exhausted"
        return PlanResult.failure(reason, **stats, nodes=trees[0].n + trees[1].n)

    def _extend(self, tree: Tree, i: int, target: np.ndarray, max_steps: int | None,
                deadline: float | None = None) -> tuple[int, bool, bool]:
        """Constrained extension of ``tree`` from node ``i`` towards ``target``; returns the last
        node added (or ``i``), whether the tree grew and whether ``target`` was reached.
        ``max_steps=None`` is a greedy connect, bounded by ``deadline``. Steps are projected in
        chunks of :data:`CHUNK` and their chords checked in one batched call per chunk; the
        states up to the first bad chord are kept."""
        start, q, left = i, tree.nodes[i], max_steps
        while left is None or left > 0:
            if deadline is not None and time.perf_counter() > deadline:
                break
            states, status = self._steps(q, target, CHUNK if left is None else min(CHUNK, left))
            if states:
                good = self._chords_ok(np.vstack([q, *states]))
                n_good = len(states) if good.all() else int(np.argmin(good))
                for state in states[:n_good]:
                    i = tree.add(state, i)
                if n_good < len(states):
                    return i, i != start, False
                q = states[-1]
            if status != "more":
                return i, i != start, status == "reached"
            left = None if left is None else left - len(states)
        return i, i != start, False

    def _steps(self, q: np.ndarray, target: np.ndarray, k: int) -> tuple[list[np.ndarray], str]:
        """Up to ``k`` projected steps of ``extend_step`` from ``q`` towards ``target`` (chords not
        yet checked) and why they stopped: ``reached``, ``blocked`` (projection failed, no
        progress, or a jump) or ``more``."""
        eps, out = self._step, []
        if hasattr(self.scenario, "project_steps"):     # an arm: the same steps, one compiled call
            return self.scenario.project_steps(q, target, eps, k)
        for _ in range(k):
            gap = target - q
            dist = float(np.linalg.norm(gap))
            if dist < 1e-12:
                return out, "reached"
            if dist <= eps:
                out.append(target.copy())
                return out, "reached"
            q_new, ok = self.scenario.project(q + gap * (eps / dist))
            if not ok or np.linalg.norm(target - q_new) >= dist or np.linalg.norm(q_new - q) > 2 * eps:
                return out, "blocked"
            out.append(q_new)
            q = q_new
        return out, "more"

    def _contract(self, path: np.ndarray, deadline: float) -> np.ndarray:
        """Lazy-states contraction (MPNet's post-processing): from each kept state, jump to the
        farthest later state that a constrained connection reaches, trying the end of the path
        and then halving the jump (a few attempts per kept state instead of one per pair).
        Stops at the deadline, keeping the rest of the path as found."""
        out, i, n = [path[:1]], 0, len(path) - 1
        while i < n:
            j = n
            while j > i + 1 and time.perf_counter() < deadline:
                probe = Tree(path[i])
                k, _, reached = self._extend(probe, 0, path[j], None, deadline)
                if reached:
                    out.append(probe.states_to(k)[1:])
                    break
                j = i + (j - i) // 2
            else:
                j = i + 1 if j <= i + 1 else n
                out.append(path[i + 1:j + 1])
            i = j
        return np.concatenate(out)

    def _manifold_shortcuts(self, path: np.ndarray, rng: np.random.Generator, deadline: float,
                            extras: dict) -> np.ndarray:
        """``shortcut_iterations`` constrained shortcuts of the densified path (steps of the
        scenario's resolution, edges proven by its segment check), as CBiRRT shortcuts."""
        from cmpbench.planners._shortcut import ConstrainedExtender, shortcut
        from cmpbench.planners.common import path_length, projector

        sc, t0 = self.scenario, time.perf_counter()
        extender = ConstrainedExtender(sc, projector(sc, min(1e-4, sc.tolerance / 100)), sc.resolution)
        extras["first_solution_length"] = path_length(path)
        path, extras["shortcuts"] = shortcut(path, extender, rng, iterations=self.shortcut_iterations,
                                             deadline=deadline)
        extras["shortcut_s"] = time.perf_counter() - t0
        return path

    def _chords_ok(self, states: np.ndarray) -> np.ndarray:
        """For each straight chord between successive ``states``, whether it passes the edge
        check: the scenario's certified segment check (``edge_check="certified"``), or validity
        and ``d_M ≤ tolerance`` at samples ``resolution`` apart (``"sampled"``, one batched
        ``is_valid`` and ``manifold_distance`` call for all), which a chord can pass while it
        cuts an obstacle's corner between two samples."""
        sc = self.scenario
        if self.edge_check == "certified":
            return ~np.array(edge_failures(sc, states, range(len(states) - 1)), dtype=bool)
        a, b = states[:-1], states[1:]
        counts = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / sc.resolution).astype(int)) + 1
        chord = np.repeat(np.arange(len(a)), counts)
        t = np.concatenate([np.linspace(0.0, 1.0, c) for c in counts])
        pts = a[chord] + t[:, None] * (b - a)[chord]
        good = sc.is_valid(pts) & (sc.manifold_distance(pts) <= sc.tolerance)
        return np.logical_and.reduceat(good, np.concatenate([[0], np.cumsum(counts)[:-1]]))

    def _densify(self, path: np.ndarray) -> np.ndarray:
        """Insert states so successive ones are at most ``resolution`` apart (the validator's
        :func:`cmpbench.validator.densify`, chord by chord), each projected onto the manifold;
        an inserted state keeps its (already checked) chord position where the projection
        failed, moved far, or landed on an invalid state — and, with certified edges, where a
        segment to a neighbour would not pass the certified check, so that every segment of the
        returned path is proven (a piece of a proven chord is)."""
        sc = self.scenario
        blocks = [densify(path[k:k + 2], sc.resolution)[1:] for k in range(len(path) - 1)]
        dense = np.concatenate([path[:1], *blocks])
        idx = np.flatnonzero(np.concatenate([[False], *[np.arange(len(b)) < len(b) - 1 for b in blocks]]))
        if not len(idx):
            return dense
        chord = dense.copy()
        results = [sc.project(q) for q in dense[idx]]
        moved = np.array([q for q, _ in results], dtype=float)
        keep = np.array([ok for _, ok in results], dtype=bool)
        keep &= np.linalg.norm(moved - dense[idx], axis=1) <= sc.resolution
        keep &= sc.is_valid(moved)
        dense[idx[keep]] = moved[keep]
        if self.edge_check == "certified":
            off = np.zeros(len(dense), dtype=bool)
            off[idx[keep]] = True
            while True:   # segments with a moved end, proven or moved back to the chord
                edges = np.flatnonzero(off[:-1] | off[1:])
                refuted = edges[np.array(edge_failures(sc, dense, edges), dtype=bool)] if len(edges) else edges
                if not len(refuted):
                    break
                back = np.unique(np.concatenate([refuted, refuted + 1]))
                back = back[off[back]]
                dense[back], off[back] = chord[back], False
        return dense
