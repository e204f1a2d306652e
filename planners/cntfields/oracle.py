"""``cntfields-oracle``: the ceiling of C-NTFields' planning rule — the eq. 14 loop on a field
that is not learned but computed, so its failures are the planning rule's, not the network's.

The field is the paper's own target: ``T`` is the travel time under the speed model of eq. 7–8,
``S*(q) = exp(−d(q)² / (λ ε²))`` with ``d = max(d_M, ε − d_c)``, approximated by shortest paths
on a dense sample graph of the free manifold:

* ``setup`` samples configurations on the manifold (``scenario.sample_on_manifold``: valid, in
  bounds and collision-free), joins each to its nearest neighbours by chords that stay
  collision-free at the checked points and do not cut across the manifold (a chord between two
  sheets bulges far from it: midpoint ``d_M`` > ``sag`` × length is refused), and weights each
  chord by its travel time, length × mean slowness ``1/S*`` of its ends.
* Per query, Dijkstra from the start and from the goal (each attached to the graph by the same
  chord rule) gives ``D_s`` and ``D_g`` at every node; at any ``q`` the fields extend as a soft
  minimum over ``q``'s attachable nearest nodes ``v`` of ``D(v) + ‖q − v‖ / S̄`` — a smooth
  interpolant whose gradient is the weighted mean of ``(q − v)/‖q − v‖ / S̄``.
* ``T(q0, qT)`` is then the travel time between the two *current* ends: the start end descends
  the node field rooted at the goal end and vice versa, re-rooted (one Dijkstra from the other
  end's nearest attachable node) whenever that end has moved more than half the chord radius.
  Within the chord radius (``local_spacings`` graph spacings or steps) and with a free chord
  between them, ``T`` is that chord's travel time — the geodesic between nearby points is
  nearly the chord — so the ends meet even where the graph's two half-paths run a few
  spacings apart.

The speed given to the loop is the exact ``S*(q)``. Nothing here depends on the queries being
planned beyond their own two endpoints, and the graph is built from manifold samples alone, so
the planner may run on test queries. Graph building is ``setup`` (timed as setup, not solve).
"""
from __future__ import annotations

import time
from typing import ClassVar

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial import cKDTree

from cmpbench.planner import Planner
from cmpbench.scenario import Scenario
from cmpbench.types import Budget, CmpbenchError, PlanResult, Query
from cmpbench.planners.cntfields.config import config_for
from cmpbench.planners.cntfields.data import speed_labels
from cmpbench.planners.cntfields.loop import bidirectional_descent

#: Points checked along each chord (fractions of its length), besides its two ends.
CHORD_CHECKS = (0.25, 0.5, 0.75)


class SampleGraph:
    """The free manifold as a weighted k-nearest-neighbour graph (nodes: valid manifold samples)."""

    def __init__(self, scenario: Scenario, nodes: np.ndarray, *, neighbours: int, sag: float, speed) -> None:
        self.scenario, self.nodes, self.sag, self.speed = scenario, nodes, sag, speed
        self.tree = cKDTree(nodes)
        self.node_speed = speed(nodes)
        dist, nbr = self.tree.query(nodes, neighbours + 1)
        i = np.repeat(np.arange(len(nodes)), neighbours)
        j = nbr[:, 1:].ravel()
        keep = i < j
        i, j = i[keep], j[keep]
        pair = np.unique(np.stack([i, j], 1), axis=0)
        ok, slowness = self.chords(nodes[pair[:, 0]], nodes[pair[:, 1]], self.node_speed[pair[:, 0]],
                                   self.node_speed[pair[:, 1]])
        pair, slowness = pair[ok], slowness[ok]
        length = np.linalg.norm(nodes[pair[:, 0]] - nodes[pair[:, 1]], axis=1)
        i, j, w = pair[:, 0], pair[:, 1], length * slowness
        self.edges = (i, j, w)
        self.spacing = float(np.median(dist[:, 1]))
        self.n_edges = len(pair)
        self.matrix = csr_matrix((np.maximum(np.concatenate([w, w]), 1e-12), (np.concatenate([i, j]), np.concatenate([j, i]))),
                                 shape=(len(nodes), len(nodes)))
        self.n_components = int(connected_components(self.matrix, directed=False)[0])

    def chords(self, a: np.ndarray, b: np.ndarray, speed_a: np.ndarray, speed_b: np.ndarray):
        """Which chords ``a[i] → b[i]`` are usable (checked points valid; midpoint no farther from
        the manifold than the ends' mean ``d_M`` plus ``sag`` × length) and their mean slowness
        ``1/S*`` by the trapezoid rule on the ends (chords are about a graph spacing long, short
        against ε on the 3-D scenarios; ``S*`` costs ~1.6 ms per arm configuration)."""
        if len(a) == 0:
            return np.zeros(0, dtype=bool), np.zeros(0)
        points = np.concatenate([a + t * (b - a) for t in CHORD_CHECKS])
        valid = self.scenario.is_valid(points).reshape(len(CHORD_CHECKS), len(a)).all(0)
        mid = a + 0.5 * (b - a)
        length = np.linalg.norm(b - a, axis=1)
        d_m = self.scenario.manifold_distance(np.concatenate([mid, a, b])).reshape(3, len(a))
        on = d_m[0] <= (d_m[1] + d_m[2]) / 2 + self.sag * length      # bulge beyond the ends' own d_M
        return valid & on, (1 / speed_a + 1 / speed_b) / 2

    def attach(self, q: np.ndarray, speed_q: float, k: int):
        """Node indices and chord travel times from the point ``q`` to its attachable nearest nodes."""
        _, idx = self.tree.query(q, k)
        idx = np.atleast_1d(idx)
        ends = self.nodes[idx]
        ok, slowness = self.chords(np.repeat(q[None], len(idx), 0), ends, np.full(len(idx), speed_q),
                                   self.node_speed[idx])
        return idx[ok], np.linalg.norm(ends[ok] - q, axis=1) * slowness[ok]

    def distances_from(self, q: np.ndarray, k: int) -> np.ndarray:
        """Travel time from ``q`` to every node (``inf`` where the graph does not reach): ``q``
        joins the graph as one more node, by its attachable chords."""
        idx, cost = self.attach(q, float(self.speed(q[None])[0]), k)
        n = len(self.nodes)
        i, j, w = self.edges
        rows, cols = np.concatenate([i, j, np.full(len(idx), n)]), np.concatenate([j, i, idx])
        weights = np.maximum(np.concatenate([w, w, cost]), 1e-12)
        matrix = csr_matrix((weights, (rows, cols)), shape=(n + 1, n + 1))
        return dijkstra(matrix, directed=True, indices=n)[:-1]

    def distances_near(self, q: np.ndarray, k: int) -> np.ndarray | None:
        """Travel time to every node from ``q``'s attachable nodes, all taken as sources at time 0
        — the cheap re-rooting of the moving ends (one Dijkstra on the fixed graph, off by at
        most one attaching chord, which the planner's chord rule covers); ``None`` if ``q``
        attaches nowhere."""
        idx, _ = self.attach(q, 1.0, k)      # only which nodes attach matters here, not the cost
        if len(idx) == 0:
            return None
        return dijkstra(self.matrix, directed=True, indices=idx, min_only=True)


class OracleFieldPlanner(Planner):
    """The C-NTFields planning loop (eq. 14, tangential steps, the ``cntfields`` α, r_g and
    iteration cap of the scenario) on the graph-geodesic field described in the module.

    Parameters: ``n_samples`` graph nodes (default: 20000 on 3-D scenarios, 3000 on the arm,
    where samples come from IK), ``neighbours`` per node, ``attach`` nearest nodes tried when
    attaching a point, ``softness`` of the soft minimum in units of the graph's median spacing,
    ``local_spacings`` (ends closer than this many graph spacings or steps α, whichever is
    longer, use the chord between them), ``sag`` (chord-to-manifold bulge allowed, per unit
    length), and the loop's ``alpha``, ``goal_radius``, ``max_iterations``."""

    id: ClassVar[str] = "cntfields-oracle"

    def __init__(self, n_samples: int | None = None, neighbours: int = 12, attach: int = 12, softness: float = 0.3,
                 local_spacings: float = 10.0, sag: float = 0.25, alpha: float | None = None,
                 goal_radius: float | None = None, max_iterations: int | None = None) -> None:
        for name, value in (("neighbours", neighbours), ("attach", attach), ("softness", softness),
                            ("local_spacings", local_spacings), ("sag", sag)):
            if not value > 0:
                raise CmpbenchError(f"cntfields-oracle {name} must be > 0, got {value}")
        self.n_samples, self.neighbours, self.attach, self.softness = n_samples, neighbours, attach, softness
        self.local_spacings, self.sag = local_spacings, sag
        self.alpha, self.goal_radius, self.max_iterations = alpha, goal_radius, max_iterations

    def setup(self, scenario: Scenario, *, seed: int, device: str = "cpu") -> None:
        super().setup(scenario, seed=seed, device=device)
        cfg = config_for(scenario.id, "cntfields")
        self.config = cfg
        n = self.n_samples or (20000 if scenario.dim <= 3 else 3000)
        t0 = time.perf_counter()
        nodes = scenario.sample_on_manifold(n, np.random.default_rng(seed))
        self.graph = SampleGraph(scenario, np.asarray(nodes, dtype=np.float64), neighbours=self.neighbours,
                                 sag=self.sag, speed=lambda q: speed_labels(scenario, q, cfg))
        self.graph_info = {"nodes": len(nodes), "edges": self.graph.n_edges, "components": self.graph.n_components,
                           "spacing": self.graph.spacing, "build_s": time.perf_counter() - t0}

    def _field(self, to_goal: np.ndarray, to_start: np.ndarray):
        """The loop's ``field`` for one query. Each end descends the travel time to the *other*
        end: the node fields are re-rooted at the other end whenever it has moved more than
        half the chord radius from where they were rooted (first: the query's goal and start)."""
        graph, k = self.graph, self.attach
        tau = self.softness * graph.spacing
        # at least as many steps as spacings: where samples cluster (the door's near 1-D manifold,
        # spacing 4e-4 against α = 0.01) a radius in spacings alone would re-root every step
        local = self.local_spacings * max(graph.spacing, self.alpha or self.config.alpha)
        rooted = {"start end": [None, to_goal], "goal end": [None, to_start]}   # [root, node times]

        def times_to(other: np.ndarray, which: str) -> np.ndarray:
            root, dist = rooted[which]
            if root is None:
                rooted[which][0] = other.copy()
            elif np.linalg.norm(other - root) > 0.5 * local:
                fresh = graph.distances_near(other, k)
                if fresh is not None:
                    rooted[which] = [other.copy(), fresh]
            return rooted[which][1]

        def gradient(q: np.ndarray, speed_q: float, dist: np.ndarray) -> np.ndarray:
            idx, cost = graph.attach(q, speed_q, k)
            total = dist[idx] + cost
            finite = np.isfinite(total)
            if not finite.any():
                return np.zeros_like(q)          # nowhere to go: the loop reports a stall
            idx, cost, total = idx[finite], cost[finite], total[finite]
            offset = q - graph.nodes[idx]
            length = np.maximum(np.linalg.norm(offset, axis=1), 1e-12)
            weight = np.exp(-(total - total.min()) / tau)
            weight /= weight.sum()
            return (weight * cost / length) @ (offset / length[:, None])

        def field(q0: np.ndarray, qT: np.ndarray):
            (a,), (b,) = q0, qT
            s0, s_t = graph.speed(np.stack([a, b]))
            gap = np.linalg.norm(a - b)
            if gap < local:
                ok, slowness = graph.chords(a[None], b[None], np.array([s0]), np.array([s_t]))
                if ok[0]:
                    unit = (a - b) / max(gap, 1e-12)
                    return np.array([s0]), np.array([s_t]), unit[None] * slowness[0], -unit[None] * slowness[0]
            g0 = gradient(a, s0, times_to(b, "start end"))
            g_t = gradient(b, s_t, times_to(a, "goal end"))
            return np.array([s0]), np.array([s_t]), g0[None], g_t[None]
        return field

    def solve(self, query: Query, budget: Budget) -> PlanResult:
        """Deterministic given the graph: two Dijkstra runs, then the eq. 14 loop."""
        deadline = time.perf_counter() + 0.95 * budget.time_s
        cfg = self.config
        max_it = self.max_iterations or cfg.max_iterations
        if budget.max_iterations is not None:
            max_it = min(max_it, budget.max_iterations)
        start, goal = np.asarray(query.start, dtype=np.float64), np.asarray(query.goal, dtype=np.float64)
        to_goal = self.graph.distances_from(goal, self.attach)
        to_start = self.graph.distances_from(start, self.attach)
        result = bidirectional_descent(self.scenario, start[None], goal[None], self._field(to_goal, to_start),
                                       alpha=self.alpha or cfg.alpha, goal_radius=self.goal_radius or cfg.goal_radius,
                                       max_iterations=max_it, deadline=deadline)[0]
        reached = np.isfinite(to_goal).any() and np.isfinite(to_start).any()
        start_value = self._value_at(start, to_goal)
        result.extras.update(graph_connected=bool(reached and np.isfinite(start_value)),
                             graph_time=float(start_value))
        return result

    def _value_at(self, q: np.ndarray, dist: np.ndarray) -> float:
        """The field's value ``T`` at ``q`` (hard minimum over the attachable nodes)."""
        idx, cost = self.graph.attach(q, float(self.graph.speed(q[None])[0]), self.attach)
        return float((dist[idx] + cost).min()) if len(idx) else float("inf")
