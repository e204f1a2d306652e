"""Frozen query files: building them deterministically and writing them canonically.

A query file is JSON ``{"scenario", "seed", "generator", "splits": {split: [{"id", "start",
"goal", "meta"?}]}}``. Its sha256 is pinned in the scenario class (``query_sha256``), so a
changed file is an error at load, and regenerating from the seed must reproduce it byte for byte.
The built-in scenarios' ``"generator"`` keeps the module name they had when their files were
frozen (``scenarios.sphere:…``, before the packages were installed as ``cmpbench.scenarios``):
it is part of the pinned bytes, so the scenarios emit that recorded name, not their current one.
"""
from __future__ import annotations

import numpy as np

from cmpbench.scenario import Scenario, dump_queries, file_sha256


def query_record(id: str, start, goal, **meta) -> dict:
    # Rounded so the file is portable text; 12 digits keep d_M well below 1e-9.
    rec = {"id": id, "start": [round(float(x), 12) for x in start], "goal": [round(float(x), 12) for x in goal]}
    if meta:
        rec["meta"] = meta
    return rec


def random_pairs(scenario: Scenario, rng: np.random.Generator, n: int, prefix: str,
                 min_separation: float = 0.0) -> list[dict]:
    """``n`` start/goal pairs of independent on-manifold samples at least ``min_separation``
    apart (C-space norm)."""
    records: list[dict] = []
    while len(records) < n:
        a, b = scenario.sample_on_manifold(2, rng)
        if np.linalg.norm(a - b) >= min_separation:
            records.append(query_record(f"{prefix}-{len(records)}", a, b))
    return records


def write_query_file(scenario: Scenario) -> str:
    """Regenerate and write ``scenario``'s query file; returns its new sha256 (to pin)."""
    path = scenario.query_file
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(dump_queries(scenario.generate_queries()))
    return file_sha256(path)


def regenerated_bytes(scenario: Scenario) -> bytes:
    return dump_queries(scenario.generate_queries())
