"""Throughput of the UR5e scenarios' collision machinery, one thread.

Measures, for cup-v1 and door-v1: the batched torch clearance (configurations/s), the
validity checks (µs per configuration, the validator's and OMPL's per-state call), the compiled
constraint and Jacobian (µs per single-state call, as OMPL calls them), and how loose the
conservative clearance is: pybullet's exact minimum distance minus the torch clearance on
collision-free configurations.

    .venv/bin/python benchmarks/ur5e_clearance.py [--n 2000]
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import pybullet as p
import torch

from cmpbench.scenarios.ur5e import CupScenario, DoorScenario


def bullet_distance(sc, q: np.ndarray) -> float:
    """pybullet's minimum distance of the arm to obstacles and over the checked self pairs."""
    sc.place_obstacles(q)
    sc.scene.set_joints(q)
    cid, robot = sc.scene.client, sc.scene.robot
    d = [pt[8] for body in sc.scene.obstacles for pt in p.getClosestPoints(robot, body, 0.5, physicsClientId=cid)
         if pt[3] != -1 and pt[3] != 0]     # the fixed base never moves (see clearance.py)
    for a, b in sc.scene.self_pairs:
        d += [pt[8] for pt in p.getClosestPoints(robot, robot, 0.5, sc.scene.link_index[a], sc.scene.link_index[b],
                                                 physicsClientId=cid)]
    return min(d + [0.5])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=2000, help="configurations per measurement")
    args = parser.parse_args()
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    for cls in (CupScenario, DoorScenario):
        sc = cls()
        t0 = time.perf_counter()
        sc.geometry
        build = time.perf_counter() - t0
        q = rng.uniform(sc.bounds[:, 0], sc.bounds[:, 1], (args.n, sc.dim))
        qt = torch.tensor(q)
        sc.clearance(qt[:64])
        t0 = time.perf_counter()
        c = sc.clearance(qt).numpy()
        t_clear = time.perf_counter() - t0
        t0 = time.perf_counter()
        free = sc.is_valid(q)
        t_valid = time.perf_counter() - t0
        on = sc.sample_on_manifold(200, rng)
        t0 = time.perf_counter()
        for x in on:
            sc.constraint(x)
        t_f = time.perf_counter() - t0
        t0 = time.perf_counter()
        for x in on:
            sc.constraint_jacobian(x)
        t_j = time.perf_counter() - t0
        t0 = time.perf_counter()
        for x in on[:50]:
            sc.project(x + rng.normal(scale=0.05, size=sc.dim))
        t_p = time.perf_counter() - t0
        near = np.concatenate([on, q[free][:300]])
        slack = np.array([bullet_distance(sc, x) for x in near]) - sc.clearance(torch.tensor(near)).numpy()
        print(f"{sc.id}: clearance geometry built in {build:.2f} s")
        print(f"  torch clearance   {args.n / t_clear:9.0f} configurations/s  ({t_clear / args.n * 1e6:.0f} µs each, "
              f"batch {args.n}, 1 thread); reports {np.mean(c > 0):.1%} free")
        print(f"  is_valid          {t_valid / args.n * 1e6:9.1f} µs per configuration; {np.mean(free):.1%} valid "
              f"(uniform in the joint limits)")
        print(f"  constraint {t_f / len(on) * 1e6:.1f} µs, jacobian {t_j / len(on) * 1e6:.1f} µs, "
              f"project {t_p / 50 * 1e3:.2f} ms per call")
        print(f"  slack (pybullet distance − torch clearance) on {len(near)} valid configurations: "
              f"median {np.median(slack) * 1e3:.1f} mm, 90% {np.quantile(slack, 0.9) * 1e3:.1f} mm, "
              f"min {slack.min() * 1e3:.1f} mm")


if __name__ == "__main__":
    main()
