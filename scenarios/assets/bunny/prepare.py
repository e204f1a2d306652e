"""Rebuild ``bunny.npz`` (the ``bunny-v1`` mesh) from CGAL's CC0 demo data.

Steps, each checked:

1. Source: ``data/meshes/bunny00.off`` from the Debian package ``libcgal-demo`` (5.5.1-2 at the
   time of writing; the OFF sits inside ``usr/share/doc/libcgal-dev/data.tar.gz``). Without
   ``--off`` the script fetches the package with ``apt-get download`` (no installation, no root
   needed beyond apt's cache) into a temporary folder.
2. Decimate with fast-simplification (quadric edge collapse) to ``TARGET_FACES`` faces.
3. Check the result is a closed 2-manifold: watertight, consistently wound, Euler characteristic
   2 (genus 0), no zero-area faces, not self-intersecting, outward oriented (positive volume).
   The decimated bunny has passed all of these without repair; if a future input does not, the
   script stops with the failing check rather than "repairing" silently.
4. Centre the bounding box at the origin and scale isotropically by ``1 / max extent``, so the
   mesh fits ``[-0.5, 0.5]³`` and touches ``±0.5`` along its longest axis.
5. Write ``bunny.npz``: ``vertices`` float32 ``[V, 3]``, ``faces`` int32 ``[F, 3]``. The float32
   vertices *define* the mesh: all distances are computed from them (cast to float64).

Usage: ``python scenarios/assets/bunny/prepare.py [--off bunny00.off]``; it prints the sha256 of
the source file and of the mesh arrays (recorded in ORIGIN.md).
"""
from __future__ import annotations

import argparse
import hashlib
import io
import subprocess
import tarfile
import tempfile
from pathlib import Path

import fast_simplification
import numpy as np
import open3d as o3d
import trimesh

HERE = Path(__file__).resolve().parent
TARGET_FACES = 25_000
SOURCE_MEMBER = "data/meshes/bunny00.off"


def fetch_off(workdir: Path) -> bytes:
    """Download libcgal-demo with apt and return the bytes of bunny00.off from its data tarball."""
    subprocess.run(["apt-get", "download", "libcgal-demo"], cwd=workdir, check=True)
    deb = next(workdir.glob("libcgal-demo*.deb"))
    subprocess.run(["dpkg", "-x", deb.name, "x"], cwd=workdir, check=True)
    data_tar = next((workdir / "x").rglob("data.tar.gz"))
    with tarfile.open(data_tar) as tar:
        return tar.extractfile(SOURCE_MEMBER).read()


def check_closed_manifold(mesh: trimesh.Trimesh) -> None:
    checks = {
        "watertight": mesh.is_watertight,
        "consistent winding": mesh.is_winding_consistent,
        "Euler characteristic 2": mesh.euler_number == 2,
        "no zero-area faces": bool(mesh.area_faces.min() > 0),
        "outward orientation": mesh.volume > 0,
    }
    legacy = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(mesh.vertices),
                                       o3d.utility.Vector3iVector(mesh.faces))
    checks["not self-intersecting"] = not legacy.is_self_intersecting()
    failed = [name for name, ok in checks.items() if not ok]
    if failed:
        raise SystemExit(f"decimated mesh fails: {', '.join(failed)}; inspect it before committing")


def prepare(off_bytes: bytes) -> tuple[np.ndarray, np.ndarray]:
    src = trimesh.load(io.BytesIO(off_bytes), file_type="off", process=False)
    verts, faces = fast_simplification.simplify(np.asarray(src.vertices, np.float64),
                                                np.asarray(src.faces, np.int32), target_count=TARGET_FACES)
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    verts = ((verts - (lo + hi) / 2) / (hi - lo).max()).astype(np.float32)
    mesh = trimesh.Trimesh(verts.astype(np.float64), faces, process=True)
    check_closed_manifold(mesh)
    return np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.int32)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--off", type=Path, help="bunny00.off (default: fetch libcgal-demo with apt-get download)")
    parser.add_argument("--out", type=Path, default=HERE / "bunny.npz")
    args = parser.parse_args()
    if args.off is None:
        with tempfile.TemporaryDirectory() as tmp:
            off_bytes = fetch_off(Path(tmp))
    else:
        off_bytes = args.off.read_bytes()
    verts, faces = prepare(off_bytes)
    buf = io.BytesIO()
    np.savez_compressed(buf, vertices=verts, faces=faces)
    args.out.write_bytes(buf.getvalue())
    # The zip container stores timestamps, so the reproducible fingerprint is of the arrays.
    content = hashlib.sha256(verts.tobytes() + faces.tobytes()).hexdigest()
    print(f"source sha256 {hashlib.sha256(off_bytes).hexdigest()}")
    print(f"wrote {args.out.name}: {len(verts)} vertices, {len(faces)} faces, "
          f"bounds {verts.min(0).round(4).tolist()} .. {verts.max(0).round(4).tolist()}, "
          f"array sha256 {content}")


if __name__ == "__main__":
    main()
