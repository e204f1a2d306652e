"""The arm scenarios' compiled sphere model against pybullet, the exact checker it stands in
for, in one process: each measurement runs the current code and then pybullet alone for every
state, and prints the ratio.

Measures on cup-v1 and door-v1 (``--scenario`` for the others): agreement of ``is_valid`` with
pybullet's verdict on random configurations, the sphere bound's slack below pybullet's distance,
``is_valid`` per state (batched, and one at a time: the ratio the 50× goal is about) and C-NTFields
data generation (small configuration). The judge and the planners against an earlier checkout of
this code are ``benchmarks/arm_profile.py --baseline``'s.

    .venv/bin/python benchmarks/arm_collision.py [--states 100000] [--skip-cntfields]
"""
from __future__ import annotations

import argparse
import contextlib
import time
import types

import numpy as np
import torch
from tqdm import tqdm

from cmpbench import make_scenario
from cmpbench.scenario import Scenario, as_batch
from cmpbench.scenarios.arm import collision, motion


@contextlib.contextmanager
def former(sc):
    """Run ``sc`` as before the sphere model: pybullet for every validity check and distance."""
    sc.collision_free = sc.collision_free_exact
    sc.is_valid = types.MethodType(Scenario.is_valid, sc)          # bounds in numpy, then pybullet
    sc.obstacle_distance = lambda q, cap: sc.motion_certifier.signed_distances(as_batch(q, sc.dim), cap)
    try:
        yield
    finally:
        for name in ("collision_free", "is_valid", "obstacle_distance"):
            del sc.__dict__[name]


def per_state(fn, q, repeat=1):
    t = time.perf_counter()
    for _ in range(repeat):
        fn(q)
    return (time.perf_counter() - t) / (repeat * len(q))


def verdicts(sc, n, rng):
    q = rng.uniform(sc.bounds[:, 0], sc.bounds[:, 1], (n, sc.dim))
    fast = np.concatenate([sc.is_valid(q[i:i + 5000]) for i in tqdm(range(0, n, 5000), desc="fast", leave=False)])
    exact = np.concatenate([sc.collision_free_exact(q[i:i + 5000])
                            for i in tqdm(range(0, n, 5000), desc="pybullet", leave=False)])
    codes = sc.spheres.classify(q)
    print(f"  is_valid == pybullet on {n} random states: {int((fast == exact).sum())}/{n} "
          f"(band share {np.mean(codes == 2):.2%}, free {exact.mean():.1%})")
    m = min(n, 20000)
    d_exact = sc.motion_certifier.signed_distances(q[:m], 0.05)
    values, estimates = collision.distances_batch(q[:m], 0.05, 0.05, *sc.spheres.buffers)
    nearest = np.argmin(values[:, :2], axis=1)
    rows = np.arange(m)
    d_sph = np.minimum(values[rows, nearest], 0.05)
    mesh, boxes, below_ = (estimates[rows, k, nearest] for k in range(3))
    free = d_exact > 0
    near = free & (d_exact < 0.05 - 2e-5)       # pybullet answers cap − 10 µm where boxes are near
    slack = d_exact - d_sph
    print(f"  sphere distance above pybullet's on {int((d_sph[near] > d_exact[near] + 1e-12).sum())} of {int(near.sum())} "
          f"free states below the cap (0.05 m; first {m}); slack median {np.median(slack[near]) * 1000:.3f} mm, "
          f"max {slack[near].max(initial=0) * 1000:.3f} mm; sphere ≤ 0 on all colliding: {bool((d_sph[~free] <= 1e-12).all())}")
    for name, guess, above in (("other pairs", mesh, motion.ROUNDING_ABOVE), ("box against box", boxes, motion.BOXES_ABOVE)):
        over = d_exact - guess
        use = near & np.isfinite(guess) & (guess <= mesh) & (guess <= boxes)      # the estimate that is the nearest
        allowed = above + motion.ROUNDING_RELATIVE * np.maximum(guess, 0)
        print(f"    pybullet above the model's estimate of it, nearest pair {name} ({int(use.sum())} states): at most "
              f"{over[use].max(initial=0) * 1000:.4f} mm, beyond the certifier's allowance on {int((over > allowed)[use].sum())}")
    print(f"    the model's lower bound on pybullet's distance above it on {int((below_ > d_exact + 1e-12)[near].sum())} states")


def timing_is_valid(sc, rng, rounds: int = 3):
    """Per state, the best of ``rounds`` alternations (a shared machine's load varies)."""
    q = rng.uniform(sc.bounds[:, 0], sc.bounds[:, 1], (2000, sc.dim))
    times = {"new_b": [], "new_1": [], "old_b": [], "old_1": []}
    for _ in range(rounds):
        times["new_b"].append(per_state(sc.is_valid, q, 5))
        times["new_1"].append(per_state(lambda x: [sc.is_valid(s[None]) for s in x], q))
        with former(sc):
            times["old_b"].append(per_state(sc.is_valid, q[:500]))
            times["old_1"].append(per_state(lambda x: [sc.is_valid(s[None]) for s in x], q[:500]))
    new_b, new_1, old_b, old_1 = (min(times[k]) for k in ("new_b", "new_1", "old_b", "old_1"))
    print(f"  is_valid batched: pybullet {old_b * 1e6:.1f} → {new_b * 1e6:.2f} µs/state ({old_b / new_b:.0f}×); "
          f"one at a time: {old_1 * 1e6:.1f} → {new_1 * 1e6:.2f} µs ({old_1 / new_1:.0f}×)")


def timing_cntfields(sc):
    from cmpbench.planners.cntfields.config import CNTFieldsConfig
    from cmpbench.planners.cntfields.data import generate

    config = CNTFieldsConfig(n_samples=300, n_pairs=2000, obstacle_fraction=0.3)

    def run():
        t = time.perf_counter()
        generate(sc, config, np.random.default_rng(0))
        return time.perf_counter() - t

    new_t = run()
    with former(sc):
        old_t = run()
    print(f"  C-NTFields data generation (300 samples, 2000 pairs): {old_t:.1f} → {new_t:.2f} s ({old_t / new_t:.1f}×)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=100_000)
    parser.add_argument("--skip-cntfields", action="store_true")
    parser.add_argument("--scenario", nargs="*", default=["cup-v1", "door-v1"])
    args = parser.parse_args()
    torch.set_num_threads(1)
    for sid in args.scenario:
        sc = make_scenario(sid)
        print(sid)
        rng = np.random.default_rng(0)
        if args.states:
            verdicts(sc, args.states, rng)
        timing_is_valid(sc, rng)
        if not args.skip_cntfields:
            timing_cntfields(sc)


if __name__ == "__main__":
    main()
