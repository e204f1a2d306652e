"""``cmpbench validate``: re-judge stored paths with today's validator, without planning.

A result directory is only as trustworthy as its scoring; this recomputes status and metrics
from the stored paths and lists every row whose stored verdict differs (for example after a
scenario's tolerance changed or a query file was edited). Paths are read from ``paths.jsonl``
(what a run writes) or, for a published directory, from its committed archive ``paths/``: one
``<scenario>.npz`` per scenario, lossless (the float64 bytes of every waypoint, split into byte
planes so that the sign/exponent bytes compress, then deflated), small enough for git.

    python -m cmpbench.rescore archive RUN_DIR OUT_DIR    # write OUT_DIR/<scenario>.npz
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from cmpbench.registry import make_scenario
from cmpbench.results import KEY_COLUMNS, read_paths, read_runs, row_key
from cmpbench.types import CmpbenchError
from cmpbench.validator import validate

_PLANNED = {"success", "invalid_path"}
ARCHIVE = "paths"


def write_paths_archive(run_dir: str | Path, out_dir: str | Path) -> list[Path]:
    """Write the paths of ``run_dir/paths.jsonl`` as one ``<scenario>.npz`` per scenario."""
    paths = read_paths(run_dir)
    if not paths:
        raise CmpbenchError(f"{run_dir} has no stored paths (paths.jsonl); run the suite there first")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    by_scenario: dict[str, list[tuple[tuple, np.ndarray]]] = {}
    for key, wp in paths.items():
        by_scenario.setdefault(key[KEY_COLUMNS.index("scenario")], []).append((key, wp))
    written = []
    for sid, items in sorted(by_scenario.items()):
        items.sort(key=lambda kv: kv[0])
        flat = np.concatenate([np.ascontiguousarray(wp, dtype="<f8").ravel() for _, wp in items])
        planes = flat.view(np.uint8).reshape(-1, 8).T.copy()            # [8, n]: byte k of every value
        file = out_dir / f"{sid}.npz"
        np.savez_compressed(file, keys=np.array([json.dumps(list(k)) for k, _ in items]),
                            shapes=np.array([wp.shape for _, wp in items], dtype=np.int64), planes=planes)
        written.append(file)
    return written


def read_paths_archive(directory: str | Path) -> dict[tuple, np.ndarray]:
    """The paths of a published directory's ``paths/*.npz`` (the inverse of :func:`write_paths_archive`)."""
    out: dict[tuple, np.ndarray] = {}
    for file in sorted((Path(directory) / ARCHIVE).glob("*.npz")):
        with np.load(file) as data:
            flat = np.ascontiguousarray(data["planes"].T).view("<f8").ravel()
            offset = 0
            for key, shape in zip(data["keys"], data["shapes"]):
                n = int(np.prod(shape))
                out[tuple(json.loads(str(key)))] = flat[offset:offset + n].reshape(shape)
                offset += n
    return out


def stored_paths(directory: str | Path) -> dict[tuple, np.ndarray]:
    """``paths.jsonl`` if the directory has one, else its committed archive."""
    directory = Path(directory)
    return read_paths(directory) if (directory / "paths.jsonl").exists() else read_paths_archive(directory)


def rescore(directory: Path, *, per_scenario: int | None = None) -> dict:
    """Re-judge every planned row (``per_scenario``: only the first that many rows with a path
    per scenario, for a quick check). A row agrees when status, length and, where recorded, the
    sampled diagnostic come out the same."""
    runs, paths = read_runs(directory), stored_paths(directory)
    scenarios, queries, taken = {}, {}, {}
    report = {"n": 0, "same": 0, "differ": [], "missing": 0}
    for row in runs.to_dict("records"):
        if row["status"] not in _PLANNED:
            continue
        key = row_key(row)
        if key not in paths:
            report["missing"] += 1
            continue
        sid = row["scenario"]
        if per_scenario is not None:
            taken[sid] = taken.get(sid, 0) + 1
            if taken[sid] > per_scenario:
                continue
        if sid not in scenarios:
            scenarios[sid] = make_scenario(sid)
        if (sid, row["split"]) not in queries:
            queries[(sid, row["split"])] = {q.id: q for q in scenarios[sid].queries(row["split"])}
        verdict = validate(scenarios[sid], queries[(sid, row["split"])][str(row["query_id"])], paths[key])
        report["n"] += 1
        same = (verdict.status == row["status"]
                and math.isclose(verdict.length, float(row["length"]), rel_tol=1e-9, abs_tol=1e-12)
                and (not isinstance(row.get("sampled_status"), str) or verdict.sampled_status == row["sampled_status"]))
        if same:
            report["same"] += 1
        else:
            report["differ"].append(f"{'/'.join(key)}: stored {row['status']} {row['length']}, now "
                                    f"{verdict.status} {verdict.length} {verdict.reason}")
    return report


def main(argv: list[str]) -> None:
    if len(argv) != 3 or argv[0] != "archive":
        raise SystemExit("usage: python -m cmpbench.rescore archive RUN_DIR OUT_DIR")
    for file in write_paths_archive(argv[1], argv[2]):
        print(f"{file} ({file.stat().st_size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main(sys.argv[1:])
