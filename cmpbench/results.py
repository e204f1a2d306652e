"""Result rows and stored paths, appended one at a time so that a kill loses nothing finished.

``runs.csv`` has a fixed set of columns (so it can be appended to and read by any CSV tool);
planner-specific extras go as JSON in ``planner_extras``. ``paths.jsonl`` holds each row's
waypoints losslessly (zlib-compressed float64, base64) for ``cmpbench validate``.

A kill can leave a half-written last line; the writer drops it before appending and every
reader (:func:`read_runs`, :func:`read_paths`) drops it the same way (:func:`complete_lines`).
"""
from __future__ import annotations

import base64
import csv
import io
import json
import math
import os
import threading
import zlib
from pathlib import Path

import numpy as np
import pandas as pd

from cmpbench.types import CmpbenchError

KEY_COLUMNS = ("config", "scenario", "split", "query_id", "repetition")
COLUMNS = (
    "suite", "group", "config", "planner", "params", "scenario", "split", "query_id", "repetition",
    "seed", "budget_s", "device", "threads", "status", "reason", "claimed_solved",
    "time_s", "setup_s", "worker_start_s", "validate_s", "length", "margin", "max_margin", "n_waypoints", "n_checked",
    "sampled_status",
    "planner_extras", "worker_pid", "finished_at",
)


#: Rows that record no attempt, only input to fix (a missing checkpoint): a resumed run plans
#: their keys again instead of keeping them.
RETRIED_STATUSES = ("setup_error",)


def row_key(row: dict) -> tuple:
    return tuple(str(row[c]) for c in KEY_COLUMNS)


def _cell(value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, (dict, list)):
        return json.dumps(value, sort_keys=True, default=_json_default)
    return str(value)


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


def encode_path(waypoints: np.ndarray) -> dict:
    wp = np.ascontiguousarray(waypoints, dtype="<f8")
    return {"shape": list(wp.shape), "b64": base64.b64encode(zlib.compress(wp.tobytes(), 6)).decode()}


def decode_path(record: dict) -> np.ndarray:
    return np.frombuffer(zlib.decompress(base64.b64decode(record["b64"])), dtype="<f8").reshape(record["shape"])


def complete_lines(data: bytes) -> bytes:
    """``data`` without a half-written last line (one a kill cut before its newline)."""
    return data if not data or data.endswith(b"\n") else data[: data.rfind(b"\n") + 1]


def _repair_tail(path: Path) -> None:
    """Drop a half-written last line left by a kill, so appended rows stay well-formed."""
    if not path.exists() or path.stat().st_size == 0:
        return
    data = path.read_bytes()
    if complete_lines(data) != data:
        path.write_bytes(complete_lines(data))


def _drop_rows(path: Path, statuses: tuple[str, ...]) -> None:
    """Rewrite ``runs.csv`` without rows of ``statuses`` (atomically: a kill leaves the old file)."""
    if not statuses or not path.exists() or path.stat().st_size == 0:
        return
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    status = rows[0].index("status") if rows and "status" in rows[0] else None
    keep = [r for r in rows[1:] if status is None or len(r) <= status or r[status] not in statuses]
    if len(keep) == len(rows) - 1:
        return
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as f:
        csv.writer(f).writerows([rows[0], *keep])
    tmp.replace(path)


class ResultStore:
    """Appends rows to ``runs.csv`` and paths to ``paths.jsonl`` in ``directory``; thread-safe."""

    def __init__(self, directory: Path, *, retry: tuple[str, ...] = ()) -> None:
        self.dir = Path(directory)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.csv_path, self.paths_path = self.dir / "runs.csv", self.dir / "paths.jsonl"
        for p in (self.csv_path, self.paths_path):
            _repair_tail(p)
        _drop_rows(self.csv_path, retry)
        self._lock = threading.Lock()
        new = not self.csv_path.exists() or self.csv_path.stat().st_size == 0
        self._csv = open(self.csv_path, "a", newline="")
        self._writer = csv.writer(self._csv)
        if new:
            self._writer.writerow(COLUMNS)
            self._flush(self._csv)
        self._paths = open(self.paths_path, "a")

    @staticmethod
    def _flush(f) -> None:
        # Flushed to the OS after every row: a killed run loses nothing it finished. (No fsync:
        # that guards against power loss, not kills, and costs milliseconds per row.)
        f.flush()

    def finished_keys(self) -> set[tuple]:
        if self.csv_path.stat().st_size == 0:
            return set()
        with open(self.csv_path, newline="") as f:
            return {row_key(r) for r in csv.DictReader(f)}

    def append(self, row: dict, waypoints: np.ndarray | None = None) -> None:
        with self._lock:
            if waypoints is not None:
                rec = {"key": list(row_key(row)), **encode_path(waypoints)}
                self._paths.write(json.dumps(rec) + "\n")
                self._flush(self._paths)
            self._writer.writerow([_cell(row.get(c)) for c in COLUMNS])
            self._flush(self._csv)

    def close(self) -> None:
        self._csv.close()
        self._paths.close()


def check_writable(path: str | Path, what: str, *, directory: bool = True) -> None:
    """Refuse, before anything is written, an output ``path`` that cannot be what it should be:
    a file where a directory belongs (or the reverse), or a path under a file or an unwritable
    folder. ``what`` names it in the message as the user gave it (``--out``)."""
    path = Path(path)
    if path.exists():
        if directory and not path.is_dir():
            raise CmpbenchError(f"{what} {path} is a file, not a directory; give a directory (a new one, or one "
                                "cmpbench wrote)")
        if not directory and path.is_dir():
            raise CmpbenchError(f"{what} {path} is a directory; give a file path")
        return
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise CmpbenchError(f"{what} {path} cannot be created: {parent} is a file; give a path in a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise CmpbenchError(f"{what} {path} cannot be created: {parent} is not writable; give a path you can write")


def results_directory(directory: str | Path) -> Path:
    """``directory`` if it is a folder; one line naming the fix when it is missing or a file."""
    directory = Path(directory)
    if not directory.exists():
        raise CmpbenchError(f"no results directory {directory}; run `cmpbench run SUITE --out {directory}` first, "
                            "or give the directory that holds runs.csv")
    if not directory.is_dir():
        raise CmpbenchError(f"{directory} is a file, not a results directory; give the directory that holds runs.csv")
    return directory


def _header(path: Path) -> list[str]:
    with open(path, newline="", errors="replace") as f:
        return next(csv.reader(f), [])


def check_results_file(path: str | Path, required: tuple[str, ...] = COLUMNS) -> None:
    """Refuse a ``runs.csv`` that cmpbench did not write: one without the ``required`` columns
    (every column, in cmpbench's order, where rows are to be appended to it)."""
    path = Path(path)
    header = _header(path)
    missing = [c for c in required if c not in header]
    if missing:
        raise CmpbenchError(f"{path} is not a cmpbench results file (no column {missing[0]!r}); give the directory "
                            "of a cmpbench run, or another --out")
    if required == COLUMNS and tuple(header) != COLUMNS:
        raise CmpbenchError(f"{path} was written by another version of cmpbench (its columns differ from this "
                            "version's); give another --out, or continue it with the version that wrote it")


def no_rows_error(directory: str | Path) -> CmpbenchError:
    return CmpbenchError(f"no finished rows in {directory}: run `cmpbench run SUITE --out {directory}`")


def read_runs(directory: str | Path) -> pd.DataFrame:
    """The finished rows of ``directory/runs.csv``; one line naming the fix when there are none."""
    path = results_directory(directory) / "runs.csv"
    data = complete_lines(path.read_bytes()) if path.is_file() else b""
    if data.count(b"\n") < 2:   # missing, empty or only the header
        raise no_rows_error(directory)
    check_results_file(path, (*KEY_COLUMNS, "planner", "status"))
    return pd.read_csv(io.BytesIO(data), keep_default_na=False, na_values=[""], dtype={"query_id": str, "reason": str})


def read_paths(directory: str | Path) -> dict[tuple, np.ndarray]:
    path = Path(directory) / "paths.jsonl"
    out: dict[tuple, np.ndarray] = {}
    if path.exists():
        for line in complete_lines(path.read_bytes()).decode().splitlines():
            if line.strip():
                rec = json.loads(line)
                out[tuple(rec["key"])] = decode_path(rec)
    return out
