"""The arm scenarios' compiled sphere model against the pybullet-only code it replaced, in one
process: each measurement runs the current code and then the former one (pybullet for every
state, and the certifier proving every piece on pybullet's bounds), and prints the ratio.

Measures on cup-v1 and door-v1: agreement of ``is_valid`` with pybullet's verdict on random
configurations, the sphere bound's slack below pybullet's distance, ``is_valid`` per state
(batched and one at a time), the judge per path (reference paths of test queries), cbirrt's
first solution (``shortcut_iterations=0``), OMPL atlas RRT-Connect (cup) and C-NTFields data
generation (small configuration).

    .venv/bin/python benchmarks/arm_collision.py [--states 100000] [--queries 10] [--skip-planners]
"""
from __future__ import annotations

import argparse
import contextlib
import statistics
import time
import types

import numpy as np
import torch
from tqdm import tqdm

from cmpbench import Budget, make_planner, make_scenario, validate
from cmpbench.scenario import Scenario, as_batch


def former_certifier_class():
    """The certifier as before the sphere model: every piece proven on pybullet's bounds."""
    from cmpbench.scenarios.arm.motion import MotionCertifier

    class PybulletOnly(MotionCertifier):
        def proven(self, qa, qb, va, vb):
            va, vb = va.copy(), vb.copy()
            self._exact_bounds(qa, va)
            self._exact_bounds(qb, vb)
            return self._proven(qa, qb, va, vb, False)

    return PybulletOnly


@contextlib.contextmanager
def former(sc, certifier_class):
    """Run ``sc`` as before the sphere model: pybullet for every validity check, distance and
    segment."""
    cert = certifier_class(sc)
    saved = getattr(sc, "_motion", None)
    sc.collision_free = sc.collision_free_exact
    sc.is_valid = types.MethodType(Scenario.is_valid, sc)          # bounds in numpy, then pybullet
    sc.obstacle_distance = lambda q, cap: cert.signed_distances(as_batch(q, sc.dim), cap)
    sc._motion = cert
    try:
        yield
    finally:
        for name in ("collision_free", "is_valid", "obstacle_distance"):
            del sc.__dict__[name]
        sc._motion = saved


def per_state(fn, q, repeat=1):
    t = time.perf_counter()
    for _ in range(repeat):
        fn(q)
    return (time.perf_counter() - t) / (repeat * len(q))


def verdicts(sc, n, rng):
    q = rng.uniform(sc.bounds[:, 0], sc.bounds[:, 1], (n, 6))
    fast = np.concatenate([sc.is_valid(q[i:i + 5000]) for i in tqdm(range(0, n, 5000), desc="fast", leave=False)])
    exact = np.concatenate([sc.collision_free_exact(q[i:i + 5000])
                            for i in tqdm(range(0, n, 5000), desc="pybullet", leave=False)])
    codes = sc.spheres.classify(q)
    print(f"  is_valid == pybullet on {n} random states: {int((fast == exact).sum())}/{n} "
          f"(band share {np.mean(codes == 2):.2%}, free {exact.mean():.1%})")
    m = min(n, 20000)
    d_exact = sc.motion_certifier.signed_distances(q[:m], 0.05)
    d_sph = np.minimum(sc.spheres.distances(q[:m], 0.05).min(axis=1), 0.05)
    free = d_exact > 0
    below = free & (d_exact < 0.05 - 2e-5)      # pybullet answers cap − 10 µm where boxes are near
    slack = (d_exact - d_sph)[below]
    print(f"  sphere distance above pybullet's on {int((d_sph[below] > d_exact[below] + 1e-12).sum())} of {int(below.sum())} "
          f"free states below the cap (0.05 m; first {m}); slack median {np.median(slack) * 1000:.3f} mm, "
          f"pybullet above it by at most {slack.max() * 1000:.3f} mm; "
          f"sphere ≤ 0 on all colliding: {bool((d_sph[~free] <= 1e-12).all())}")


def timing_is_valid(sc, cls, rng):
    q = rng.uniform(sc.bounds[:, 0], sc.bounds[:, 1], (2000, 6))
    new_b = per_state(sc.is_valid, q, 5)
    new_1 = per_state(lambda x: [sc.is_valid(s[None]) for s in x], q)
    with former(sc, cls):
        old_b = per_state(sc.is_valid, q)
        old_1 = per_state(lambda x: [sc.is_valid(s[None]) for s in x], q[:500])
    print(f"  is_valid batched: {old_b * 1e6:.1f} → {new_b * 1e6:.2f} µs/state ({old_b / new_b:.0f}×); "
          f"one at a time: {old_1 * 1e6:.1f} → {new_1 * 1e6:.2f} µs ({old_1 / new_1:.0f}×)")


def timing_judge(sc, cls, n):
    cases = [(q, sc.reference_path(q)) for q in sc.queries("test")[:n]]
    cases = [(q, p) for q, p in cases if p is not None]

    def judge():
        out, times = [], []
        for q, p in cases:
            sc.motion_certifier.forget()
            t = time.perf_counter()
            out.append(validate(sc, q, p).status)
            times.append(time.perf_counter() - t)
        return out, statistics.median(times)

    new_v, new_t = judge()
    with former(sc, cls):
        old_v, old_t = judge()
    print(f"  judge per path ({len(cases)} reference paths): {old_t * 1e3:.1f} → {new_t * 1e3:.2f} ms "
          f"({old_t / new_t:.0f}×); same verdicts: {new_v == old_v}")


def timing_planner(sc, cls, planner_id, params, n, budget, label):
    def run():
        planner = make_planner(planner_id, **params)
        planner.setup(sc, seed=0)
        times, ok = [], 0
        for i, q in enumerate(sc.queries("test")[:n]):
            sc.motion_certifier.forget()
            t = time.perf_counter()
            res = planner.solve(q.with_seed(i), Budget(time_s=budget))
            elapsed = time.perf_counter() - t
            times.append(res.extras.get("first_solution_s", elapsed) if res.waypoints is not None else elapsed)
            ok += validate(sc, q.with_seed(i), res.waypoints, res.claimed_solved).status == "success"
        return statistics.median(times), ok

    new_t, new_ok = run()
    with former(sc, cls):
        old_t, old_ok = run()
    print(f"  {label}: median {old_t * 1e3:.0f} → {new_t * 1e3:.1f} ms ({old_t / new_t:.1f}×); "
          f"valid {old_ok} → {new_ok} of {n}")


def timing_cntfields(sc, cls):
    from cmpbench.planners.cntfields.config import CNTFieldsConfig
    from cmpbench.planners.cntfields.data import generate

    config = CNTFieldsConfig(n_samples=300, n_pairs=2000, obstacle_fraction=0.3)

    def run():
        t = time.perf_counter()
        generate(sc, config, np.random.default_rng(0))
        return time.perf_counter() - t

    new_t = run()
    with former(sc, cls):
        old_t = run()
    print(f"  C-NTFields data generation (300 samples, 2000 pairs): {old_t:.1f} → {new_t:.2f} s ({old_t / new_t:.1f}×)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=100_000)
    parser.add_argument("--queries", type=int, default=10)
    parser.add_argument("--skip-planners", action="store_true")
    parser.add_argument("--scenario", nargs="*", default=["cup-v1", "door-v1"])
    args = parser.parse_args()
    torch.set_num_threads(1)
    cls = former_certifier_class()
    for sid in args.scenario:
        sc = make_scenario(sid)
        print(sid)
        rng = np.random.default_rng(0)
        if args.states:
            verdicts(sc, args.states, rng)
        timing_is_valid(sc, cls, rng)
        timing_judge(sc, cls, min(args.queries, 5))
        if not args.skip_planners:
            timing_planner(sc, cls, "cbirrt", {"shortcut_iterations": 0}, args.queries, 10.0,
                           "cbirrt[shortcut_iterations=0] first solution")
            if sid == "cup-v1":
                timing_planner(sc, cls, "ompl-rrtconnect", {"space": "atlas"}, args.queries, 10.0,
                               "OMPL atlas RRT-Connect solve")
            timing_cntfields(sc, cls)


if __name__ == "__main__":
    main()
