"""``cntfields-oracle``: the ceiling of C-NTFields' planning rule — the eq. 14 loop on a field that
is not learned but computed, so its failures are the planning rule's, not the network's.

The field is the paper's own target: ``T`` is the travel time under the speed model of eq. 7–8,
``S*(q) = exp(−d(q)² / (λ ε²))`` with ``d = max(d_M, ε − d_c)``, taken along the shortest path
of a dense sample graph of the free manifold:

* ``setup`` samples configurations on the manifold (``scenario.sample_on_manifold``: valid, in
  bounds and collision-free), joins each to its nearest neighbours by chords that stay
  collision-free at the checked points and do not cut across the manifold (a chord between two
  sheets bulges far from it: midpoint ``d_M`` > ``sag`` × length is refused), weights each chord
  by its travel time, length × mean slowness ``1/S*`` of its ends, and keeps the largest
  connected component (nodes cut off from it cannot take part in any path; how many were
  dropped is recorded). Nodes and spines keep two steps α from the joint limits.
* Per query, the start and the goal join the graph by the same chord rule and Dijkstra gives
  the least travel-time path between them. Its edges are then checked the way a constrained
  planner checks an edge, lazily (Bohlin & Kavraki's Lazy PRM): the chord interpolated at the
  scenario's resolution and projected onto the manifold must be valid at every point; an edge
  that is not is removed and the search repeated. The checked path is the field's spine.
* The field is :class:`~cmpbench.planners.cntfields.path_field.PathField` of that spine: the
  travel time along it between the points nearest the two ends, plus a smoothed distance to it
  — the graph geodesic between the two ends wherever they lie on it, with the gradient a
  geodesic distance has there (the spine's tangent). Optionally (``clearance_target``) the
  spine is first pushed away from the obstacles on the manifold
  (:func:`~cmpbench.planners.cntfields.path_field.clearance_band`).

With ``graph="labels"`` the graph is instead the one the paper's labels define: besides the
valid samples, the training data's samples near and *inside* the obstacles (the same draw,
:func:`~cmpbench.planners.cntfields.data.near_obstacles`), chords not required to be free but
weighted by their slowness at every checked point, and edges not checked. Its least-time path is
what a network that fitted the labels perfectly would descend (obstacles are slow, not
forbidden): whether the loop on it plans tells whether the speed model itself keeps paths out
of the obstacles.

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
from cmpbench.planners.cntfields.data import near_obstacles, speed_labels
from cmpbench.planners.cntfields.loop import bidirectional_descent
from cmpbench.planners.cntfields.path_field import PathField, clearance_band

#: Points checked along each chord (fractions of its length), besides its two ends.
CHORD_CHECKS = (0.25, 0.5, 0.75)
#: Chords tried from each node of a smaller component to its nearest nodes of the largest; of
#: those, the edge check follows at most BRIDGE_TRIES per component, shortest first, and keeps
#: up to BRIDGES_PER_COMPONENT.
BRIDGE_NEIGHBOURS = 8
BRIDGE_TRIES = 64
BRIDGES_PER_COMPONENT = 3
#: A component no chord joins is joined by a planned path when it has at least this many nodes
#: (a smaller one is a few samples in a pocket, left out as before), within BRIDGE_PLAN_S seconds.
PLANNED_BRIDGE_MIN_NODES = 20
BRIDGE_PLAN_S = 5.0
#: Lazy searches per query before the oracle gives up on a spine.
MAX_SEARCHES = 200
#: Elastic-band iterations of the clearance push (half the diagnostic's: each costs exact
#: distances of every low waypoint and its perturbations, and the graph's spine starts smoother
#: than a shortcut path).
PUSH_ITERATIONS = 20
#: ... and at most this share of the time left in the query's budget, so the loop keeps the rest.
PUSH_SHARE = 0.5
#: Graph nodes and spine points keep this many steps α from every joint limit: a trail follows
#: its spine within about a step, so a spine along a limit led trails across it.
BOUND_MARGIN_STEPS = 2


class SampleGraph:
    """The manifold as a weighted k-nearest-neighbour graph of samples, reduced to its largest
    connected component; ``free``: chords must be valid at the checked points (else they only
    cost their slowness there)."""

    def __init__(self, scenario: Scenario, nodes: np.ndarray, *, neighbours: int, sag: float, speed,
                 free: bool = True, edge_path=None, connect=None) -> None:
        self.scenario, self.sag, self.speed, self.free = scenario, sag, speed, free
        self.edge_path, self.connect = edge_path, connect
        speeds = speed(nodes)
        tree = cKDTree(nodes)
        dist, nbr = tree.query(nodes, neighbours + 1)
        i = np.repeat(np.arange(len(nodes)), neighbours)
        j = nbr[:, 1:].ravel()
        keep = i < j
        pair = np.unique(np.stack([i[keep], j[keep]], 1), axis=0)
        ok, slowness = self.chords(nodes[pair[:, 0]], nodes[pair[:, 1]], speeds[pair[:, 0]], speeds[pair[:, 1]])
        pair, slowness = pair[ok], slowness[ok]
        weight = np.linalg.norm(nodes[pair[:, 0]] - nodes[pair[:, 1]], axis=1) * slowness
        n_components, n_sampled = self._components(len(nodes), pair)[0], len(nodes)
        nodes, speeds, pair, weight, n_bridges, n_planned = self._bridge(nodes, speeds, pair, weight)
        label = self._components(len(nodes), pair)[1]
        largest = np.argmax(np.bincount(label))
        kept = np.flatnonzero(label == largest)
        index = np.full(len(nodes), -1)
        index[kept] = np.arange(len(kept))
        inside = (label[pair[:, 0]] == largest) & (label[pair[:, 1]] == largest)
        self.nodes, self.node_speed = nodes[kept], speeds[kept]
        self.edges = (index[pair[inside, 0]], index[pair[inside, 1]], np.maximum(weight[inside], 1e-12))
        self.tree = cKDTree(self.nodes)
        self.spacing = float(np.median(dist[:, 1]))
        self.n_edges = int(inside.sum())
        self.info = {"nodes_sampled": n_sampled, "components_sampled": int(n_components), "bridges": n_bridges,
                     "planned_bridges": n_planned, "nodes_on_planned_bridges": len(nodes) - n_sampled,
                     "nodes": len(kept), "nodes_dropped": len(nodes) - len(kept), "edges": self.n_edges,
                     "spacing": self.spacing}

    @staticmethod
    def _components(n: int, pair: np.ndarray) -> tuple[int, np.ndarray]:
        return connected_components(csr_matrix((np.ones(len(pair)), (pair[:, 0], pair[:, 1])), shape=(n, n)),
                                    directed=False)

    def _bridge(self, nodes, speeds, pair, weight):
        """Join the smaller components to the largest (a larger connection radius where the k
        nearest neighbours left a narrow passage unjoined): per component, of its nodes'
        :data:`BRIDGE_NEIGHBOURS` chords into the largest that pass :meth:`chords`, the shortest
        :data:`BRIDGES_PER_COMPONENT` that ``edge_path`` (the queries' own lazy edge check, where
        given) follows — a single unverified bridge that the lazy check later refuses would cut
        the component off again. A component of at least :data:`PLANNED_BRIDGE_MIN_NODES` that
        no chord joins is joined by ``connect(a, b)``'s path (a constrained planner's, where
        given) between its node nearest to the largest and that node, its waypoints added as
        nodes along one chain: the passage between them is real but narrower or more curved
        than a chord. Until one component is left or none joins."""
        n_bridges = n_planned = 0
        hopeless: set[int] = set()             # components (by their first node) nothing joined
        while True:
            n_components, label = self._components(len(nodes), pair)
            if n_components == 1:
                break
            largest = np.argmax(np.bincount(label))
            main, other = np.flatnonzero(label == largest), np.flatnonzero(label != largest)
            dist, near = cKDTree(nodes[main]).query(nodes[other], BRIDGE_NEIGHBOURS)
            a_all, b_all, d_all = np.repeat(other, BRIDGE_NEIGHBOURS), main[near.ravel()], dist.ravel()
            ok, _ = self.chords(nodes[a_all], nodes[b_all], speeds[a_all], speeds[b_all])
            a, b, length = a_all[ok], b_all[ok], d_all[ok]
            new_pairs, new_nodes = [], []
            for component in np.unique(label[other]):
                members = np.flatnonzero(label == component)
                if members[0] in hopeless:
                    continue
                mine = np.flatnonzero(label[a] == component)
                kept = 0
                for k in mine[np.argsort(length[mine])][:BRIDGE_TRIES]:
                    if self.edge_path is None or self.edge_path(nodes[a[k]], nodes[b[k]]) is not None:
                        new_pairs.append((a[k], b[k]))
                        kept += 1
                        if kept == BRIDGES_PER_COMPONENT:
                            break
                if kept:
                    n_bridges += kept
                    continue
                path = None
                if self.connect is not None and len(members) >= PLANNED_BRIDGE_MIN_NODES:
                    closest = np.flatnonzero(label[a_all] == component)
                    k = closest[np.argmin(d_all[closest])]
                    path = self.connect(nodes[a_all[k]], nodes[b_all[k]])
                if path is None:
                    hopeless.add(members[0])
                    continue
                first = len(nodes) + sum(len(p) for p in new_nodes)
                chain = [a_all[k], *range(first, first + len(path) - 2), b_all[k]]
                new_nodes.append(np.asarray(path[1:-1], dtype=np.float64))
                new_pairs.extend(zip(chain[:-1], chain[1:]))
                n_planned += 1
            if not new_pairs:
                break
            if new_nodes:
                added = np.concatenate(new_nodes)
                nodes, speeds = np.concatenate([nodes, added]), np.concatenate([speeds, self.speed(added)])
            new_pairs = np.array(new_pairs)
            i, j = new_pairs[:, 0], new_pairs[:, 1]
            _, slow = self.chords(nodes[i], nodes[j], speeds[i], speeds[j])    # every new edge weighed alike
            pair = np.concatenate([pair, np.sort(new_pairs, axis=1)])
            weight = np.concatenate([weight, np.linalg.norm(nodes[i] - nodes[j], axis=1) * slow])
        return nodes, speeds, pair, weight, n_bridges, n_planned

    def chords(self, a: np.ndarray, b: np.ndarray, speed_a: np.ndarray, speed_b: np.ndarray):
        """Which chords ``a[i] → b[i]`` are usable (checked points valid where the graph is
        ``free``; midpoint no farther from the manifold than the ends' mean ``d_M`` plus ``sag`` ×
        length) and their mean slowness ``1/S*``: by the trapezoid rule on the ends (free chords
        are about a graph spacing long, short against ε), or where the chord may enter an
        obstacle, over the ends and every checked point (the speed changes within ε there)."""
        if len(a) == 0:
            return np.zeros(0, dtype=bool), np.zeros(0)
        points = np.concatenate([a + t * (b - a) for t in CHORD_CHECKS])
        mid = a + 0.5 * (b - a)
        length = np.linalg.norm(b - a, axis=1)
        d_m = self.scenario.manifold_distance(np.concatenate([mid, a, b])).reshape(3, len(a))
        on = d_m[0] <= (d_m[1] + d_m[2]) / 2 + self.sag * length      # bulge beyond the ends' own d_M
        if self.free:
            valid = self.scenario.is_valid(points).reshape(len(CHORD_CHECKS), len(a)).all(0)
            return valid & on, (1 / speed_a + 1 / speed_b) / 2
        slow = 1 / self.speed(points).reshape(len(CHORD_CHECKS), len(a))
        return on, (0.5 / speed_a + slow.sum(0) + 0.5 / speed_b) / (len(CHORD_CHECKS) + 1)

    def attach(self, q: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Node indices and chord travel times from the point ``q`` to its attachable nearest nodes."""
        _, idx = self.tree.query(q, min(k, len(self.nodes)))
        idx = np.atleast_1d(idx)
        ends = self.nodes[idx]
        speed_q = float(self.speed(q[None])[0])
        ok, slowness = self.chords(np.repeat(q[None], len(idx), 0), ends, np.full(len(idx), speed_q),
                                   self.node_speed[idx])
        return idx[ok], np.linalg.norm(ends[ok] - q, axis=1) * slowness[ok]

    def spine(self, start: np.ndarray, goal: np.ndarray, k: int, edge_path) -> tuple[np.ndarray | None, dict]:
        """The least travel-time path ``start → goal`` whose every edge ``edge_path(a, b)`` can
        follow (``[P, m]`` points or None), as one array of points, with what the search did."""
        n = len(self.nodes)
        s_idx, s_cost = self.attach(start, k)
        g_idx, g_cost = self.attach(goal, k)
        info = {"searches": 0, "edges_removed": 0, "attached": bool(len(s_idx) and len(g_idx))}
        if not info["attached"]:
            return None, info
        i, j, w = self.edges
        rows = np.concatenate([i, j, np.full(len(s_idx), n), g_idx])
        cols = np.concatenate([j, i, s_idx, np.full(len(g_idx), n + 1)])
        weights = np.concatenate([w, w, np.maximum(s_cost, 1e-12), np.maximum(g_cost, 1e-12)])
        points = np.concatenate([self.nodes, start[None], goal[None]])
        graph = csr_matrix((weights, (rows, cols)), shape=(n + 2, n + 2))
        followed: dict[tuple[int, int], np.ndarray | None] = {}
        for _ in range(MAX_SEARCHES):
            info["searches"] += 1
            dist, pred = dijkstra(graph, directed=True, indices=n, return_predecessors=True)
            if not np.isfinite(dist[n + 1]):
                return None, info
            route = [n + 1]
            while route[-1] != n:
                route.append(int(pred[route[-1]]))
            route.reverse()
            pieces, broken = [], None
            for a, b in zip(route[:-1], route[1:]):
                key = (min(a, b), max(a, b))
                if key not in followed:
                    followed[key] = edge_path(points[key[0]], points[key[1]])
                piece = followed[key]
                if piece is None:
                    broken = (a, b)
                    break
                pieces.append(piece if a == key[0] else piece[::-1])
            if broken is None:
                info["graph_time"] = float(dist[n + 1])
                return np.concatenate([pieces[0]] + [p[1:] for p in pieces[1:]]), info
            a, b = broken
            for r, c in ((a, b), (b, a)):     # an edge the check refused costs infinitely much
                if graph[r, c] != 0:
                    graph[r, c] = np.inf
            info["edges_removed"] += 1
        return None, info


class OracleFieldPlanner(Planner):
    """The C-NTFields planning loop (eq. 14, tangential steps, the ``cntfields`` α, r_g and
    iteration cap of the scenario) on the graph-geodesic field described in the module.

    Parameters: ``graph`` (``free``: the free manifold; ``labels``: the one the speed labels
    define, obstacles slow but not forbidden), ``n_samples`` graph nodes (default: 20000 on
    3-D scenarios, 6000 on the arms, where samples come from IK), ``neighbours`` per node, ``attach`` nearest nodes tried when
    attaching a point, ``sag`` (chord-to-manifold bulge allowed, per unit length),
    ``clearance_target`` (m; push the spine toward this clearance first; None: as found),
    ``lam`` (the speed model's λ, default the scenario's recipe: with ``graph="labels"``, what a
    perfect fit of labels with another λ would plan), and the loop's ``alpha``, ``goal_radius``,
    ``max_iterations``."""

    id: ClassVar[str] = "cntfields-oracle"
    GRAPHS: ClassVar[tuple[str, ...]] = ("free", "labels")

    def __init__(self, graph: str = "free", n_samples: int | None = None, neighbours: int = 12, attach: int = 12,
                 sag: float = 0.25, clearance_target: float | None = None, lam: float | None = None,
                 alpha: float | None = None, goal_radius: float | None = None, max_iterations: int | None = None) -> None:
        for name, value in (("neighbours", neighbours), ("attach", attach), ("sag", sag)):
            if not value > 0:
                raise CmpbenchError(f"cntfields-oracle {name} must be > 0, got {value}")
        if graph not in self.GRAPHS:
            raise CmpbenchError(f"cntfields-oracle graph {graph!r} is unknown; use one of {', '.join(self.GRAPHS)}")
        if clearance_target is not None and not clearance_target > 0:
            raise CmpbenchError(f"cntfields-oracle clearance_target must be > 0 (m) or null, got {clearance_target}")
        self.graph_kind, self.n_samples, self.neighbours, self.attach, self.sag = graph, n_samples, neighbours, attach, sag
        self.clearance_target, self.lam = clearance_target, lam
        self.alpha, self.goal_radius, self.max_iterations = alpha, goal_radius, max_iterations

    def setup(self, scenario: Scenario, *, seed: int, device: str = "cpu") -> None:
        super().setup(scenario, seed=seed, device=device)
        cfg = config_for(scenario.id, "cntfields", **({} if self.lam is None else {"lam": self.lam}))
        self.config = cfg
        n = self.n_samples or (20000 if scenario.dim <= 3 else 6000)
        t0 = time.perf_counter()
        rng = np.random.default_rng(seed)
        free = self.graph_kind == "free"
        n_near = 0 if free else int(round(cfg.obstacle_fraction * n))
        nodes = np.asarray(scenario.sample_on_manifold(n - n_near, rng), dtype=np.float64)
        if n_near:
            nodes = np.concatenate([nodes, near_obstacles(scenario, nodes, n_near, cfg, rng)])
        self.bound_margin = BOUND_MARGIN_STEPS * (self.alpha or cfg.alpha)
        inside = self._inside(nodes)
        nodes = nodes[inside]
        self.speed = lambda q: speed_labels(scenario, q, cfg)        # noqa: E731
        self.graph = SampleGraph(scenario, nodes, neighbours=self.neighbours, sag=self.sag, speed=self.speed, free=free,
                                 edge_path=self._edge_path, connect=self._connect if free else None)
        self.graph_info = {**self.graph.info, "nodes_near_limits": int((~inside).sum()), "build_s": time.perf_counter() - t0}

    def _connect(self, a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
        """A path ``a → b`` on the free manifold by ``cbirrt`` (its certified edges, no
        shortcutting), within :data:`BRIDGE_PLAN_S`; None if it finds none. It joins a
        component of the sample graph that no chord reaches, never a query."""
        from cmpbench.registry import make_planner

        planner = make_planner("cbirrt", shortcut_iterations=0)
        planner.setup(self.scenario, seed=self.seed)
        result = planner.solve(Query("bridge", a, b, split="bridge", seed=self.seed), Budget(time_s=BRIDGE_PLAN_S))
        return np.asarray(result.waypoints, dtype=np.float64) if result.claimed_solved else None

    def _edge_path(self, a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
        """The chord ``a → b`` at the scenario's resolution, each interior point projected onto the
        manifold; None if a projection fails or (free graph) a point is invalid: a constrained
        planner's edge."""
        scenario = self.scenario
        n = max(int(np.ceil(np.linalg.norm(b - a) / scenario.resolution)), 1)
        out = [a]
        for t in np.arange(1, n) / n:
            q, ok = scenario.project(a + t * (b - a))
            if not ok:
                return None
            out.append(q)
        out.append(b)
        out = np.array(out)
        if not self._inside(out[1:-1], ends=out[[0, -1]]).all():
            return None
        return out if self.graph_kind == "labels" or scenario.is_valid(out).all() else None

    def _inside(self, q: np.ndarray, ends: np.ndarray | None = None) -> np.ndarray:
        """``[N]``: ``q`` keeps the bound margin from every joint limit, or, on an edge whose
        ``ends`` lie nearer a limit (a query's start or goal near it), keeps the nearer end's
        distance from it: the edge that attaches such an end must be allowed to reach it."""
        lo, hi = self.scenario.bounds[:, 0], self.scenario.bounds[:, 1]
        lo_margin = hi_margin = self.bound_margin
        if ends is not None:
            lo_margin = np.clip(np.minimum(lo_margin, ends.min(axis=0) - lo), 0.0, None)
            hi_margin = np.clip(np.minimum(hi_margin, hi - ends.max(axis=0)), 0.0, None)
        return np.all((q >= lo + lo_margin) & (q <= hi - hi_margin), axis=1)

    def solve(self, query: Query, budget: Budget) -> PlanResult:
        """Deterministic given the graph: a lazy shortest-path search, then the eq. 14 loop."""
        deadline = time.perf_counter() + 0.95 * budget.time_s
        cfg = self.config
        max_it = self.max_iterations or cfg.max_iterations
        if budget.max_iterations is not None:
            max_it = min(max_it, budget.max_iterations)
        alpha = self.alpha or cfg.alpha
        start, goal = np.asarray(query.start, dtype=np.float64), np.asarray(query.goal, dtype=np.float64)
        spine, info = self.graph.spine(start, goal, self.attach, self._edge_path)
        extras = {"graph_connected": spine is not None, "graph_time": info.get("graph_time", float("inf")),
                  "searches": info["searches"], "edges_removed": info["edges_removed"]}
        if spine is None:
            why = "attaches to no graph node" if not info["attached"] else "has no path through the graph"
            return PlanResult.failure(f"the query {why}", failure_kind="no_spine", **extras)
        extras["spine_collides"] = bool(not self.scenario.is_valid(spine).all())   # possible on the labels' graph
        if self.clearance_target is not None:
            push_until = time.perf_counter() + PUSH_SHARE * (deadline - time.perf_counter())
            spine = clearance_band(self.scenario, spine, target=self.clearance_target, iterations=PUSH_ITERATIONS,
                                   tangent_differences=True, deadline=push_until)
        field = PathField(self.scenario, spine, self.speed, spacing=alpha / 5, sigma=alpha, project=False)
        result = bidirectional_descent(self.scenario, start[None], goal[None], field, alpha=alpha,
                                       goal_radius=self.goal_radius or cfg.goal_radius, max_iterations=max_it,
                                       deadline=deadline)[0]
        result.extras.update(extras)
        return result
