"""What a result was measured with: code version, packages, machine, threads, seeds, query files,
the distribution behind every planner and scenario used, the checkpoints loaded.

Written as ``manifest.json`` beside ``runs.csv``; each invocation of the runner appends one
batch record, so a resumed run keeps the history of every machine and commit that contributed.
"""
from __future__ import annotations

import datetime as dt
import hashlib
import importlib.util
import json
import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import cmpbench.planners
from cmpbench.scenario import file_sha256

PACKAGES = ("cmpbench", "torch", "numpy", "scipy", "pandas", "ompl", "pybullet", "potpourri3d", "open3d-cpu",
            "compas-robots", "trimesh", "matplotlib", "ray")
REPO = Path(__file__).resolve().parent.parent


def _git(*args: str, cwd: Path = REPO) -> str | None:
    try:
        return subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=10,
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


def _distribution_of(module: str) -> tuple[str, str] | None:
    top = module.split(".")[0]
    for name in metadata.packages_distributions().get(top, []):
        try:
            return name, metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return None


#: The files of a plugin's package that :func:`source_digest` hashes: its code, not its data.
SOURCE_SUFFIXES = {".py", ".pyx", ".pxd", ".c", ".cc", ".cpp", ".h", ".hpp"}


def source_digest(module: str) -> dict:
    """What the code of ``module``'s top-level package was when the rows were made, where its
    version alone does not say (an editable install changes with every edit):
    ``source_sha256`` over its source files (relative path and content of each, sorted),
    ``source_files`` their count, and where the package is in a git work tree, ``vcs_commit`` and
    ``vcs_dirty`` (uncommitted changes under it)."""
    spec = importlib.util.find_spec(module.split(".")[0])
    if spec is None or not (spec.submodule_search_locations or spec.origin):
        return {}
    roots = [Path(p) for p in spec.submodule_search_locations or []] or [Path(spec.origin)]
    files = sorted({f for root in roots for f in ([root] if root.is_file() else root.rglob("*"))
                    if f.is_file() and f.suffix in SOURCE_SUFFIXES and "__pycache__" not in f.parts})
    digest = hashlib.sha256()
    for f in files:
        digest.update(f"{f.relative_to(roots[0].parent).as_posix()}\0{file_sha256(f)}\n".encode())
    out = {"source_sha256": digest.hexdigest(), "source_files": len(files)}
    where, pathspec = (roots[0], ".") if roots[0].is_dir() else (roots[0].parent, roots[0].name)
    commit = _git("rev-parse", "HEAD", cwd=where)
    if commit:
        dirty = _git("status", "--porcelain", "--untracked-files=no", "--", pathspec, cwd=where)
        out.update(vcs_commit=commit, vcs_dirty=bool(dirty))
    return out


def entry_point_origins(suite) -> dict:
    """``{"planners"|"scenarios": {id: {target, distribution, version}}}`` for every id the
    suite uses: a third-party plugin's rows are tied to the package version that made them, and
    (:func:`source_digest`) to a hash of its source files and its git commit where it has one.
    Built-in ids belong to cmpbench (whose commit the batch records); ids registered at run time
    name their module's package."""
    from importlib.metadata import entry_points

    used = {"planners": {s.config.planner_id: s.config.target for s in suite.shards},
            "scenarios": {s.scenario_id: s.scenario_target for s in suite.shards}}
    out: dict = {}
    for kind, ids in used.items():
        plugins = {ep.name: ep for ep in entry_points(group=f"cmpbench.{kind}")}
        out[kind] = {}
        for id, target in sorted(ids.items()):
            ep = plugins.get(id)
            if ep is not None and ep.value == target and ep.dist is not None:
                origin = (ep.dist.name, ep.dist.version)
            elif target.split(".")[0] == "cmpbench":
                origin = ("cmpbench", package_versions().get("cmpbench"))
            else:
                origin = _distribution_of(target.partition(":")[0])
            out[kind][id] = {"target": target, "distribution": origin[0] if origin else None,
                             "version": origin[1] if origin else None}
            if target.split(".")[0] != "cmpbench":
                out[kind][id].update(source_digest(target.partition(":")[0]))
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
        "suite_name": suite.name,   # the name rows carry (a suite file need not spell it out)
        "suite": suite.raw,
        "query_files": {p.name: file_sha256(p) for p in query_files if p.exists()},
        "checkpoints": checkpoint_digests(),
        "entry_points": entry_point_origins(suite),
    }


#: The committed checkpoints: package data of cmpbench.planners, found where that package is
#: installed (the repository's planners/ folder in an editable install).
CHECKPOINT_ROOT = Path(cmpbench.planners.__file__).resolve().parent / "checkpoints"


def checkpoint_digests() -> dict:
    """sha256 of every committed checkpoint, so rows can be tied to the weights that made them."""
    return {checkpoint_name(p): file_sha256(p) for p in sorted(CHECKPOINT_ROOT.glob("*/*.pt"))}


def checkpoint_name(path: Path) -> str:
    """How the manifest names a checkpoint: relative to the committed checkpoints
    (``cntfields/cup-v1.pt``) or to the working directory, never a path of this machine."""
    path = Path(path).resolve()
    for root in (CHECKPOINT_ROOT, Path.cwd()):
        if path.is_relative_to(root):
            return str(path.relative_to(root))
    return path.name


def append_batch(directory: Path, record: dict) -> None:
    path = Path(directory) / "manifest.json"
    manifest = json.loads(path.read_text()) if path.exists() else {"batches": []}
    manifest["batches"].append(record)
    path.write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")


def update_batch(directory: Path, **fields) -> None:
    """Set ``fields`` on the running batch (e.g. a checkpoint a worker just loaded)."""
    path = Path(directory) / "manifest.json"
    manifest = json.loads(path.read_text())
    manifest["batches"][-1].update(fields)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    tmp.replace(path)


def finish_batch(directory: Path, **fields) -> None:
    update_batch(directory, **fields, finished_at=dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"))
