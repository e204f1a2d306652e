"""``geometric-v1`` and ``geometric-obstacles-v1``: the sequenced manifolds of Englert et al. 2020
("Sampling-based motion planning on sequenced manifolds"), as used by the C-NTFields paper
(units, tolerance and queries in ``scenarios/docs/geometric.md``).

A point robot in ``Q = [-6, 6]³`` must stay on the union of three surfaces of revolution about
the z-axis, visited in order from start to goal:

0. ``upper``: the paraboloid ``z = 0.1 ρ² + 2`` for ``ρ ≥ 2``   (``ρ = √(x² + y²)``),
1. ``cylinder``: ``ρ = 2`` for ``|z| ≤ 2.4``,
2. ``lower``: the paraboloid ``z = −0.1 ρ² − 2`` for ``ρ ≥ 2``.

Consecutive pieces meet in the circles ``ρ = 2, z = ±2.4``, so the union is one connected
surface without boundary (the paraboloids open outward to infinity; ``Q`` clips them). The inner
caps (``ρ < 2``) are not part of it: the start ``(3.5, 3.5, 4.45)`` lies on the outer part.

Exact distances: a surface of revolution's closest point to ``q`` lies in ``q``'s meridian
half-plane, so each piece reduces to a 2-D curve in ``(ρ, z)``. The cylinder piece is a segment
(closed form). For the paraboloid piece the stationary points of ``(t − ρ)² + (0.1 t² + 2 − z)²``
are the real roots of a depressed cubic; only its largest root can exceed ``t = 2``, and the
foot is ``max(root, 2)`` (closed form, Cardano / trigonometric, polished by Newton steps).

Sign and constraint: the union splits R³ into an *outside* (``ρ > 2`` and ``|z| < 0.1 ρ² + 2``)
and an inside, so the signed distance to the union (positive outside) is continuous. It is the
one constraint row; its Jacobian is the outward unit vector ``±(q − p)/‖q − p‖`` (on the surface,
the outward normal of the nearest piece). Gauss-Newton on it lands on ``p`` in one step.
"""
from __future__ import annotations

import abc
import math
from functools import cached_property

import numpy as np
import torch

from cmpbench.certify import certify_point_segments, segments_hit_boxes
from cmpbench.queries import query_record, random_pairs
from cmpbench.scenario import Scenario, as_batch
from cmpbench.types import CmpbenchError
from cmpbench.scenarios._closest import ON_SET, closest_point_distance
from cmpbench.scenarios.hard_splits import hard_queries, projected_chord_fails, projected_chord_fails_or_long

A, C, R = 0.1, 2.0, 2.0          # paraboloids z = ±(A ρ² + C), cylinder ρ = R
Z_EDGE = A * R**2 + C            # 2.4: height of the two transition circles
HALF_WIDTH = 6.0                 # Q = [-6, 6]³
START, GOAL = (3.5, 3.5, 4.45), (-3.5, -3.5, -4.45)
#: (z-centre, half-size x, half-size y, half-size z) of the four boxes, centred on the z-axis.
BOXES = ((2.0, 0.5, 3.0, 1.5), (2.0, 3.0, 0.5, 1.5), (-2.0, 0.5, 3.0, 1.5), (-2.0, 3.0, 0.5, 1.5))
QUERY_SEED = 20261216
MIN_SEPARATION = 2.0


def _meridian(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``ρ`` and the unit radial direction ``[N, 2]`` (``+x`` on the axis, where any is closest)."""
    rho = np.hypot(q[:, 0], q[:, 1])
    safe = np.where(rho > 0, rho, 1.0)
    radial = np.where(rho[:, None] > 0, q[:, :2] / safe[:, None], [1.0, 0.0])
    return rho, radial


def _meridian_one(q: tuple[float, float, float]) -> tuple[float, tuple[float, float]]:
    rho = math.hypot(q[0], q[1])
    return rho, ((q[0] / rho, q[1] / rho) if rho > 0 else (1.0, 0.0))


def _lift(t: np.ndarray, z: np.ndarray, radial: np.ndarray) -> np.ndarray:
    return np.column_stack([t[:, None] * radial, z])


def _upper_parabola_foot(rho: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Parameter ``t ≥ R`` of the closest point ``(t, A t² + C)`` to ``(ρ ≥ 0, z)``.

    ``d/dt [(t − ρ)² + (A t² + C − z)²] / 2 = g(t) = 2A² t³ + (1 + 2A(C − z)) t − ρ``, a depressed
    cubic. Its roots sum to 0 and multiply to ``ρ / 2A² ≥ 0``, so besides the largest root
    ``t* ≥ 0`` any real roots are ≤ 0 < R: on ``[R, ∞)`` the squared distance falls until ``t*``
    and rises after it, and the foot is exactly ``max(t*, R)``.
    """
    lin = 1 + 2 * A * (C - z)
    p, qc = lin / (2 * A**2), -rho / (2 * A**2)
    disc = (qc / 2) ** 2 + (p / 3) ** 3
    sq = np.sqrt(np.maximum(disc, 0.0))
    cardano = np.cbrt(-qc / 2 + sq) + np.cbrt(-qc / 2 - sq)      # the one real root, disc > 0
    neg_p = np.minimum(p, 0.0)                                  # p ≤ 0 wherever disc ≤ 0
    mag = 2 * np.sqrt(-neg_p / 3)
    arg = np.clip(np.divide(3 * qc, neg_p * mag, out=np.zeros_like(qc), where=neg_p * mag != 0), -1, 1)
    t = np.where(disc > 0, cardano, mag * np.cos(np.arccos(arg) / 3))   # largest of three, disc ≤ 0
    for _ in range(2):  # Newton steps against cancellation in the closed forms (g' > 0 at t* > 0)
        dg = 6 * A**2 * t**2 + lin
        t = t - np.divide(2 * A**2 * t**3 + lin * t - rho, dg, out=np.zeros_like(t), where=dg > 1e-12)
    return np.maximum(t, R)


def _upper_parabola_foot_one(rho: float, z: float) -> float:
    """:func:`_upper_parabola_foot` for one point in plain floats: OMPL calls the constraint one
    state at a time, where numpy's per-call overhead would cost ~10x more than the arithmetic."""
    lin = 1 + 2 * A * (C - z)
    p, qc = lin / (2 * A**2), -rho / (2 * A**2)
    disc = (qc / 2) ** 2 + (p / 3) ** 3
    if disc > 0:
        sq = math.sqrt(disc)
        t = math.cbrt(-qc / 2 + sq) + math.cbrt(-qc / 2 - sq)
    else:
        mag = 2 * math.sqrt(-min(p, 0.0) / 3)
        arg = max(-1.0, min(1.0, 3 * qc / (p * mag))) if p * mag != 0 else 0.0
        t = mag * math.cos(math.acos(arg) / 3)
    for _ in range(2):
        dg = 6 * A**2 * t * t + lin
        if dg > 1e-12:
            t -= (2 * A**2 * t**3 + lin * t - rho) / dg
    return max(t, R)


class Stage(abc.ABC):
    """One piece of the union: its exact closest point, distance, outward normal, and a
    constraint row (the signed distance to the piece, positive on its outward side)."""

    name: str

    @abc.abstractmethod
    def closest_points(self, q: np.ndarray) -> np.ndarray:
        """Closest points ``[N, 3]`` on the piece."""

    @abc.abstractmethod
    def normals_at(self, p: np.ndarray) -> np.ndarray:
        """Outward unit normal ``[N, 3]`` at points ``p`` of the piece."""

    @abc.abstractmethod
    def closest_one(self, q: tuple[float, float, float]) -> tuple[float, float, float]:
        """``closest_points`` for one state in plain floats (the per-state path)."""

    @abc.abstractmethod
    def normal_one(self, p: tuple[float, float, float]) -> tuple[float, float, float]:
        """``normals_at`` for one point in plain floats."""

    def distance(self, q: np.ndarray) -> np.ndarray:
        q = as_batch(q, 3)
        return np.linalg.norm(q - self.closest_points(q), axis=1)

    def signed_distance(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = as_batch(q, 3)
        p = self.closest_points(q)
        return _signed(q, p, self.normals_at(p), sign=None)

    def _signed_one(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        x = tuple(float(v) for v in q)
        p = self.closest_one(x)
        return _signed_one(x, p, self.normal_one(p), sign=None)

    def constraint(self, q: np.ndarray) -> np.ndarray:
        if np.ndim(q) == 1:
            return np.array([self._signed_one(as_batch(q, 3)[0])[0]])
        return self.signed_distance(q)[0][:, None]

    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        if np.ndim(q) == 1:
            return self._signed_one(as_batch(q, 3)[0])[1][None]
        return self.signed_distance(q)[1][:, None, :]

    def project(self, q: np.ndarray) -> tuple[np.ndarray, bool]:
        if np.ndim(q) == 1:
            return np.array(self.closest_one(tuple(float(v) for v in as_batch(q, 3)[0]))), True
        return self.closest_points(as_batch(q, 3)), True

    def __repr__(self) -> str:
        return f"<Stage {self.name}>"


class ParaboloidPiece(Stage):
    """``z = sheet·(A ρ² + C)`` for ``ρ ≥ R``; ``sheet`` is +1 (upper) or −1 (lower)."""

    def __init__(self, name: str, sheet: int) -> None:
        self.name, self.sheet = name, sheet

    def closest_points(self, q):
        rho, radial = _meridian(q)
        t = _upper_parabola_foot(rho, self.sheet * q[:, 2])   # mirror the lower sheet onto the upper
        return _lift(t, self.sheet * (A * t**2 + C), radial)

    def normals_at(self, p):
        n = np.column_stack([2 * A * p[:, 0], 2 * A * p[:, 1], np.full(len(p), -float(self.sheet))])
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    def closest_one(self, q):
        rho, (ux, uy) = _meridian_one(q)
        t = _upper_parabola_foot_one(rho, self.sheet * q[2])
        return t * ux, t * uy, self.sheet * (A * t * t + C)

    def normal_one(self, p):
        nx, ny, nz = 2 * A * p[0], 2 * A * p[1], -float(self.sheet)
        norm = math.sqrt(nx * nx + ny * ny + nz * nz)
        return nx / norm, ny / norm, nz / norm


class CylinderPiece(Stage):
    name = "cylinder"

    def closest_points(self, q):
        _, radial = _meridian(q)
        return _lift(np.full(len(q), R), np.clip(q[:, 2], -Z_EDGE, Z_EDGE), radial)

    def normals_at(self, p):
        _, radial = _meridian(p)
        return np.column_stack([radial, np.zeros(len(p))])

    def closest_one(self, q):
        _, (ux, uy) = _meridian_one(q)
        return R * ux, R * uy, min(max(q[2], -Z_EDGE), Z_EDGE)

    def normal_one(self, p):
        _, (ux, uy) = _meridian_one(p)
        return ux, uy, 0.0


def _signed(q, p, normal, sign):
    """Signed distance and its gradient from closest points and outward normals. ``sign=None``
    takes the side from ``(q − p)·normal``, which is exact where ``p`` is inside the piece."""
    diff = q - p
    dist = np.linalg.norm(diff, axis=1)
    if sign is None:
        sign = np.where(np.einsum("ij,ij->i", diff, normal) < 0, -1.0, 1.0)
    on = dist <= ON_SET
    grad = np.where(on[:, None], normal, sign[:, None] * diff / np.where(on, 1.0, dist)[:, None])
    return sign * dist, grad


def _signed_one(q, p, normal, sign):
    """:func:`_signed` for one state in plain floats; returns ``(F, ∂F/∂q [3])``."""
    diff = (q[0] - p[0], q[1] - p[1], q[2] - p[2])
    dist = math.sqrt(diff[0] ** 2 + diff[1] ** 2 + diff[2] ** 2)
    if sign is None:
        sign = -1.0 if diff[0] * normal[0] + diff[1] * normal[1] + diff[2] * normal[2] < 0 else 1.0
    grad = normal if dist <= ON_SET else tuple(sign * d / dist for d in diff)
    return sign * dist, np.array(grad)


def outside(q: np.ndarray) -> np.ndarray:
    """Whether ``q`` lies on the outward side of the union (between the sheets, off the tube)."""
    rho = np.hypot(q[:, 0], q[:, 1])
    return (rho > R) & (np.abs(q[:, 2]) < A * rho**2 + C)


class GeometricScenario(Scenario):
    """The three sequenced surfaces in ``[-6, 6]³`` without obstacles.

    For planners that use the sequence: ``stages`` (upper, cylinder, lower), ``stage_index(q)``
    and ``sample_transition(i, n, rng)`` (points on the circle where stage ``i`` meets ``i + 1``).
    """

    id = "geometric-v1"
    capabilities = frozenset({"implicit_constraint", "staged", "own_projection"})   # stages, stage_index, sample_transition
    manifold_lipschitz = 1.0     # d_M is the exact distance to the union: 1-Lipschitz (cmpbench.certify)
    query_sha256 = "dedd4d22f7d26729bae83799e4eafe92cc4adcd5e6f8744483ab0172559f94a2"

    def __init__(self) -> None:
        self.dim, self.constraint_dim = 3, 1
        self.bounds = np.array([[-HALF_WIDTH, HALF_WIDTH]] * 3)
        self.tolerance = 0.2       # see scenarios/docs/geometric.md
        self.resolution = 0.05
        self.goal_radius = 0.2
        self.stages: list[Stage] = [ParaboloidPiece("upper", +1), CylinderPiece(), ParaboloidPiece("lower", -1)]

    # ------------------------------------------------------------------ distance to the union
    def _nearest(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Closest points on the union ``[N, 3]`` and the index of the piece they lie on ``[N]``."""
        feet = np.stack([s.closest_points(q) for s in self.stages])              # [3, N, 3]
        idx = np.argmin(np.linalg.norm(feet - q[None], axis=2), axis=0)
        return feet[idx, np.arange(len(q))], idx

    def closest_points(self, q: np.ndarray) -> np.ndarray:
        return self._nearest(as_batch(q, 3))[0]

    def stage_index(self, q: np.ndarray) -> np.ndarray:
        """Index into ``stages`` of the nearest piece, ``[N]`` (ties go to the earlier stage)."""
        return self._nearest(as_batch(q, 3))[1]

    def manifold_distance_torch(self, q: torch.Tensor) -> torch.Tensor:
        return closest_point_distance(q, self.closest_points, 3)

    def manifold_distance_numpy(self, q: np.ndarray) -> np.ndarray:
        return np.linalg.norm(q - self.closest_points(q), axis=1)

    def _signed_union(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = as_batch(q, 3)
        p, idx = self._nearest(q)
        normal = np.empty_like(p)
        for i, stage in enumerate(self.stages):
            normal[idx == i] = stage.normals_at(p[idx == i])
        return _signed(q, p, normal, sign=np.where(outside(q), 1.0, -1.0))

    def _nearest_one(self, q: np.ndarray) -> tuple[tuple[float, float, float], int]:
        x = tuple(float(v) for v in as_batch(q, 3)[0])
        feet = [stage.closest_one(x) for stage in self.stages]
        idx = min(range(3), key=lambda i: math.dist(x, feet[i]))
        return feet[idx], idx

    def _signed_union_one(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        p, idx = self._nearest_one(q)
        x = tuple(float(v) for v in q)
        rho = math.hypot(x[0], x[1])
        sign = 1.0 if rho > R and abs(x[2]) < A * rho * rho + C else -1.0
        return _signed_one(x, p, self.stages[idx].normal_one(p), sign)

    def constraint(self, q: np.ndarray) -> np.ndarray:
        if np.ndim(q) == 1:
            return np.array([self._signed_union_one(q)[0]])
        return self._signed_union(q)[0][:, None]

    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        if np.ndim(q) == 1:
            return self._signed_union_one(q)[1][None]
        return self._signed_union(q)[1][:, None, :]

    def project(self, q, *, tol=None, max_iter=50):
        """The exact closest point on the union (``[m]`` or batched ``[N, m]``)."""
        if np.ndim(q) == 1:
            return np.array(self._nearest_one(q)[0]), True
        return self.closest_points(q), True

    # ---------------------------------------------------------------------------- sampling
    def sample_on_stage(self, i: int, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` valid points distributed uniformly by area on stage ``i`` (within ``Q``)."""
        return self._rejection(lambda m: _area_uniform(i, m, rng), n)

    def sample_on_manifold(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` valid points distributed uniformly by area on the union (within ``Q``)."""
        weights = np.array([_piece_area(i) for i in range(3)])

        def draw(m):
            which = rng.choice(3, size=m, p=weights / weights.sum())
            x = np.empty((m, 3))
            for i in range(3):
                x[which == i] = _area_uniform(i, int((which == i).sum()), rng)
            return x
        return self._rejection(draw, n)

    def sample_transition(self, i: int, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` valid points on the circle where ``stages[i]`` meets ``stages[i + 1]``."""
        if i not in (0, 1):
            raise CmpbenchError(f"transition index {i} does not exist; stages 0-1 and 1-2 meet (use 0 or 1)")
        z = Z_EDGE if i == 0 else -Z_EDGE

        def draw(m):
            phi = rng.uniform(0, 2 * np.pi, m)
            return np.column_stack([R * np.cos(phi), R * np.sin(phi), np.full(m, z)])
        return self._rejection(draw, n)

    def _rejection(self, draw, n: int) -> np.ndarray:
        out = np.empty((0, 3))
        for _ in range(1000):
            if len(out) >= n:
                return out[:n]
            x = draw(2 * n + 8)
            out = np.concatenate([out, x[self.is_valid(x)]])
        raise CmpbenchError(f"{self.id}: could not draw {n} valid samples; the valid region is too small")

    # ----------------------------------------------------------- hard split and references
    #: Hard queries: 25 (sampling planners run 10 times on each query of these scenarios).
    hard_count = 25
    hard_min_separation = MIN_SEPARATION

    def is_hard_query(self, start: np.ndarray, goal: np.ndarray) -> bool:
        """*Projected chord fails*, or its projection is ``LONG_CHORD`` × the chord or longer
        (without obstacles a chord passing close to the z-axis swings round)."""
        return projected_chord_fails_or_long(self, start, goal)

    def reference_method(self) -> dict:
        from cmpbench.references import GEOMETRIC_SPACINGS

        return {"method": "graph search on a 320-azimuth x 0.08-arc-length grid over the three surfaces and "
                          "their transition circles (edges through boxes dropped), pulled taut on the manifold",
                "spacing": GEOMETRIC_SPACINGS[-1],
                "accuracy": "chord polyline at 0.05: within -3e-5 relative of the continuous path in its "
                            "route; the route is the graph's shortest (a near-tie between routes can be missed)"}

    def reference_length(self, start: np.ndarray, goal: np.ndarray) -> float:
        from cmpbench.references import GEOMETRIC_SPACINGS, graph_route_length

        return graph_route_length(self, self._reference_graph, start, goal, GEOMETRIC_SPACINGS)

    @cached_property
    def _reference_graph(self):
        from cmpbench.references import geometric_graph

        return geometric_graph(self)

    # ----------------------------------------------------------------------------- queries
    def generate_queries(self) -> dict:
        """The paper's pair first, then 24 pairs cycling through same-surface and cross-surface
        stage combinations, then random train/warm-up pairs on the union."""
        rng = np.random.default_rng(QUERY_SEED)
        test = [query_record("paper-0", START, GOAL, stages=[0, 2])]
        kinds = [(0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2)] * 4
        for a, b in kinds:
            while True:
                s, g = self.sample_on_stage(a, 1, rng)[0], self.sample_on_stage(b, 1, rng)[0]
                if np.linalg.norm(s - g) >= MIN_SEPARATION:
                    break
            test.append(query_record(f"test-{len(test) - 1}", s, g, stages=[a, b]))
        splits = {"test": test,
                  "train": random_pairs(self, rng, 100, "train", min_separation=MIN_SEPARATION),
                  "warmup": random_pairs(self, rng, 5, "warmup", min_separation=MIN_SEPARATION),
                  "hard": hard_queries(self, QUERY_SEED)}
        return {"scenario": self.id, "seed": QUERY_SEED,
                "generator": f"scenarios.geometric:{type(self).__name__}.generate_queries", "splits": splits}

    def render(self, paths: list[np.ndarray], file, *, title: str | None = None, labels: list[str] | None = None) -> None:
        """The three pieces (clipped at ρ = 6), the boxes if any, and the paths."""
        _render(self, paths, file, title, labels)


class GeometricObstaclesScenario(GeometricScenario):
    """The same surfaces with the four boxes of §4.2 (plus-shaped walls above and below z = 0)."""

    id = "geometric-obstacles-v1"
    capabilities = GeometricScenario.capabilities | {"obstacles"}
    query_sha256 = "4b84ba71191bfb3a580d3b54c98a0035360ad1ae89be952ca056d82bfc9a8528"

    def __init__(self) -> None:
        super().__init__()
        self.boxes = np.array([[0.0, 0.0, zc, hx, hy, hz] for zc, hx, hy, hz in BOXES])  # centre, half-sizes

    def is_hard_query(self, start: np.ndarray, goal: np.ndarray) -> bool:
        """*Projected chord fails* (the boxes make it fail; no length clause)."""
        return projected_chord_fails(self, start, goal)

    def collision_free(self, q: np.ndarray) -> np.ndarray:
        """Free unless inside or on a (closed) box."""
        q = as_batch(q, 3)
        depth = np.abs(q[:, None, :] - self.boxes[None, :, :3]) - self.boxes[None, :, 3:]   # [N, 4, 3]
        return ~np.any(np.all(depth <= 0, axis=2), axis=1)

    def certify_segments(self, a: np.ndarray, b: np.ndarray) -> list[str]:
        """Boxes by the exact slab test on each segment; ``d_M`` by the Lipschitz bisection."""
        a, b = as_batch(a, 3), as_batch(b, 3)
        return certify_point_segments(self, a, b, blocked=segments_hit_boxes(a, b, self.boxes))

    def clearance(self, q: torch.Tensor) -> torch.Tensor:
        """Signed distance to the union of the boxes: exact outside, negative inside."""
        boxes = torch.as_tensor(self.boxes, dtype=q.dtype, device=q.device)
        depth = (q[:, None, :] - boxes[None, :, :3]).abs() - boxes[None, :, 3:]         # [N, 4, 3]
        outer = depth.clamp_min(0).norm(dim=2)
        inner = depth.max(dim=2).values.clamp_max(0)
        return (outer + inner).min(dim=1).values


# --------------------------------------------------------------------- area-uniform pieces
_RHO_MAX = np.sqrt((HALF_WIDTH - C) / A)   # where a paraboloid leaves Q through z = ±6


def _piece_area(i: int) -> float:
    """Area of piece ``i`` before clipping by ``|x|, |y| ≤ 6`` (what ``_area_uniform`` draws on)."""
    if i == 1:
        return 2 * np.pi * R * 2 * Z_EDGE
    k = 4 * A**2
    return 2 * np.pi * ((1 + k * _RHO_MAX**2) ** 1.5 - (1 + k * R**2) ** 1.5) / (3 * k)


def _area_uniform(i: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` points uniform by area on piece ``i`` for ``ρ ≤ √40`` (rejection by bounds follows)."""
    phi = rng.uniform(0, 2 * np.pi, n)
    if i == 1:
        return np.column_stack([R * np.cos(phi), R * np.sin(phi), rng.uniform(-Z_EDGE, Z_EDGE, n)])
    # Area element ρ √(1 + 4A²ρ²) dρ dφ: invert its integral ∝ (1 + 4A²ρ²)^{3/2}.
    k = 4 * A**2
    lo, hi = (1 + k * R**2) ** 1.5, (1 + k * _RHO_MAX**2) ** 1.5
    rho = np.sqrt(((lo + rng.random(n) * (hi - lo)) ** (2 / 3) - 1) / k)
    sheet = 1.0 if i == 0 else -1.0
    return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), sheet * (A * rho**2 + C)])


def _render(scenario: GeometricScenario, paths: list[np.ndarray], file, title: str | None, labels) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from cmpbench.report.figures import path_panels

    phi = np.linspace(0, 2 * np.pi, 73)
    rho = np.linspace(R, HALF_WIDTH, 17)
    corners = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)
    quads = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]

    def background(ax):
        for sheet in (1.0, -1.0):
            rr, pp = np.meshgrid(rho, phi)
            ax.plot_surface(rr * np.cos(pp), rr * np.sin(pp), sheet * (A * rr**2 + C), color="C0", alpha=0.15,
                            linewidth=0.1, edgecolor="C0")
        zz, pp = np.meshgrid(np.linspace(-Z_EDGE, Z_EDGE, 9), phi)
        ax.plot_surface(R * np.cos(pp), R * np.sin(pp), zz, color="C2", alpha=0.15, linewidth=0.1, edgecolor="C2")
        for box in getattr(scenario, "boxes", []):
            v = box[:3] + corners * box[3:]
            ax.add_collection3d(Poly3DCollection([v[f] for f in quads], facecolor="0.4", edgecolor="0.2",
                                                 alpha=0.3, linewidth=0.3))

    lim = (-HALF_WIDTH, HALF_WIDTH)
    path_panels(paths, file, background, labels=labels, title=title, view=(20, -50), limits=[lim] * 3,
                first_color=3)
