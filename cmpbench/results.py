"""Result rows and stored paths, appended one at a time so that a kill loses nothing finished.

``runs.csv`` has a fixed set of columns (so it can be appended to and read by any CSV tool);
planner-specific extras go as JSON in ``planner_extras``. ``paths.jsonl`` holds each row's
waypoints losslessly (zlib-compressed float64, base64) for ``cmpbench validate``.
"""
from __future__ import annotations

import base64
import csv
import json
import math
import threading
import zlib
from pathlib import Path

import numpy as np
import pandas as pd

KEY_COLUMNS = ("config", "scenario", "split", "query_id", "repetition")
COLUMNS = (
    "suite", "group", "config", "planner", "params", "scenario", "split", "query_id", "repetition",
    "seed", "budget_s", "device", "threads", "status", "reason", "claimed_solved",
    "time_s", "setup_s", "worker_start_s", "validate_s", "length", "margin", "max_margin", "n_waypoints", "n_checked",
    "planner_extras", "worker_pid", "finished_at",
)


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


def _repair_tail(path: Path) -> None:
    """Drop a half-written last line left by a kill, so appended rows stay well-formed."""
    if not path.exists() or path.stat().st_size == 0:
        return
    data = path.read_bytes()
    if not data.endswith(b"\n"):
        path.write_bytes(data[: data.rfind(b"\n") + 1])


class ResultStore:
    """Appends rows to ``runs.csv`` and paths to ``paths.jsonl`` in ``directory``; thread-safe."""

    def __init__(self, directory: Path) -> None:
        self.dir = Path(directory)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.csv_path, self.paths_path = self.dir / "runs.csv", self.dir / "paths.jsonl"
        for p in (self.csv_path, self.paths_path):
            _repair_tail(p)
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


def read_runs(directory: str | Path) -> pd.DataFrame:
    path = Path(directory) / "runs.csv"
    if not path.exists():
        from cmpbench.types import CmpbenchError
        raise CmpbenchError(f"{path} does not exist; run `cmpbench run SUITE --out {directory}` first")
    return pd.read_csv(path, keep_default_na=False, na_values=[""], dtype={"query_id": str, "reason": str})


def read_paths(directory: str | Path) -> dict[tuple, np.ndarray]:
    path = Path(directory) / "paths.jsonl"
    out: dict[tuple, np.ndarray] = {}
    if path.exists():
        for line in path.read_text().splitlines():
            if line.strip():
                rec = json.loads(line)
                out[tuple(rec["key"])] = decode_path(rec)
    return out
