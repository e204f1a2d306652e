"""Write the reference shortest path lengths, ``scenarios/references/<id>.json``, for every
scenario that has them (exact geodesics on the bunny, great circles or a refined graph search
on the sphere and the sequenced surfaces; none on the arm). Deterministic: rerunning rewrites
the same files. Slow (minutes); the report only reads the files.

    .venv/bin/python scripts/reference_lengths.py [SCENARIO ...]
"""
from __future__ import annotations

import sys

from cmpbench.references import reference_method, write_references
from cmpbench.registry import make_scenario, scenarios


def main(ids: list[str]) -> None:
    for sid in ids or scenarios.ids():
        if reference_method(sid) is None:
            print(f"{sid}: no certified reference length; skipped")
            continue
        print(f"{sid}: wrote {write_references(make_scenario(sid))}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
