"""``torus-maze-n4-v1``, ``torus-maze-n8-v1`` and ``torus-maze-n16-v1``: a point on a torus in R³ that must find its
way through a maze drawn on the torus's surface.

The problem of the torus demo of the IMACS framework (Kingston, Moll & Kavraki, "Exploring
implicit spaces for constrained sampling-based planning", IJRR 2019; OMPL's
``ConstrainedPlanningTorus`` demo): the torus with major radius ``R = 2`` and minor radius
``r = 1`` as the implicit constraint

    F(q) = ‖q − R·(x, y, 0)/‖(x, y)‖‖ − r = √((ρ − R)² + z²) − r,      ρ = ‖(x, y)‖,

and obstacles given by a maze image on the torus's parameter square: the tube angle
``θ = atan2(z, ρ − R)`` (0 on the outer equator, π on the inner one) indexes the image's first
axis, the azimuth ``φ = atan2(y, x)`` its second, both mapped uniformly from ``[0, 2π)`` onto the
pixels, and a point is in collision where its pixel is a wall. The demo loads a picture; here
the maze comes from a seeded generator (:func:`generate_maze`): a *perfect* maze (one route
between any two cells) carved by a randomised depth-first search (the recursive backtracker)
on an ``n × n`` grid of cells that is **periodic in both angles** — the parameter square wraps
on the torus, so the maze has no seam and no border wall, and its routes may go round the
torus either way. Pixels form a ``2n × 2n`` grid: cell ``(a, b)`` is pixel ``(2a + 1, 2b + 1)``,
the wall between it and its ``+θ`` neighbour is pixel ``(2a + 2 mod 2n, 2b + 1)`` (open where the
search carved a passage), likewise in ``φ``; pixels with both indices even are always walls.

Distance and constraint: ``d_M(q) = |√((ρ − R)² + z²) − r|`` is the exact Euclidean distance to
the torus (1-Lipschitz); ``F`` is its signed version (the demo's constraint) and ``project`` the
closed-form closest point. Clearance: the walls are unions of pixel regions
``{θ ∈ I, φ ∈ J}`` of R³, and the distance from ``q`` to such a region is at least the larger of
its distances to ``{θ ∈ I}`` (a wedge about the core circle, rotationally symmetric: in ``q``'s
meridian plane, ``s·sin(Δθ)`` with ``s`` the distance to the core circle and ``Δθ ≤ π/2`` the
angle to the wedge, ``s`` beyond) and to ``{φ ∈ J}`` (a wedge of half-planes about the z-axis:
``ρ·sin(Δφ)``, ``ρ`` beyond): a provable lower bound, exact for pixels next to ``q``'s own
across a face. With ``manifold_lipschitz = 1`` the generic certifier
(:mod:`cmpbench.certify`) proves segments by free-ball covering with it. Units, tolerance and
the splits: ``scenarios/docs/torus-maze.md``.
"""
from __future__ import annotations

import math
from collections.abc import Iterator
from functools import cached_property
from typing import ClassVar

import numpy as np
import torch
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import shortest_path

from cmpbench.queries import query_record
from cmpbench.scenario import Scenario, as_batch
from cmpbench.scenarios.hard_splits import hard_queries

R_MAJOR, R_MINOR = 2.0, 1.0          # the demo's outer and inner radii
#: sha256 of each id's frozen query file (``cmpbench queries ID --write`` prints it).
QUERY_SHA256 = {
    "torus-maze-n4-v1": "261031396308bd0223c18a86bcb43098cafd26571bb1e32d374dd52faa66a275",
    "torus-maze-n8-v1": "46720c22adaec83587e1484f099282e7bae59e55352c5276486e7637d78ba442",
    "torus-maze-n16-v1": "cc4f93551704ca2f8aba7add0b075b0b6c99f823bb779f295c85bf88973d43df",
}
TWO_PI = 2 * np.pi
#: Points of the clearance computed at once (``[chunk, 2n, 2n]`` work arrays).
CHUNK = 2048


def generate_maze(n: int, seed: int) -> np.ndarray:
    """A perfect maze on the periodic ``n × n`` cell grid as a ``[2n, 2n]`` bool array of
    walls (True = blocked): the recursive backtracker (randomised depth-first search) from cell
    ``(0, 0)``, neighbours in the order of ``numpy.random.default_rng(seed)``'s permutations."""
    rng = np.random.default_rng(seed)
    wall = np.ones((2 * n, 2 * n), dtype=bool)
    visited = np.zeros((n, n), dtype=bool)
    steps = ((1, 0), (-1, 0), (0, 1), (0, -1))
    stack = [(0, 0)]
    visited[0, 0] = True
    wall[1, 1] = False
    while stack:
        a, b = stack[-1]
        fresh = [(da, db) for da, db in (steps[k] for k in rng.permutation(4))
                 if not visited[(a + da) % n, (b + db) % n]]
        if not fresh:
            stack.pop()
            continue
        da, db = fresh[0]
        na, nb = (a + da) % n, (b + db) % n
        visited[na, nb] = True
        wall[2 * na + 1, 2 * nb + 1] = False
        wall[(2 * a + 1 + da) % (2 * n), (2 * b + 1 + db) % (2 * n)] = False   # the passage
        stack.append((na, nb))
    return wall


def torus_point(theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Points ``[N, 3]`` of the torus at tube angle ``θ`` and azimuth ``φ``."""
    rho = R_MAJOR + R_MINOR * np.cos(theta)
    return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), R_MINOR * np.sin(theta)])


def torus_angles(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(θ, φ)`` in ``[0, 2π)`` of points ``[N, 3]`` (as the demo's ``ambientToMaze``)."""
    rho = np.hypot(q[:, 0], q[:, 1])
    return np.arctan2(q[:, 2], rho - R_MAJOR) % TWO_PI, np.arctan2(q[:, 1], q[:, 0]) % TWO_PI


class TorusMazeScenario(Scenario):
    """The torus with a generated maze of ``n_cells × n_cells`` cells, its queries drawn from
    ``query_seed``. A registered variant sets these class attributes (``cmpbench.registry``:
    ``TorusMazeScenario(n_cells=8, query_seed=20261217, version=1)``); the maze's seed is
    ``n_cells``, and its queries are at least ``2 n_cells`` pixel steps long through the maze
    (half the grid's width in cell moves)."""

    capabilities = frozenset({"implicit_constraint", "obstacles", "own_projection"})
    manifold_lipschitz = 1.0     # d_M is the exact distance to the torus: 1-Lipschitz (cmpbench.certify)
    hard_count = 25
    n_cells: ClassVar[int]
    query_seed: ClassVar[int]
    version: ClassVar[int] = 1
    maze_seed: ClassVar[int]
    #: Least number of pixel steps through the maze between a query's endpoints (every split).
    min_maze_steps: ClassVar[int]

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        if not hasattr(cls, "n_cells"):
            return
        cls.id = f"torus-maze-n{cls.n_cells}-v{cls.version}"
        cls.maze_seed, cls.min_maze_steps = cls.n_cells, 2 * cls.n_cells
        cls.query_sha256 = QUERY_SHA256.get(cls.id)
        frozen = cls.id in QUERY_SHA256 and cls.version == 1      # the v1 files record their class names
        cls.generator_name = ("cmpbench.scenarios.torus_maze:" + (f"TorusMazeN{cls.n_cells}" if frozen else
                              f"TorusMazeScenario(n_cells={cls.n_cells}, query_seed={cls.query_seed}, version={cls.version})"))

    def __init__(self) -> None:
        self.dim, self.constraint_dim = 3, 1
        self.tolerance = 0.02          # see scenarios/docs/torus-maze.md
        self.resolution = 0.01
        self.goal_radius = 0.05
        # the demo's box ±(R + r), widened by the tolerance so that no state within it of the
        # torus is out of bounds
        self.bounds = np.array([[-(R_MAJOR + R_MINOR + self.tolerance), R_MAJOR + R_MINOR + self.tolerance]] * 3)
        self.walls = generate_maze(self.n_cells, self.maze_seed)
        self.pixels = len(self.walls)

    # ------------------------------------------------------------------ distance, constraint
    def manifold_distance_torch(self, q: torch.Tensor) -> torch.Tensor:
        rho = torch.sqrt(q[..., 0] ** 2 + q[..., 1] ** 2 + 1e-300)
        return (torch.sqrt((rho - R_MAJOR) ** 2 + q[..., 2] ** 2 + 1e-300) - R_MINOR).abs()

    def manifold_distance_numpy(self, q: np.ndarray) -> np.ndarray:
        return np.abs(np.hypot(np.hypot(q[:, 0], q[:, 1]) - R_MAJOR, q[:, 2]) - R_MINOR)

    def constraint(self, q: np.ndarray) -> np.ndarray:
        x = np.asarray(q, dtype=np.float64)
        rho = np.hypot(x[..., 0], x[..., 1])
        return (np.hypot(rho - R_MAJOR, x[..., 2]) - R_MINOR)[..., None]

    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        """``(ρ − R)/s · (x, y)/ρ`` and ``z/s``; undefined on the z-axis and the core circle,
        where the entries are set to 0 (no state near the torus is there)."""
        x = np.asarray(q, dtype=np.float64)
        rho = np.hypot(x[..., 0], x[..., 1])
        s = np.hypot(rho - R_MAJOR, x[..., 2])
        radial = np.divide(rho - R_MAJOR, s * rho, out=np.zeros_like(rho), where=(s > 0) & (rho > 0))
        dz = np.divide(x[..., 2], s, out=np.zeros_like(s), where=s > 0)
        return np.stack([x[..., 0] * radial, x[..., 1] * radial, dz], axis=-1)[..., None, :]

    def closest_points(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The closest torus points ``[N, 3]`` and whether each is unique (off the z-axis and
        the core circle)."""
        q = as_batch(q, 3)
        rho = np.hypot(q[:, 0], q[:, 1])
        radial = np.where(rho[:, None] > 0, q[:, :2] / np.where(rho > 0, rho, 1.0)[:, None], [1.0, 0.0])
        core = np.column_stack([R_MAJOR * radial, np.zeros(len(q))])
        off = q - core
        s = np.linalg.norm(off, axis=1)
        p = core + R_MINOR * np.where(s[:, None] > 0, off / np.where(s > 0, s, 1.0)[:, None], [0.0, 0.0, 1.0])
        return p, (rho > 0) & (s > 0)

    def project(self, q, *, tol=None, max_iter=50):
        """The exact closest point; fails on the z-axis and the core circle (no unique one)."""
        if np.ndim(q) == 1:       # one state in plain floats: OMPL projects one at a time
            x, y, z = (float(v) for v in q)
            rho = math.hypot(x, y)
            if rho == 0.0:
                return np.array([x, y, z]), False
            cx, cy = R_MAJOR * x / rho, R_MAJOR * y / rho
            s = math.sqrt((x - cx) ** 2 + (y - cy) ** 2 + z * z)
            if s == 0.0:
                return np.array([x, y, z]), False
            k = R_MINOR / s
            return np.array([cx + k * (x - cx), cy + k * (y - cy), k * z]), True
        p, ok = self.closest_points(q)
        return p, bool(ok.all())

    # ----------------------------------------------------------------------------- maze
    def pixel_of(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Maze pixel indices ``(i, j)`` ``[N]`` of ``q`` (``i`` from ``θ``, ``j`` from ``φ``)."""
        theta, phi = torus_angles(as_batch(q, 3))
        n = self.pixels
        return (np.floor(theta / TWO_PI * n).astype(int) % n, np.floor(phi / TWO_PI * n).astype(int) % n)

    def collision_free(self, q: np.ndarray) -> np.ndarray:
        if len(q) == 1:           # one state in plain floats: OMPL checks one at a time
            x, y, z = (float(v) for v in q[0])
            n = self.pixels
            i = int(math.atan2(z, math.hypot(x, y) - R_MAJOR) % TWO_PI / TWO_PI * n) % n
            j = int(math.atan2(y, x) % TWO_PI / TWO_PI * n) % n
            return np.array([not self.walls[i, j]])
        i, j = self.pixel_of(q)
        return ~self.walls[i, j]

    def clearance_numpy(self, q: np.ndarray) -> np.ndarray:
        """Signed lower bound on the distance from ``q`` to the pixels of the other kind (walls
        for a free ``q``, free pixels for a blocked one; negative when blocked): per pixel the
        larger of the two wedge distances (module docstring), minimised over the pixels."""
        q = as_batch(q, 3)
        out = np.empty(len(q))
        for lo in range(0, len(q), CHUNK):
            out[lo:lo + CHUNK] = self._clearance_chunk(q[lo:lo + CHUNK])
        return out

    def _clearance_chunk(self, q: np.ndarray) -> np.ndarray:
        n = self.pixels
        width = TWO_PI / n
        centres = (np.arange(n) + 0.5) * width
        theta, phi = torus_angles(q)
        rho = np.hypot(q[:, 0], q[:, 1])
        s = np.hypot(rho - R_MAJOR, q[:, 2])

        def wedge(angle, scale):         # distance to each pixel's angle interval, [N, n]
            gap = np.abs((angle[:, None] - centres[None] + np.pi) % TWO_PI - np.pi) - width / 2
            return scale[:, None] * np.sin(np.clip(gap, 0.0, np.pi / 2))

        d = np.maximum(wedge(theta, s)[:, :, None], wedge(phi, rho)[:, None, :])   # [N, n, n]
        blocked = ~self.collision_free(q)
        to_walls = np.where(self.walls[None], d, np.inf).min(axis=(1, 2))
        to_free = np.where(~self.walls[None], d, np.inf).min(axis=(1, 2))
        return np.where(blocked, -to_free, to_walls)

    def clearance(self, q: torch.Tensor) -> torch.Tensor:
        """:meth:`clearance_numpy` as a tensor (not differentiable: a minimum over pixels)."""
        c = self.clearance_numpy(q.detach().cpu().numpy().astype(np.float64))
        return torch.as_tensor(c, dtype=q.dtype, device=q.device)

    @cached_property
    def maze_steps(self) -> np.ndarray:
        """``[P, P]`` number of pixel steps (4-neighbour, wrapping) between free pixels through
        the maze, pixels numbered ``i · 2n + j``; inf between blocked ones."""
        n = self.pixels
        idx = np.arange(n * n).reshape(n, n)
        free = ~self.walls
        rows, cols = [], []
        for di, dj in ((1, 0), (0, 1)):
            other = np.roll(np.roll(free, -di, axis=0), -dj, axis=1)
            both = free & other
            rows.append(idx[both])
            cols.append(np.roll(np.roll(idx, -di, axis=0), -dj, axis=1)[both])
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n * n, n * n)).tocsr()
        return shortest_path(graph, directed=False, unweighted=True)

    def steps_between(self, a: np.ndarray, b: np.ndarray) -> float:
        """Pixel steps through the maze between the pixels of states ``a`` and ``b``."""
        i, j = self.pixel_of(np.stack([a, b]))
        return float(self.maze_steps[i[0] * self.pixels + j[0], i[1] * self.pixels + j[1]])

    # ---------------------------------------------------------------------------- sampling
    def sample_on_manifold(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` free torus points, uniform by area (``θ`` by rejection from its density
        ``∝ R + r cos θ``, ``φ`` uniform)."""
        out = np.empty((0, 3))
        while len(out) < n:
            theta, phi, u = rng.uniform(0, TWO_PI, 2 * n), rng.uniform(0, TWO_PI, 2 * n), rng.uniform(size=2 * n)
            keep = u * (R_MAJOR + R_MINOR) <= R_MAJOR + R_MINOR * np.cos(theta)
            x = torus_point(theta[keep], phi[keep])
            out = np.concatenate([out, x[self.collision_free(x)]])
        return out[:n]

    # ----------------------------------------------------------------------------- queries
    def pair_candidates(self, rng: np.random.Generator) -> Iterator[tuple[np.ndarray, np.ndarray, dict]]:
        """Independent area-uniform free pairs at least ``min_maze_steps`` pixel steps apart
        through the maze (every split draws its pairs so)."""
        while True:
            a, b = self.sample_on_manifold(2, rng)
            steps = self.steps_between(a, b)
            if steps >= self.min_maze_steps:
                yield a, b, {"maze_steps": int(steps)}

    def hard_candidates(self, rng: np.random.Generator):
        """The hard split draws its candidates as the other splits do; its rule is the default,
        *projected chord fails* (:meth:`Scenario.is_hard_query`)."""
        return self.pair_candidates(rng)

    def _draw(self, stream, n: int, prefix: str) -> list[dict]:
        """The next ``n`` candidates of ``stream`` as query records ``prefix-0 …``."""
        out = []
        for k in range(n):
            a, b, meta = next(stream)
            out.append(query_record(f"{prefix}-{k}", a, b, **meta))
        return out

    def diameter_query(self) -> dict:
        """The demo's single query, made from the maze: the centres of the two cells farthest
        apart through the maze (the ends of the maze's longest route; first pair in pixel order)."""
        n = self.pixels
        cells = np.array([(2 * a + 1) * n + 2 * b + 1 for a in range(self.n_cells) for b in range(self.n_cells)])
        steps = self.maze_steps[np.ix_(cells, cells)]
        u, v = np.unravel_index(int(np.argmax(steps)), steps.shape)
        ends = []
        for c in (cells[u], cells[v]):
            i, j = divmod(int(c), n)
            ends.append(torus_point(np.array([(i + 0.5) * TWO_PI / n]), np.array([(j + 0.5) * TWO_PI / n]))[0])
        return query_record("diameter", ends[0], ends[1], maze_steps=int(steps[u, v]))

    def generate_queries(self) -> dict:
        rng = np.random.default_rng(self.query_seed)
        stream = self.pair_candidates(rng)
        test = [self.diameter_query()] + self._draw(stream, 29, "test")
        return {"scenario": self.id, "seed": self.query_seed,
                "generator": f"{self.generator_name}.generate_queries",
                "splits": {"test": test, "train": self._draw(stream, 50, "train"),
                           "warmup": self._draw(stream, 5, "warmup"),
                           "hard": hard_queries(self, self.query_seed)}}

    # ------------------------------------------------------------------------------ render
    def render(self, paths, file, *, title=None, labels=None) -> None:
        """The torus textured with the maze (walls dark) under the first path, and beside it
        one map of the (θ, φ) parameter square per path (the maze as the demo's image; a path
        that wraps round the torus is cut at the seam)."""
        from cmpbench.report.figures import draw_paths_3d, plt, reproducible_metadata

        n_maps = max(1, len(paths))
        fig = plt.figure(figsize=(2.6 * (1 + n_maps), 2.6))
        ax = fig.add_subplot(1, 1 + n_maps, 1, projection="3d", computed_zorder=False)
        res = 4 * self.pixels
        tt, pp = np.meshgrid(np.linspace(0, TWO_PI, res + 1), np.linspace(0, TWO_PI, res + 1), indexing="ij")
        rho = R_MAJOR + R_MINOR * np.cos(tt)
        mid = ((np.arange(res) + 0.5) * self.pixels / res).astype(int)
        shade = np.where(self.walls[np.ix_(mid, mid)], 0.25, 0.92)
        ax.plot_surface(rho * np.cos(pp), rho * np.sin(pp), R_MINOR * np.sin(tt), facecolors=plt.cm.gray(shade),
                        rstride=1, cstride=1, linewidth=0, antialiased=False, shade=False, zorder=1)
        if paths:     # drawn over the surface (also where it runs on the far side)
            draw_paths_3d(ax, [paths[0]], lw=1.2)
        lim = R_MAJOR + R_MINOR
        ax.set(xlim=(-lim, lim), ylim=(-lim, lim), zlim=(-R_MINOR, R_MINOR))
        ax.set_box_aspect((lim, lim, R_MINOR), zoom=1.4)
        ax.set_axis_off()
        ax.view_init(elev=55, azim=-60)
        for k in range(n_maps):
            m = fig.add_subplot(1, 1 + n_maps, 2 + k)
            m.imshow(self.walls.T, origin="lower", extent=(0, TWO_PI, 0, TWO_PI), cmap="gray_r", vmin=0, vmax=1.6)
            if paths:
                theta, phi = torus_angles(np.asarray(paths[k], float))
                cut = np.flatnonzero((np.abs(np.diff(theta)) > np.pi) | (np.abs(np.diff(phi)) > np.pi)) + 1
                for piece_t, piece_p in zip(np.split(theta, cut), np.split(phi, cut)):
                    m.plot(piece_t, piece_p, color=f"C{k}", lw=1.4)
                m.plot(theta[0], phi[0], "ko", ms=3)
                m.plot(theta[-1], phi[-1], "k*", ms=6)
            m.set_xlabel("θ (tube angle)", fontsize=7)
            m.set_ylabel("φ (azimuth)", fontsize=7)
            m.tick_params(labelsize=6)
            if labels:
                m.set_title(labels[k], fontsize=7, color=f"C{k}")
        fig.suptitle(title or self.id, fontsize=9)
        fig.savefig(file, dpi=110, bbox_inches="tight", metadata=reproducible_metadata(file))
        plt.close(fig)
