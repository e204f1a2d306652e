"""Write the numbers of the README and docs/ from the published results, so prose never drifts.

Each generated block stands between ``<!-- GENERATED: name -->`` and ``<!-- /GENERATED: name -->``
in a Markdown file; this script replaces its content with what :data:`BLOCKS` makes of the
results under ``results/``. A test regenerates every block and fails where a file differs, and
fails on a result-like number (a percentage, a time) written into prose outside a block.

    python scripts/readme_tables.py            # rewrite the blocks of README.md and docs/*.md
    python scripts/readme_tables.py --check    # exit 1, naming the block, if any is out of date
"""
from __future__ import annotations

import argparse
import datetime as dt
import json
import re
import sys
from pathlib import Path

import pandas as pd

REPO = Path(__file__).resolve().parent.parent
RESULTS = REPO / "results"
BLOCK = re.compile(r"(<!-- GENERATED: (?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- /GENERATED: (?P=name) -->)", re.S)
#: The paper suite's headline scenarios, in the paper's order (test split, main group of each).
PAPER_SCENARIOS = ("bunny-v1", "geometric-v1", "geometric-obstacles-v1", "cup-v1", "door-v1")


def wall_time(manifest: dict) -> float:
    total = 0.0
    for batch in manifest["batches"]:
        if "finished_at" in batch:
            total += (dt.datetime.fromisoformat(batch["finished_at"]) - dt.datetime.fromisoformat(batch["started_at"])).total_seconds()
    return total


def _machine(suite: str) -> str:
    manifest = json.loads((RESULTS / suite / "manifest.json").read_text())
    last = manifest["batches"][-1]
    machine = last["machine"]
    return (f"{machine['cpu']} ({machine['cores']} cores, {last['threads']} thread(s) per worker, GPU: "
            f"{machine['gpu'] or 'none'}), commit `{(last['git_sha'] or '')[:10]}`; planning wall time "
            f"{wall_time(manifest) / 60:.0f} min over {len(manifest['batches'])} batch(es)")


def paper_tables() -> str:
    """The paper's tables beside ours (``results/paper/report/paper_comparison.md``)."""
    body = (RESULTS / "paper" / "report" / "paper_comparison.md").read_text().split("\n", 2)[2]
    body = re.sub(r"^## ", "### ", body, flags=re.M)
    return (f"Measured on {_machine('paper')}. The paper's numbers were measured on an RTX 3090 GPU.\n\n"
            + body.strip() + "\n")


def _summary(suite: str) -> pd.DataFrame:
    return pd.read_csv(RESULTS / suite / "report" / "summary.csv")


def _cell(row) -> str:
    if row is None or not row["n"]:
        return "–"
    time = f", {row['time_s_median']:.3g} s" if row["n_success"] else ""
    return f"{row['n_success']}/{row['n']}{time}"


def paper_summary() -> str:
    """README: C-NTFields and CBiRRT on the paper's scenarios (test split), with the paper's rate."""
    summary, paper = _summary("paper"), pd.read_csv(RESULTS / "paper" / "report" / "paper_comparison.csv")
    lines = ["| scenario | C-NTFields, paper | C-NTFields here | `cbirrt` here |", "|---|---|---|---|"]
    for sid in PAPER_SCENARIOS:
        rows = summary[(summary["scenario"] == sid) & ~summary["group"].str.startswith("hard-")]
        mine = {cfg: r for cfg, r in zip(rows["config"], rows.to_dict("records"))}
        theirs = paper[(paper["scenario"] == sid) & (paper["planner"] == "C-NTFields")]
        rate = f"{theirs['paper sr (%)'].iloc[0]:g} %" if len(theirs) else "–"
        lines.append(f"| `{sid}` | {rate} | {_cell(mine.get('cntfields'))} | {_cell(mine.get('cbirrt'))} |")
    return ("Successes / attempts on the test queries, median time to success (ours: "
            f"{_machine('paper')}).\n\n" + "\n".join(lines) + "\n")


def suite_table(suite: str) -> str:
    """One suite's successes / attempts and median time to success, per configuration and scenario."""
    summary = _summary(suite)
    summary = summary[~summary["group"].str.startswith("hard-")]
    scenarios = list(dict.fromkeys(summary["scenario"]))
    lines = ["| planner | " + " | ".join(f"`{s}`" for s in scenarios) + " |", "|---" * (len(scenarios) + 1) + "|"]
    for cfg, rows in summary.groupby("config", sort=False):
        cells = {s: r for s, r in zip(rows["scenario"], rows.to_dict("records"))}
        lines.append(f"| `{cfg}` | " + " | ".join(_cell(cells.get(s)) for s in scenarios) + " |")
    return f"Successes / attempts, median time to success; measured on {_machine(suite)}.\n\n" + "\n".join(lines) + "\n"


#: C-NTFields on the arms: the scenarios with obstacles, the suite each is published in, and the
#: configurations that tell the planning rule, the field and the labels apart.
ARM_TASKS = (("cup-v1", "paper"), ("panda-tray-v1", "manipulation"), ("dual-ur5e-box-v1", "manipulation"))
ARM_CONFIGS = (("cntfields", "C-NTFields (its committed checkpoint)"),
               ("cntfields-oracle[clearance_target=0.08]", "the same loop on the free manifold's graph geodesic"),
               ("cntfields-oracle[graph=labels]", "the same loop on the speed labels' own least-time path"),
               ("euclid-tangent", "the same loop with no field"), ("cbirrt", "CBiRRT"))
DIAGNOSTIC = REPO / "planners" / "cntfields" / "diagnostic.csv"


def cntfields_arms() -> str:
    """README and docs/paper.md: where C-NTFields fails on the arms, and why, from the published
    test rows and the planning-rule diagnostic (``benchmarks/cntfields_diagnostic.py``)."""
    diagnostic = pd.read_csv(DIAGNOSTIC) if DIAGNOSTIC.exists() else pd.DataFrame(columns=["scenario", "outcome"])
    lines = ["| test queries | " + " | ".join(f"`{sid}`" for sid, _ in ARM_TASKS) + " |",
             "|---" * (len(ARM_TASKS) + 1) + "|"]
    cells = []
    for sid, _ in ARM_TASKS:
        rows = diagnostic[diagnostic["scenario"] == sid]
        cells.append(f"{int((rows['outcome'] == 'success').sum())}/{len(rows)}" if len(rows) else "–")
    lines.append("| the loop on a field known to be right (diagnostic) | " + " | ".join(cells) + " |")
    summaries = {suite: _summary(suite) for suite in {suite for _, suite in ARM_TASKS}}
    for cfg, label in ARM_CONFIGS:
        row = []
        for sid, suite in ARM_TASKS:
            summary = summaries[suite]
            match = summary[(summary["scenario"] == sid) & (summary["config"] == cfg) & ~summary["group"].str.startswith("hard-")]
            row.append(f"{int(match['n_success'].iloc[0])}/{int(match['n'].iloc[0])}" if len(match) else "–")
        lines.append(f"| {label}: `{cfg}` | " + " | ".join(row) + " |")
    return ("C-NTFields on the arms with obstacles (successes / attempts on the test queries). The first row "
            "plans each query with the unchanged eq. 14 loop and settings on the travel time along a "
            "certified clearance path of that very query (a diagnostic, not a planner): where it plans, the "
            "planning rule is sound and a failing learned field is wrong. The oracle rows plan with the same "
            "loop on computed fields; the labels' row shows what a network that fitted the speed labels "
            "perfectly would do. The measured causes are in `planners/cntfields/RESULTS.md` (round 4).\n\n"
            + "\n".join(lines) + "\n")


#: Fewer attempts per (scenario, planner) cell than this make a success rate a spot check.
READABLE_ATTEMPTS = 20


def _span(counts: pd.Series) -> str:
    return f"{counts.min()}" if counts.min() == counts.max() else f"{counts.min()}–{counts.max()}"


def imacs_scaling_notes() -> str:
    """README: what the IMACS and scaling suites' published rows can carry — attempts per cell,
    the null baseline's rate, and per dial the largest dimension each planner solves at >= 50 %
    with its growth exponent's interval (``report/scaling_exponents.csv``)."""
    lines, thin = [], False
    for suite in ("imacs", "scaling"):
        runs = pd.read_csv(RESULTS / suite / "runs.csv")
        runs = runs[runs["split"] == "test"]
        cells = runs.groupby(["scenario", "config"]).size()
        queries = runs.groupby("scenario")["query_id"].nunique()
        null = runs[runs["planner"] == "euclid-tangent"]
        budgets = "/".join(f"{b:g}" for b in sorted(runs["budget_s"].unique()))
        thin |= cells.min() < READABLE_ATTEMPTS
        lines.append(f"- `{suite}`: {len(queries)} scenarios, {_span(queries)} test queries each, "
                     f"{_span(cells)} attempts per (scenario, planner) cell at {budgets} s per query; "
                     f"`euclid-tangent`, the straight-chord null baseline, solves {int((null['status'] == 'success').sum())}"
                     f"/{len(null)}.")
    if thin:
        lines.append(f"- With fewer than {READABLE_ATTEMPTS} attempts in some cells these rows are spot checks: a "
                     "rate moves by a whole query's luck, and the growth exponents are not to be read.")
    else:
        fits = pd.read_csv(RESULTS / "scaling" / "report" / "scaling_exponents.csv")
        for series, rows in fits.groupby("series", sort=False):
            parts = []
            for r in rows.to_dict("records"):
                largest = "none" if pd.isna(r["largest_dim_50"]) else f"{int(r['largest_dim_50'])}"
                k = "" if pd.isna(r["exponent"]) else (f", time ∝ dim^{r['exponent']:.1f} [{r['ci_low']:.1f}, "
                                                         f"{r['ci_high']:.1f}]" if not pd.isna(r["ci_low"]) else "")
                parts.append(f"`{r['config']}` {largest}{k}")
            lines.append(f"- `{series}`, the largest ambient dimension solved at ≥ 50 % (95 % bootstrap interval of "
                         "the exponent): " + "; ".join(parts) + ".")
    return "What the IMACS and scaling results can carry:\n\n" + "\n".join(lines) + "\n"


BLOCKS = {
    "paper-summary": paper_summary,
    "paper-tables": paper_tables,
    "manipulation-table": lambda: suite_table("manipulation"),
    "imacs-table": lambda: suite_table("imacs"),
    "scaling-table": lambda: suite_table("scaling"),
    "cntfields-arms": cntfields_arms,
    "imacs-scaling-notes": imacs_scaling_notes,
}


def documents() -> list[Path]:
    return [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]


def regenerate(text: str, where: str) -> str:
    def fill(m: re.Match) -> str:
        if m["name"] not in BLOCKS:
            raise SystemExit(f"{where}: no generator for block {m['name']!r} (known: {', '.join(BLOCKS)})")
        return m.group(1) + BLOCKS[m["name"]]() + m.group(4)
    return BLOCK.sub(fill, text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only say which blocks are out of date")
    args = ap.parse_args()
    stale = []
    for path in documents():
        text = path.read_text()
        new = regenerate(text, path.name)
        if new != text:
            stale.append(path.relative_to(REPO).as_posix())
            if not args.check:
                path.write_text(new)
    if args.check and stale:
        print(f"out of date: {', '.join(stale)}; run `python scripts/readme_tables.py`", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
