"""The ``hard`` query splits: queries on which the obvious straight-line move fails.

On the ordinary test splits a planner that knows nothing about the manifold (the straight
chord, pulled onto the surface) already solves most queries, so success rate cannot tell a
planner that learned the manifold from one that did not. Each scenario's ``hard`` split keeps,
from a stream of candidate pairs drawn like its other splits (but from its own seed, so the
other splits stay byte for byte what they were), the first ones that a rule on the *geometry
alone* calls hard. No planner under test is run or consulted. Each scenario chooses its rule,
its candidate stream and its size (:meth:`Scenario.is_hard_query`,
:meth:`Scenario.hard_candidates`, :attr:`Scenario.hard_count`; the default is the projected
chord rule on independent on-manifold pairs); the rules defined here (documented in
``scenarios/docs/hard-splits.md``) are:

* **projected chord fails** (geometric scenarios, ``cup-v1``): the straight C-space chord,
  sampled at the scenario's resolution and each sample projected onto the manifold with the
  scenario's own ``project``, is not a valid path (a projection fails, the projected polyline
  collides, or it leaves the manifold between samples — the projection jumps). On the obstacle-free ``geometric-v1`` a chord can also be *long*: its projection is at
  least ``LONG_CHORD`` times the chord's length (the chord passes close to the z-axis, where the
  closest point swings around).
* **band in the way** (``sphere-v1``): the shortest great-circle arc between the endpoints
  crosses the band obstacle, so the shortest path must detour through the gap.
* **chord far off the manifold** (``door-v1``): the door's manifold is one curve, nearly straight
  in joint space (arc / chord ≤ 1.13 over every pair of door angles) and the projected chord is
  valid for every pair, so no query on it is hard in the sense above; its hard split keeps the
  swings whose *unprojected* chord leaves the manifold by at least ``DOOR_DEVIATION``
  tolerances, in both directions (opening and closing; the other splits only open the door).
* **geodesic detour** (``bunny-v1``): the exact polyhedral geodesic distance (Mitchell–Mount–
  Papadimitriou as implemented by Kirsanov, through ``pygeodesic``) is at least
  ``BUNNY_RATIO`` times the Euclidean distance: the surface forces a detour (around an ear,
  over the back) that a chord cannot see.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
from tqdm import tqdm

from cmpbench.queries import query_record
from cmpbench.scenario import Scenario
from cmpbench.types import CmpbenchError, Query
from cmpbench.validator import check_query, path_length

#: Seed offset of every hard split: its own random stream, independent of the other splits'.
HARD_SEED_OFFSET = 7_000_000
BUNNY_RATIO = 1.3
LONG_CHORD = 1.5
DOOR_DEVIATION = 8.0
DOOR_MIN_SWING = 0.9      # rad
#: Candidates tried per hard query kept before giving up (the rule is then too strict).
MAX_TRIES_PER_QUERY = 200


def hard_seed(query_seed: int) -> int:
    return query_seed + HARD_SEED_OFFSET


def select_hard(scenario: Scenario, candidates: Iterator[tuple[np.ndarray, np.ndarray, dict]],
                is_hard: Callable[[np.ndarray, np.ndarray], bool], n: int, prefix: str = "hard") -> list[dict]:
    """The first ``n`` candidates ``(start, goal, meta)`` that are valid queries and that
    ``is_hard`` accepts, as query records ``hard-0 …``. Rounded to the file's digits *before*
    the rule is applied, so the rule holds for the stored query exactly."""
    records: list[dict] = []
    tried = 0
    with tqdm(total=n, desc=f"{scenario.id} hard split", leave=False, disable=None) as bar:
        for start, goal, meta in candidates:
            tried += 1
            if tried > MAX_TRIES_PER_QUERY * n:
                raise CmpbenchError(f"{scenario.id}: only {len(records)} of {n} hard queries in {tried - 1} "
                                    "candidates; loosen its is_hard_query rule or lower its hard_count")
            rec = query_record(f"{prefix}-{len(records)}", start, goal, **meta)
            s, g = np.array(rec["start"]), np.array(rec["goal"])
            if check_query(scenario, Query(rec["id"], s, g)) is None and is_hard(s, g):
                records.append(rec)
                bar.update()
                if len(records) == n:
                    return records
    raise CmpbenchError(f"{scenario.id}: the candidate stream ended after {len(records)} of {n} hard queries")


# ------------------------------------------------------------------ projected chord
def projected_chord(scenario: Scenario, start: np.ndarray, goal: np.ndarray) -> np.ndarray | None:
    """The chord ``start → goal`` sampled at the scenario's resolution, every sample projected
    with ``scenario.project`` (endpoints kept exactly); None where a projection fails."""
    k = max(2, int(np.ceil(np.linalg.norm(goal - start) / scenario.resolution)) + 1)
    line = start + np.linspace(0.0, 1.0, k)[:, None] * (goal - start)
    out = np.empty_like(line)
    for i, q in enumerate(line[1:-1], start=1):
        out[i], ok = scenario.project(q)
        if not ok:
            return None
    out[0], out[-1] = start, goal
    return out


def sampled_path_valid(scenario: Scenario, path: np.ndarray) -> bool:
    """Every segment of ``path`` sampled at the scenario's resolution is in bounds, collision-free
    and within ``tolerance`` of the manifold: the rule's own fixed check, so that the split
    does not change when the validator's segment check is refined."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    steps = np.maximum(1, np.ceil(seg / scenario.resolution).astype(int))
    dense = np.concatenate([path[:1]] + [a + (np.arange(1, k + 1)[:, None] / k) * (b - a)
                                         for a, b, k in zip(path[:-1], path[1:], steps)])
    return bool(scenario.is_valid(dense).all() and scenario.manifold_distance(dense).max() <= scenario.tolerance)


def projected_chord_fails(scenario: Scenario, start: np.ndarray, goal: np.ndarray) -> bool:
    """Whether the projected chord is not a valid path: a projection fails, or the projected
    polyline, sampled at the resolution, collides, leaves the bounds or leaves the manifold."""
    path = projected_chord(scenario, start, goal)
    return path is None or not sampled_path_valid(scenario, path)


def projected_chord_fails_or_long(scenario: Scenario, start: np.ndarray, goal: np.ndarray) -> bool:
    """:func:`projected_chord_fails`, or its projection is ``LONG_CHORD`` × the chord or longer."""
    path = projected_chord(scenario, start, goal)
    if path is None or not sampled_path_valid(scenario, path):
        return True
    return path_length(path) >= LONG_CHORD * float(np.linalg.norm(goal - start))


# ------------------------------------------------------------------------ sphere
def great_circle_arc(a: np.ndarray, b: np.ndarray, step: float) -> np.ndarray:
    """Points of the shorter great-circle arc from unit vector ``a`` to ``b``, ≤ ``step`` apart."""
    angle = float(np.arccos(np.clip(a @ b, -1.0, 1.0)))
    t = np.linspace(0.0, 1.0, max(2, int(np.ceil(angle / step)) + 1))
    if angle < 1e-12:
        return np.repeat(a[None], len(t), axis=0)
    return (np.sin((1 - t) * angle)[:, None] * a + np.sin(t * angle)[:, None] * b) / np.sin(angle)


def band_blocks_great_circle(scenario: Scenario, start: np.ndarray, goal: np.ndarray) -> bool:
    """Whether the shorter great-circle arc collides (near-antipodal pairs, whose shortest arc
    is not unique, are not called hard)."""
    a, b = start / np.linalg.norm(start), goal / np.linalg.norm(goal)
    if a @ b < -1 + 1e-6:
        return False
    return not scenario.is_valid(great_circle_arc(a, b, scenario.resolution)).all()


# ------------------------------------------------------------------------- bunny
def bunny_detour(geodesic, start: np.ndarray, goal: np.ndarray) -> bool:
    """Whether the exact geodesic (``geodesic``: a :class:`cmpbench.references.MeshGeodesic`)
    is at least ``BUNNY_RATIO`` × the Euclidean distance."""
    return geodesic.at_least(start, goal, BUNNY_RATIO * float(np.linalg.norm(goal - start)))


# ------------------------------------------------------------------------ door
def chord_deviation(scenario: Scenario, start: np.ndarray, goal: np.ndarray) -> float:
    """Largest ``d_M`` along the straight chord (sampled at the scenario's resolution)."""
    k = max(2, int(np.ceil(np.linalg.norm(goal - start) / scenario.resolution)) + 1)
    return float(scenario.manifold_distance(start + np.linspace(0.0, 1.0, k)[:, None] * (goal - start)).max())


def door_far_chord(scenario: Scenario, start: np.ndarray, goal: np.ndarray) -> bool:
    return chord_deviation(scenario, start, goal) >= DOOR_DEVIATION * scenario.tolerance


# ------------------------------------------------------------------ candidates
def random_candidates(scenario: Scenario, rng: np.random.Generator, min_separation: float) -> Iterator:
    """Independent on-manifold pairs at least ``min_separation`` apart, as the train splits draw."""
    while True:
        a, b = scenario.sample_on_manifold(2, rng)
        if np.linalg.norm(a - b) >= min_separation:
            yield a, b, {}


def door_candidates(scenario, rng: np.random.Generator) -> Iterator:
    """Pairs of door angles uniform over ``[0, θ_max]`` in either order, at least
    ``DOOR_MIN_SWING`` apart, on the kept branch."""
    from cmpbench.scenarios.arm.scenario import portable

    while True:
        a, b = rng.uniform(0.0, scenario.door.theta_max, 2)
        if abs(b - a) < DOOR_MIN_SWING:
            continue        # cheap pre-filter: shorter swings never reach DOOR_DEVIATION (and IK is slow)
        yield (portable(scenario.at_angle(a)), portable(scenario.at_angle(b)),
               {"start_theta": round(float(a), 6), "goal_theta": round(float(b), 6)})


def hard_queries(scenario: Scenario, query_seed: int) -> list[dict]:
    """The ``hard`` split of ``scenario``: the first ``scenario.hard_count`` candidates of
    ``scenario.hard_candidates`` (drawn from ``hard_seed(query_seed)``) that are valid queries and
    that ``scenario.is_hard_query`` accepts."""
    rng = np.random.default_rng(hard_seed(query_seed))
    return select_hard(scenario, scenario.hard_candidates(rng), scenario.is_hard_query, scenario.hard_count)
