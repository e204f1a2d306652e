"""What a result was measured with: code version, packages, machine, threads, seeds, query files.

Written as ``manifest.json`` beside ``runs.csv``; each invocation of the runner appends one
batch record, so a resumed run keeps the history of every machine and commit that contributed.
"""
from __future__ import annotations

import datetime as dt
import json
import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

from cmpbench.scenario import file_sha256

PACKAGES = ("cmpbench", "torch", "numpy", "scipy", "pandas", "ompl", "pybullet", "potpourri3d", "open3d-cpu",
            "pytorch-kinematics", "compas-robots", "trimesh", "matplotlib", "ray")
REPO = Path(__file__).resolve().parent.parent


def _git(*args: str) -> str | None:
    try:
        return subprocess.run(["git", *args], cwd=REPO, capture_output=True, text=True, timeout=10,
                              check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_info() -> dict:
    import torch

    gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else None
    return {"cpu": cpu_model(), "cores": os.cpu_count(), "gpu": gpu, "platform": platform.platform(),
            "python": sys.version.split()[0]}


def package_versions() -> dict:
    out = {}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return out


def batch_record(suite, argv: list[str], query_files: list[Path]) -> dict:
    dirty = _git("status", "--porcelain", "--untracked-files=no")
    return {
        "started_at": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
        "command": " ".join([Path(argv[0]).name, *argv[1:]]) if argv else "",
        "git_sha": _git("rev-parse", "HEAD"),
        "git_dirty": bool(dirty) if dirty is not None else None,
        "packages": package_versions(),
        "machine": machine_info(),
        "threads": suite.threads,
        "device": suite.device,
        "base_seed": suite.base_seed,
        "suite": suite.raw,
        "query_files": {p.name: file_sha256(p) for p in query_files if p.exists()},
        "checkpoints": checkpoint_digests(),
    }


def checkpoint_digests() -> dict:
    """sha256 of every committed checkpoint, so rows can be tied to the weights that made them."""
    root = REPO / "planners" / "checkpoints"
    return {str(p.relative_to(root)): file_sha256(p) for p in sorted(root.glob("*/*.pt"))}


def append_batch(directory: Path, record: dict) -> None:
    path = Path(directory) / "manifest.json"
    manifest = json.loads(path.read_text()) if path.exists() else {"batches": []}
    manifest["batches"].append(record)
    path.write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")


def finish_batch(directory: Path, **fields) -> None:
    path = Path(directory) / "manifest.json"
    manifest = json.loads(path.read_text())
    manifest["batches"][-1].update(fields, finished_at=dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"))
    path.write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
