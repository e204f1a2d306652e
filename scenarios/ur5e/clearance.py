"""A batched torch clearance of the arm that is conservative with respect to pybullet.

Each geometry link is covered by spheres: pybullet collides a link mesh as its convex hull,
so the spheres cover that hull's surface. Centres come from k-means on points inside the hull
and every sphere's radius is the farthest dense surface sample assigned to it plus the sample
set's covering radius (measured against a ten times denser set, with a safety factor), so
every point of the hull surface lies in some sphere. A box or another link that touches the
hull therefore touches a sphere, and

    d_c(q) = min( min_{sphere s, box b} sdf_b(c_s) − r_s ,  min_{self pairs} |c_s − c_t| − r_s − r_t )

is ≤ 0 whenever pybullet reports a contact (conservative), and a lower bound on the true
clearance otherwise. (A box entirely inside a link without touching its surface cannot occur
with the cabinet's boards.) Primitive tool parts (gripper box, cup cylinder) are covered the
same way from their exact surfaces.
"""
from __future__ import annotations

import numpy as np
import torch
import trimesh
from scipy.cluster.vq import kmeans2
from scipy.spatial import Delaunay, cKDTree

from scenarios.ur5e import robot as rb

SPHERES_PER_LINK = {"base_link_inertia": 8, "shoulder_link": 12, "upper_arm_link": 32, "forearm_link": 32,
                    "wrist_1_link": 12, "wrist_2_link": 12, "wrist_3_link": 10}
PART_SPHERES = {"box": 16, "cylinder": 8}
_SEED = 7


def _link_hulls(tool: rb.Tool) -> dict[str, trimesh.Trimesh]:
    """Collision geometry of each link, in its URDF link frame (hulls for meshes)."""
    import xml.etree.ElementTree as ET

    robot = ET.fromstring(rb.urdf_text(tool))
    out = {}
    for link in robot.findall("link"):
        col = link.find("collision")
        if col is None:
            continue
        geom, origin = col.find("geometry"), rb._origin(col)
        if geom.find("mesh") is not None:
            shape = trimesh.load(geom.find("mesh").get("filename"), force="mesh").convex_hull
        elif geom.find("box") is not None:
            shape = trimesh.creation.box(extents=[float(v) for v in geom.find("box").get("size").split()])
        else:
            cyl = geom.find("cylinder")
            shape = trimesh.creation.cylinder(radius=float(cyl.get("radius")), height=float(cyl.get("length")),
                                              sections=64)
        shape.apply_transform(origin)
        out[link.get("name")] = shape
    return out


def cover_spheres(shape: trimesh.Trimesh, k: int, seed: int = _SEED) -> np.ndarray:
    """``[k, 4]`` spheres (centre, radius) whose union contains the surface of ``shape``."""
    rng = np.random.default_rng(seed)
    lo, hi = shape.bounds
    box = rng.uniform(lo, hi, size=(10000, 3))
    inner = box[Delaunay(shape.convex_hull.vertices).find_simplex(box) >= 0]
    centres, _ = kmeans2(np.asarray(inner, float), k, seed=rng, minit="++")
    surface = np.concatenate([trimesh.sample.sample_surface(shape, 4000, seed=seed)[0], shape.vertices])
    test = trimesh.sample.sample_surface(shape, 30000, seed=seed + 1)[0]
    cover = cKDTree(surface).query(test)[0].max() * 1.2 + 1e-4
    dist, idx = cKDTree(centres).query(surface)
    radius = np.array([dist[idx == j].max() if np.any(idx == j) else 0.0 for j in range(k)])
    keep = radius > 0
    return np.concatenate([centres[keep], (radius[keep] + cover)[:, None]], axis=1)


class SphereModel:
    """Spheres of every geometry link, posed in batch with pytorch-kinematics."""

    def __init__(self, tool: rb.Tool, self_pairs: list[tuple[str, str]]) -> None:
        hulls = _link_hulls(tool)
        counts = dict(SPHERES_PER_LINK, **{part.name: PART_SPHERES[part.kind] for part in tool.parts})
        self.links = [name for name in hulls if name in counts]
        spheres = [cover_spheres(hulls[name], counts[name]) for name in self.links]
        self.link_of = torch.tensor(np.concatenate([[i] * len(s) for i, s in enumerate(spheres)]))
        sph = torch.tensor(np.concatenate(spheres))
        self.centres, self.radii = sph[:, :3], sph[:, 3]
        # the base never moves and stands clear of everything, so only moving links meet obstacles
        self.moving = self.link_of != self.links.index("base_link_inertia")
        self.chain = rb.full_chain(tool)
        members = [torch.nonzero(self.link_of == i)[:, 0] for i in range(len(self.links))]
        self.pairs = [(members[self.links.index(a)], members[self.links.index(b)]) for a, b in self_pairs]

    def world_spheres(self, q: torch.Tensor) -> torch.Tensor:
        """Sphere centres ``[N, S, 3]`` in the world frame."""
        frames = self.chain.forward_kinematics(q.to(torch.float64))
        mats = torch.stack([frames[name].get_matrix() for name in self.links], dim=1)   # [N, L, 4, 4]
        m = mats[:, self.link_of]                                                       # [N, S, 4, 4]
        return (m[..., :3, :3] @ self.centres[None, :, :, None])[..., 0] + m[..., :3, 3]

    def self_clearance(self, centres: torch.Tensor) -> torch.Tensor:
        """``[N]`` min over the checked link pairs of sphere-sphere gaps."""
        gaps = [(torch.cdist(centres[:, a], centres[:, b]) - self.radii[a][:, None] - self.radii[b]).flatten(1).min(dim=1).values
                for a, b in self.pairs]
        return torch.stack(gaps, dim=1).min(dim=1).values


def box_sdf(points: torch.Tensor, centre: torch.Tensor, half: torch.Tensor) -> torch.Tensor:
    """Exact signed distance of points ``[..., 3]`` to axis-aligned boxes (broadcast)."""
    d = (points - centre).abs() - half
    outside = d.clamp(min=0).norm(dim=-1)
    inside = d.max(dim=-1).values.clamp(max=0)
    return outside + inside


def boxes_clearance(centres: torch.Tensor, radii: torch.Tensor, boxes: list[tuple[str, np.ndarray, np.ndarray]]) -> torch.Tensor:
    """``[N]`` min over spheres and axis-aligned boxes of ``sdf − r``."""
    bc = torch.tensor(np.array([b[1] for b in boxes]), dtype=centres.dtype)
    bh = torch.tensor(np.array([b[2] for b in boxes]), dtype=centres.dtype)
    sdf = box_sdf(centres[:, :, None, :], bc, bh) - radii[:, None]   # [N, S, B]
    return sdf.flatten(1).min(dim=1).values


def posed_box_clearance(centres: torch.Tensor, radii: torch.Tensor, centre: torch.Tensor, rot: torch.Tensor,
                        half: torch.Tensor) -> torch.Tensor:
    """``[N]`` min over spheres of ``sdf − r`` for one rotated box per configuration
    (``centre [N, 3]``, ``rot [N, 3, 3]``), e.g. the door panel at θ(q)."""
    local = ((centres - centre[:, None]) @ rot)   # rows: rotᵀ (c − centre)
    return (box_sdf(local, torch.zeros(3, dtype=centres.dtype), half) - radii).min(dim=1).values


def chunked(fn, q: torch.Tensor, chunk: int = 4096) -> torch.Tensor:
    """Apply a batched clearance in chunks so memory stays bounded for large N."""
    return torch.cat([fn(q[i:i + chunk]) for i in range(0, len(q), chunk)]) if len(q) else q.new_zeros(0)
