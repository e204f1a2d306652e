"""Put the reproduced tables of a results directory at the top of the README.

Replaces what stands between the README's ``<!-- REPRODUCED-TABLES -->`` and
``<!-- /REPRODUCED-TABLES -->`` markers with ``report/paper_comparison.md`` (without its title)
and the machine and wall time from ``manifest.json``, so the README never drifts from results/.

    python scripts/readme_tables.py results/paper README.md
"""
from __future__ import annotations

import datetime as dt
import json
import re
import sys
from pathlib import Path

START, END = "<!-- REPRODUCED-TABLES -->", "<!-- /REPRODUCED-TABLES -->"


def wall_time(manifest: dict) -> float:
    total = 0.0
    for batch in manifest["batches"]:
        if "finished_at" in batch:
            total += (dt.datetime.fromisoformat(batch["finished_at"]) - dt.datetime.fromisoformat(batch["started_at"])).total_seconds()
    return total


def block(results: Path) -> str:
    manifest = json.loads((results / "manifest.json").read_text())
    last = manifest["batches"][-1]
    machine = last["machine"]
    body = (results / "report" / "paper_comparison.md").read_text().split("\n", 2)[2]
    body = re.sub(r"^## ", "#### ", body, flags=re.M)
    return (f"{START}\n## Reproduced tables (from `results/paper/`)\n\n"
            f"Measured on {machine['cpu']} ({machine['cores']} cores, {last['threads']} thread(s) per worker, "
            f"GPU: {machine['gpu'] or 'none'}), commit `{(last['git_sha'] or '')[:10]}`; planning wall time of "
            f"`make bench` here: {wall_time(manifest) / 60:.0f} min over {len(manifest['batches'])} batch(es). "
            "The paper's numbers were measured on an RTX 3090 GPU. Every planner's success is judged by the "
            "same validator; see `results/paper/report/` for all tables and figures.\n\n" + body + f"\n{END}")


def main(results: str, readme: str) -> None:
    path = Path(readme)
    text = path.read_text()
    if START not in text:
        raise SystemExit(f"{readme} has no {START} marker")
    head, rest = text.split(START, 1)
    tail = rest.split(END, 1)[1] if END in rest else rest
    path.write_text(head + block(Path(results)) + tail)


if __name__ == "__main__":
    main(*sys.argv[1:3])
