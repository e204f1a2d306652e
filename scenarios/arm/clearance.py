"""A batched torch clearance of the arm that is conservative with respect to pybullet.

pybullet collides each link mesh as its convex hull ``P``. Every link (and tool part) gets
two outer models, both of which contain ``P``:

* a polytope ``Q ⊇ P`` whose faces are P's supporting planes along a fixed set of directions
  ``G`` (128 Fibonacci directions ± and the link axes) — at most a couple of millimetres
  larger than ``P`` — with its vertices;
* spheres covering P's surface (k-means centres inside ``P``; radius = farthest dense surface
  sample assigned, plus that sample set's measured covering radius with a safety factor).

Against a box the clearance is a separating-axis bound: for any unit axis ``u``, the gap
between the projections of ``Q`` and the box is ≤ their Euclidean distance, and ≤ 0 if they
overlap. Axes used: the directions ``G`` of the link (whose supports are precomputed) and the
box's own axes. Between two links, the bound is the larger of the sphere-sphere gap and the
polytope projection gap along the axis joining their closest spheres and along the world axes.
Every term is therefore a lower bound of the true distance between the hulls: the clearance
never reports a colliding configuration as free (tested against pybullet), and it is tight
where a box face or a link's face direction separates (boards, shelf edges).
"""
from __future__ import annotations

import numpy as np
import torch
import trimesh
from scipy.cluster.vq import kmeans2
from scipy.spatial import ConvexHull, HalfspaceIntersection, cKDTree

#: Subtracted from every bound: pybullet's convex hulls and collision margins put its surfaces up
#: to ~1–2 mm off the exact hulls (measured), and a lower bound must hold against pybullet.
MARGIN = 0.005
_SEED = 7


def cover_spheres(shape: trimesh.Trimesh, k: int, seed: int = _SEED) -> np.ndarray:
    """``[k, 4]`` spheres (centre, radius) whose union contains the surface of ``shape``."""
    rng = np.random.default_rng(seed)
    lo, hi = shape.bounds
    box = rng.uniform(lo, hi, size=(4000, 3))
    planes = ConvexHull(shape.convex_hull.vertices).equations          # a·x + b ≤ 0 inside
    inner = box[(box @ planes[:, :3].T + planes[:, 3] <= 0).all(axis=1)]
    centres, _ = kmeans2(np.asarray(inner, float), k, seed=rng, minit="++")
    surface = np.concatenate([trimesh.sample.sample_surface(shape, 2000, seed=seed)[0], shape.vertices])
    test = trimesh.sample.sample_surface(shape, 10000, seed=seed + 1)[0]
    cover = cKDTree(surface).query(test)[0].max() * 1.2 + 1e-4
    dist, idx = cKDTree(centres).query(surface)
    radius = np.array([dist[idx == j].max() if np.any(idx == j) else 0.0 for j in range(k)])
    keep = radius > 0
    return np.concatenate([centres[keep], (radius[keep] + cover)[:, None]], axis=1)


def fibonacci_directions(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = np.pi * (1 + 5 ** 0.5) * i
    r = np.sqrt(1 - z ** 2)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


#: Directions (link frame) of the outer polytopes' faces: symmetric, so index d + D/2 is −G[d].
_HALF = np.concatenate([np.eye(3), fibonacci_directions(64)])
DIRECTIONS = np.concatenate([_HALF, -_HALF])


def outer_polytope(shape: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """Vertices of ``Q = {x : g·x ≤ h_P(g), g ∈ DIRECTIONS} ⊇ hull(shape)`` and ``h_P(DIRECTIONS)``."""
    v = np.asarray(shape.convex_hull.vertices, float)
    support = (v @ DIRECTIONS.T).max(axis=0)
    inner = v.mean(axis=0)
    hs = HalfspaceIntersection(np.concatenate([DIRECTIONS, -support[:, None]], axis=1), inner)
    verts = hs.intersections[ConvexHull(hs.intersections).vertices]
    return verts, (verts @ DIRECTIONS.T).max(axis=0)


class ArmGeometry:
    """Outer models of the geometry links ``spheres`` names (``{link: spheres to fit}``, taken in
    the order of ``hulls``: ``{link: hull in its frame}``), posed in batch by ``poses``
    (``(q, links) -> [N, L, 4, 4]``, torch); ``moving``: the links that can meet obstacles (a
    fixed base stands clear of everything); ``self_pairs``: the checked link pairs."""

    def __init__(self, hulls: dict, spheres: dict[str, int], moving: set[str], poses,
                 self_pairs: list[tuple[str, str]]) -> None:
        self.links = [name for name in hulls if name in spheres]
        fitted = [cover_spheres(hulls[name], spheres[name]) for name in self.links]
        self.link_of = torch.tensor(np.concatenate([[i] * len(s) for i, s in enumerate(fitted)]))
        sph = torch.tensor(np.concatenate(fitted))
        self.centres, self.radii = sph[:, :3], sph[:, 3]
        polys = [outer_polytope(hulls[name]) for name in self.links]
        n_v = max(len(v) for v, _ in polys)   # pad with repeats so links batch as [L, V, 3]
        self.vertices = torch.tensor(np.stack([np.concatenate([v, np.repeat(v[:1], n_v - len(v), 0)]) for v, _ in polys]))
        self.support = torch.tensor(np.stack([h for _, h in polys]))              # [L, D]
        self.directions = torch.tensor(DIRECTIONS)                                 # [D, 3]
        d = len(DIRECTIONS)
        self.anti = torch.tensor((np.arange(d) + d // 2) % d)
        self.moving = torch.tensor([n in moving for n in self.links])
        self._poses = poses
        members = [torch.nonzero(self.link_of == i)[:, 0] for i in range(len(self.links))]
        self.pairs = [(self.links.index(a), self.links.index(b), members[self.links.index(a)], members[self.links.index(b)])
                      for a, b in self_pairs]

    def poses(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Link rotations ``[N, L, 3, 3]`` and positions ``[N, L, 3]`` (world)."""
        mats = self._poses(q, tuple(self.links))
        return mats[..., :3, :3], mats[..., :3, 3]

    def world_vertices(self, rot: torch.Tensor, pos: torch.Tensor) -> torch.Tensor:
        """Polytope vertices in the world, ``[N, L, 3, V]`` (coordinates before vertices).
        One matrix product per link: batched 3×3 products are slow on CPU."""
        n = len(rot)
        out = [(self.vertices[l] @ rot[:, l].permute(2, 0, 1).reshape(3, 3 * n)).view(-1, n, 3).permute(1, 2, 0)
               for l in range(len(self.links))]
        return torch.stack(out, dim=1) + pos[..., None]

    def _direction_supports(self, rot, pos):
        """World directions ``u = R g`` as ``[N, L, D, 3]`` and the supports of Q along them."""
        n, l = rot.shape[:2]
        u = (rot.reshape(-1, 3) @ self.directions.T).view(n, l, 3, -1).transpose(2, 3)        # [N, L, D, 3]
        offset = ((rot.transpose(2, 3) @ pos[..., None])[..., 0].reshape(-1, 3) @ self.directions.T).view(n, l, -1)
        return u, self.support[self.moving] + offset                                           # p·(R g) = (Rᵀp)·g

    def boxes_clearance(self, rot, pos, verts, boxes) -> torch.Tensor:
        """``[N]`` separating-axis bound of the moving links against axis-aligned boxes."""
        m = self.moving
        rot, pos, verts = rot[:, m], pos[:, m], verts[:, m]
        bc = torch.tensor(np.array([b[1] for b in boxes]))
        bh = torch.tensor(np.array([b[2] for b in boxes]))
        # box axes = world axes: interval of the link's vertices vs the box's
        lo, hi = verts.min(dim=-1).values, verts.max(dim=-1).values                    # [N, L, 3]
        gap_box = torch.maximum(lo[:, :, None] - (bc + bh), (bc - bh) - hi[:, :, None]).max(dim=-1).values  # [N, L, B]
        # link directions: support of Q along u is precomputed; the box's is c·u + h·|u|
        u, s_link = self._direction_supports(rot, pos)
        flat = u.reshape(-1, 3)
        s_box = (flat @ bc.T + flat.abs() @ bh.T).view(*u.shape[:3], -1)                # [N, L, D, B]
        gap_dir = (-s_link[:, :, self.anti, None] - s_box).max(dim=2).values            # min_Q u·x − max_B u·x
        return torch.maximum(gap_box, gap_dir).flatten(1).min(dim=1).values

    def posed_box_clearance(self, rot, pos, verts, centre, box_rot, half) -> torch.Tensor:
        """``[N]`` bound against one rotated box per configuration (``centre [N, 3]``,
        ``box_rot [N, 3, 3]``, ``half [3]``): a moving obstacle where it is at each configuration."""
        m = self.moving
        rot, pos, verts = rot[:, m], pos[:, m], verts[:, m]
        local = box_rot.transpose(1, 2)[:, None] @ (verts - centre[:, None, :, None])   # [N, L, 3, V]
        lo, hi = local.min(dim=-1).values, local.max(dim=-1).values
        gap_box = torch.maximum(lo - half, -half - hi).max(dim=-1).values               # [N, L]
        u, s_link = self._direction_supports(rot, pos)                                 # u: [N, L, D, 3]
        s_box = (u @ centre[:, None, :, None])[..., 0] + ((u @ box_rot[:, None]).abs() @ half)
        gap_dir = (-s_link[:, :, self.anti] - s_box).max(dim=-1).values
        return torch.maximum(gap_box, gap_dir).min(dim=1).values

    def self_clearance(self, rot, pos, verts) -> torch.Tensor:
        """``[N]`` min over the checked link pairs of max(sphere gap, projection gaps)."""
        centres = (rot[:, self.link_of] @ self.centres[:, :, None])[..., 0] + pos[:, self.link_of]
        world_axes = torch.eye(3, dtype=verts.dtype)
        rows = torch.arange(len(verts))
        gaps = []
        for la, lb, a, b in self.pairs:
            g = torch.cdist(centres[:, a], centres[:, b]) - self.radii[a][:, None] - self.radii[b]
            best = g.flatten(1).argmin(dim=1)
            axis = centres[rows, b[best % len(b)]] - centres[rows, a[best // len(b)]]
            axis = axis / axis.norm(dim=1, keepdim=True).clamp(min=1e-12)
            axes = torch.cat([axis[:, None], world_axes.expand(len(g), 3, 3)], dim=1)   # [N, 4, 3]
            pa, pb = axes @ verts[:, la], axes @ verts[:, lb]                            # [N, 4, V]
            proj = torch.maximum(pb.min(dim=-1).values - pa.max(dim=-1).values, pa.min(dim=-1).values - pb.max(dim=-1).values)
            gaps.append(torch.maximum(g.flatten(1).min(dim=1).values, proj.max(dim=1).values))
        return torch.stack(gaps, dim=1).min(dim=1).values


def chunked(fn, q: torch.Tensor, chunk: int = 512) -> torch.Tensor:
    """Apply a batched clearance in chunks so memory stays bounded for large N."""
    return torch.cat([fn(q[i:i + chunk]) for i in range(0, len(q), chunk)]) if len(q) else q.new_zeros(0)
