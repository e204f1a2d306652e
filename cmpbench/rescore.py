"""``cmpbench validate``: re-judge stored paths with today's validator, without planning.

A result directory is only as trustworthy as its scoring; this recomputes status and metrics
from the stored paths and lists every row whose stored verdict differs (for example after a
scenario's tolerance changed or a query file was edited). Paths are read from ``paths.jsonl``
(what a run writes) or, for a published directory, from its committed archive ``paths/``.

The archive is one ``<scenario>/<config>.npz`` per scenario and planner configuration (numpy's
zip of ``.npy`` arrays, here LZMA-compressed, which ``numpy.load`` reads like any ``.npz``, with
fixed entry dates, so the same paths give the same bytes: a republish adds only the files of
the configurations whose paths changed), lossless and small enough to commit after every
republish. The runner
judges and stores waypoints on a power-of-two grid (:mod:`cmpbench.grid`), so a waypoint is an
integer index ``k`` per coordinate with ``q = k * step`` exactly; along a path those indices
change smoothly, and their finite differences are small integers that compress where float64
mantissas do not. Arrays:

- ``format``: ``"cmpbench-grid-deltas/2"``;
- ``keys``, ``shapes``: per path (sorted by key), its row key and its shape, as JSON;
- ``step``: float64 ``[m]``, the grid step of each coordinate (the scenario's grid when the
  archive was written: an archive of an earlier grid reads back as it was judged);
- ``orders``: int8 ``[paths, m]``, the difference order ``p`` (1 to 4) per path and coordinate,
  the one whose residuals are smallest; ``-1`` in every column for a path that is not on the
  grid (NaN, a wrong shape, a run made under an earlier grid), which is kept in ``raw``;
- ``shifts``: int8 ``[paths, m]``, per path and coordinate the number of low bits that are zero
  in every index of the column: a path judged on the coarse grid (:mod:`cmpbench.grid`, "Two
  grids") has indices ``k = k' * 2**shift`` on the archive's (fine) step, and ``k'`` is stored;
- ``planes``: uint8 ``[bytes, m * waypoints]``, the residuals of all on-grid paths: per path and
  coordinate ``j`` the column ``k'[:, j]`` with the difference of order 1, ..., ``p`` taken in turn
  from positions 1, ..., ``p`` on (so it starts with the first waypoint's index, then the first
  difference, ...), paths stacked in key order into ``[waypoints, m]``, stored coordinate by
  coordinate, zigzag-coded (``2x`` for ``x >= 0``, ``-2x - 1`` below) as little-endian unsigned
  integers split into byte planes (byte ``b`` of every residual in row ``b``; only as many rows
  as the largest residual needs), so that the mostly-zero high bytes deflate to almost nothing;
- ``raw``: float64, the off-grid paths' values, flattened in key order.

Archives of format ``/1`` (no ``shifts``) and those written before the grid (``planes`` holding
the 8 byte planes of float64 waypoints, no ``format``) are still read.

    python -m cmpbench.rescore archive RUN_DIR OUT_DIR    # write OUT_DIR/<scenario>/<config>.npz
"""
from __future__ import annotations

import io
import json
import math
import sys
import zipfile
from pathlib import Path
from urllib.parse import quote

import numpy as np

from cmpbench.grid import from_indices, grid_indices, grid_step, on_grid
from cmpbench.registry import make_scenario
from cmpbench.results import KEY_COLUMNS, encode_path, read_paths, read_runs, row_key
from cmpbench.types import CmpbenchError
from cmpbench.validator import validate

_PLANNED = {"success", "invalid_path"}
ARCHIVE = "paths"
FORMAT = "cmpbench-grid-deltas/2"
READABLE = ("cmpbench-grid-deltas/1", FORMAT)        # /1: every shift 0
#: The most low zero bits a shift drops (a column of zeros keeps shift 0).
MAX_SHIFT = 32
ORDERS = (1, 2, 3, 4)


def write_paths_archive(run_dir: str | Path, out_dir: str | Path) -> list[Path]:
    """Write the paths of ``run_dir/paths.jsonl`` as an archive in ``out_dir`` (:func:`write_archive`)."""
    paths = read_paths(run_dir)
    if not paths:
        raise CmpbenchError(f"{run_dir} has no stored paths (paths.jsonl); run the suite there first")
    return write_archive(paths, out_dir)


def write_archive(paths: dict[tuple, np.ndarray], out_dir: str | Path) -> list[Path]:
    """Write ``paths`` (row key -> waypoints) as ``out_dir/<scenario>/<config>.npz``, one file per
    scenario and planner configuration: planners are seeded, so a republish in which a
    configuration plans as before writes its file byte for byte again, and git stores nothing new
    for it; only the configurations whose paths changed add to the repository."""
    groups: dict[tuple[str, str], dict[tuple, np.ndarray]] = {}
    for key, wp in paths.items():
        groups.setdefault((key[KEY_COLUMNS.index("scenario")], key[KEY_COLUMNS.index("config")]), {})[key] = wp
    written, scenarios = [], {}
    for (sid, config), items in sorted(groups.items()):
        file = Path(out_dir) / sid / f"{quote(config, safe='[]=,.:_-')}.npz"
        file.parent.mkdir(parents=True, exist_ok=True)
        if sid not in scenarios:
            scenarios[sid] = make_scenario(sid)
        write_scenario_archive(items, scenarios[sid], file)
        written.append(file)
    return written


def _differences(k: np.ndarray, order: int) -> np.ndarray:
    """``k`` (int64 ``[T]`` or ``[T, m]``) with differences of order 1..``order`` taken from
    positions 1..``order`` on (the inverse is :func:`_sums`)."""
    x = k.copy()
    for j in range(order):
        x[j + 1:] = np.diff(x[j:], axis=0)
    return x


def _sums(x: np.ndarray, order: int) -> np.ndarray:
    x = x.copy()
    for j in reversed(range(order)):
        x[j:] = np.cumsum(x[j:], axis=0)
    return x


def _shifts(k: np.ndarray) -> np.ndarray:
    """Per column of ``k`` (int64 ``[T, m]``), the low bits that are zero in all its entries."""
    low = np.bitwise_or.reduce(k, axis=0)                      # a bit is set here if set in any entry
    lowest = low & -low                                        # its lowest set bit (0 for a zero column)
    shift = np.zeros(k.shape[1], dtype=np.int8)
    nonzero = lowest != 0
    shift[nonzero] = np.minimum(np.log2(lowest[nonzero].astype(np.float64)).astype(np.int8), MAX_SHIFT)
    return shift


def _residuals(k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per coordinate, the order with the fewest residual bits, and those residuals."""
    cand = np.stack([_differences(k, p) for p in ORDERS])                      # [orders, T, m]
    best = np.log2(np.abs(cand.astype(np.float64)) + 1).sum(axis=1).argmin(axis=0)   # [m]
    return np.asarray(ORDERS, dtype=np.int8)[best], cand[best, :, np.arange(k.shape[1])].T


def write_scenario_archive(paths: dict[tuple, np.ndarray], scenario, file: str | Path) -> Path:
    """Write one scenario's ``paths`` (row key -> waypoints) to ``file`` in the format above."""
    m, step = scenario.dim, grid_step(scenario)
    keys, shapes, orders, shifts, residuals, raw = [], [], [], [], [], []
    for key in sorted(paths):
        wp = np.asarray(paths[key], dtype=np.float64)
        k = grid_indices(wp, step, scenario.bounds) if on_grid(wp, step) else None
        keys.append(json.dumps(list(key)))
        shapes.append(json.dumps(list(wp.shape)))
        if k is not None and np.array_equal(from_indices(k, step).view(np.uint64), wp.view(np.uint64)):
            shift = _shifts(k)
            order, res = _residuals(k >> shift.astype(np.int64))
            orders.append(order)
            shifts.append(shift)
            residuals.append(res)
        else:
            orders.append(np.full(m, -1, dtype=np.int8))
            shifts.append(np.zeros(m, dtype=np.int8))
            raw.append(wp.ravel())
    flat = np.concatenate(residuals).T.ravel() if residuals else np.zeros(0, np.int64)   # coordinate-major
    zigzag = ((flat << 1) ^ (flat >> 63)).view(np.uint64)
    width = max(1, (int(zigzag.max()).bit_length() + 7) // 8) if zigzag.size else 1
    planes = zigzag.astype("<u8").view(np.uint8).reshape(-1, 8)[:, :width].T.copy()
    _write_npz(file, format=np.array(FORMAT), keys=np.array(keys), shapes=np.array(shapes), step=step,
               orders=np.array(orders, dtype=np.int8).reshape(-1, m),
               shifts=np.array(shifts, dtype=np.int8).reshape(-1, m), planes=planes,
               raw=np.concatenate(raw) if raw else np.zeros(0))
    return Path(file)


def _write_npz(file: str | Path, **arrays: np.ndarray) -> None:
    """``numpy.savez`` with LZMA instead of deflate (a quarter smaller on these residuals) and
    no time stamps in the zip, so that unchanged paths give a byte-identical file."""
    with zipfile.ZipFile(file, "w") as archive:
        for name, array in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_LZMA
            buffer = io.BytesIO()
            np.lib.format.write_array(buffer, np.asanyarray(array), allow_pickle=False)
            archive.writestr(info, buffer.getvalue())


def _read_grid_archive(data) -> dict[tuple, np.ndarray]:
    step, orders, planes = data["step"], data["orders"], data["planes"]
    m = len(step)
    full = np.zeros((planes.shape[1], 8), dtype=np.uint8)
    full[:, :planes.shape[0]] = planes.T
    zigzag = full.view("<u8").ravel()
    flat = (zigzag >> np.uint64(1)).view(np.int64) ^ -(zigzag & np.uint64(1)).view(np.int64)
    residuals = flat.reshape(m, -1).T                                          # [waypoints, m]
    raw = data["raw"]
    shifts = data["shifts"] if "shifts" in data.files else np.zeros_like(orders)
    out, row, at = {}, 0, 0
    for key, shape, order, shift in zip(data["keys"], data["shapes"], orders, shifts):
        shape = tuple(json.loads(str(shape)))
        if order[0] < 0:
            n = int(np.prod(shape))
            out[tuple(json.loads(str(key)))] = raw[at:at + n].reshape(shape).copy()
            at += n
            continue
        res = residuals[row:row + shape[0]]
        k = np.stack([_sums(res[:, j], int(order[j])) << int(shift[j]) for j in range(m)], axis=1)
        out[tuple(json.loads(str(key)))] = from_indices(k, step)
        row += shape[0]
    return out


def _read_byte_plane_archive(data) -> dict[tuple, np.ndarray]:
    """The format before the grid: the 8 byte planes of every float64 value."""
    flat = np.ascontiguousarray(data["planes"].T).view("<f8").ravel()
    out, offset = {}, 0
    for key, shape in zip(data["keys"], data["shapes"]):
        n = int(np.prod(shape))
        out[tuple(json.loads(str(key)))] = flat[offset:offset + n].reshape(shape)
        offset += n
    return out


def read_paths_archive(directory: str | Path) -> dict[tuple, np.ndarray]:
    """The paths of a published directory's archive ``paths/`` (the inverse of :func:`write_archive`;
    archives of one file per scenario, ``paths/<scenario>.npz``, as published before, too)."""
    out: dict[tuple, np.ndarray] = {}
    for file in sorted((Path(directory) / ARCHIVE).rglob("*.npz")):    # <scenario>/<config>.npz, or <scenario>.npz
        with np.load(file) as data:
            if "format" not in data.files:
                out.update(_read_byte_plane_archive(data))
            elif str(data["format"]) in READABLE:
                out.update(_read_grid_archive(data))
            else:
                raise CmpbenchError(f"{file} is in archive format {data['format']}, which this cmpbench "
                                    f"cannot read ({FORMAT}); update cmpbench")
    return out


def stored_paths(directory: str | Path) -> dict[tuple, np.ndarray]:
    """``paths.jsonl`` if the directory has one, else its committed archive."""
    directory = Path(directory)
    return read_paths(directory) if (directory / "paths.jsonl").exists() else read_paths_archive(directory)


def planned_rows(runs, paths: dict[tuple, np.ndarray]):
    """``(position, row, key, scenario, query)`` for each planned row of ``runs`` (``success`` or
    ``invalid_path``, in order): its position, the row as a dict, its key and, where ``paths``
    holds its path, the scenario and query to judge it against (each scenario and query file
    loaded once), else ``None`` for both."""
    scenarios, queries = {}, {}
    for position, row in enumerate(runs.to_dict("records")):
        if row["status"] not in _PLANNED:
            continue
        key = row_key(row)
        if key not in paths:
            yield position, row, key, None, None
            continue
        sid = row["scenario"]
        if sid not in scenarios:
            scenarios[sid] = make_scenario(sid)
        if (sid, row["split"]) not in queries:
            queries[(sid, row["split"])] = {q.id: q for q in scenarios[sid].queries(row["split"])}
        yield position, row, key, scenarios[sid], queries[(sid, row["split"])][str(row["query_id"])]


def rescore(directory: Path, *, per_scenario: int | None = None) -> dict:
    """Re-judge every planned row (``per_scenario``: only the first that many rows with a path
    per scenario, for a quick check). A row agrees when status, length and, where recorded, the
    sampled diagnostic come out the same."""
    runs, paths = read_runs(directory), stored_paths(directory)
    taken = {}
    report = {"n": 0, "same": 0, "differ": [], "missing": 0}
    for _, row, key, scenario, query in planned_rows(runs, paths):
        if scenario is None:
            report["missing"] += 1
            continue
        sid = row["scenario"]
        if per_scenario is not None:
            taken[sid] = taken.get(sid, 0) + 1
            if taken[sid] > per_scenario:
                continue
        verdict = validate(scenario, query, paths[key])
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


def write_paths_jsonl(archive_dir: str | Path, run_dir: str | Path) -> Path:
    """``run_dir/paths.jsonl`` from the archive in ``archive_dir/paths/`` (the inverse of
    :func:`write_paths_archive`): a run committed part-way as its rows and archive is resumed
    with its paths where ``cmpbench run --resume`` appends the rest."""
    paths = read_paths_archive(archive_dir)
    if not paths:
        raise CmpbenchError(f"{archive_dir} has no path archive ({ARCHIVE}/<scenario>/<config>.npz)")
    out = Path(run_dir) / "paths.jsonl"
    if out.exists():
        raise CmpbenchError(f"{out} exists; unarchive into a run directory without stored paths")
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "w") as f:
        for key, waypoints in paths.items():
            f.write(json.dumps({"key": list(key), **encode_path(waypoints)}) + "\n")
    return out


USAGE = ("usage: python -m cmpbench.rescore archive RUN_DIR OUT_DIR   (paths.jsonl -> OUT_DIR/<scenario>/<config>.npz)\n"
         "       python -m cmpbench.rescore unarchive DIR RUN_DIR    (DIR/paths/ -> RUN_DIR/paths.jsonl)")


def main(argv: list[str]) -> None:
    if len(argv) != 3 or argv[0] not in ("archive", "unarchive"):
        raise SystemExit(USAGE)
    if argv[0] == "archive":
        for file in write_paths_archive(argv[1], argv[2]):
            print(f"{file} ({file.stat().st_size / 1e6:.2f} MB)")
    else:
        print(write_paths_jsonl(argv[1], argv[2]))


if __name__ == "__main__":
    main(sys.argv[1:])
