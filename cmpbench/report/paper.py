"""Side-by-side with the paper: its reported values, ours, and the ratio ours / paper.

The mapping from our scenario ids and planner configurations to the paper's row names is
explicit below; a paper row with no matching rows of ours is listed with the reason, never
silently left out. For the geometric tables the paper used one start/goal pair (our query
``paper-0``), so those rows are compared on ``paper-0`` alone and, separately, on all test queries.
"""
from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

import cmpbench.planners
from cmpbench.report.tables import (QUERY_FLAG, QUERY_FLAG_NOTE, pm, sig, summarize, tex_fragment, to_latex,
                                    to_markdown)

DATA = Path(__file__).resolve().parent.parent / "data"
SCENARIOS = {"bunny": "bunny-v1", "geometric-no-obstacles": "geometric-v1",
             "geometric-obstacles": "geometric-obstacles-v1", "cup": "cup-v1", "door": "door-v1"}
#: Paper planner name → predicate on (planner id, params) of our configurations.
PLANNERS = {
    "C-NTFields": lambda pid, params: pid == "cntfields",
    "P-NTFields": lambda pid, params: pid == "pntfields",
    "HM": lambda pid, params: pid == "heat-method",
    "CBiRRT": lambda pid, params: pid == "cbirrt",
    "CoMPNetX": lambda pid, params: pid == "compnetx",
}
#: Rows of ours that are no paper planner but are compared with a paper row: OMPL's constrained
#: planners, named as what they are, beside the paper's CBiRRT (the closest classical baseline).
ALSO_COMPARED = {
    "CBiRRT": {f"OMPL {space} {name}{edges_label}": (
                   lambda pid, params, space=space, ompl_id=ompl_id, edges=edges: pid == ompl_id
                   and params.get("space", "projected") == space
                   and params.get("motion_validator", "discrete") == edges)
               for ompl_id, name in (("ompl-rrtconnect", "RRT-Connect"), ("ompl-prm", "PRM"))
               for space in ("projected", "atlas", "tangent-bundle")
               # OMPL's own discrete motion check, or every edge proven by the scenario's
               # segment check (the judge's): the rows say which, so a reader sees the effect.
               for edges, edges_label in (("discrete", ""), ("certified", " (certified edges)"))},
}
SINGLE_QUERY = {"geometric-v1", "geometric-obstacles-v1"}
#: What the reader must know to compare a table's numbers with the paper's.
TABLE_NOTES = {
    "bunny": "Our bunny is scaled into [-0.5, 0.5]³ (scenarios/docs/bunny-v1.md); the paper's is larger (its mean path length is "
             "3.68), so absolute lengths and margins are not comparable with the paper's — compare planners "
             "within each column instead.",
    "geometric": "The paper ran one start/goal pair (our `paper-0`); the rows over all test queries add 24 more pairs, "
                 "many of them shorter, so their mean lengths are lower.",
    "manipulator": "Our UR5e cabinet, cup and door are our own construction (scenarios/ur5e/README.md), not the "
                   "paper's scene: lengths (rad) and margins compare in kind, not in value.",
}
#: Where a learned planner's shortfall against the paper is explained (below every table).
SHORTFALL_NOTE = ("Where C-NTFields or P-NTFields fall short of the paper, planners/cntfields/RESULTS.md gives the "
                  "reasons found (what the same planning rule does on a field known to be right, on the oracle "
                  "field and on the speed labels' own optimum; training scale against the paper's GPU training) "
                  "and failures.md counts each failure's kind.")


def paper_tables() -> pd.DataFrame:
    return pd.read_csv(DATA / "paper_tables.csv")


def paper_costs() -> pd.DataFrame:
    return pd.read_csv(DATA / "paper_costs.csv")


def _fmt(v: float, digits: int = 2) -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"


def _ratio(ours: float, theirs: float) -> str:
    if any(isinstance(x, float) and math.isnan(x) for x in (ours, theirs)) or not theirs:
        return "–"
    return f"{sig(ours / theirs, 2)}×"


def comparison(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per paper row (and per query subset), ours beside the paper's: on the test split
    only (the paper's queries; a ``hard`` split is reported in its own tables)."""
    import json

    runs = runs[runs["split"] == "test"]
    params = runs["params"].fillna("{}").map(json.loads)
    out = []
    for p in paper_tables().to_dict("records"):
        sid = SCENARIOS[p["scenario"]]
        for label, match in [(p["planner"], PLANNERS[p["planner"]]), *ALSO_COMPARED.get(p["planner"], {}).items()]:
            mask = (runs["scenario"] == sid) & pd.Series([match(pid, pr) for pid, pr in zip(runs["planner"], params)],
                                                         index=runs.index, dtype=bool)
            if label != p["planner"] and not mask.any():
                continue   # an extra configuration that this run did not include
            out += _rows_for(p, sid, label, mask, runs)
    return _flag_query_sets(pd.DataFrame(out))


def _rows_for(p: dict, sid: str, label: str, mask: pd.Series, runs: pd.DataFrame) -> list[dict]:
    """Our rows under paper row ``p`` for the configurations in ``mask``, labelled ``label``
    (the paper's planner name, or what an extra configuration is)."""
    out = []
    subsets = [("all test queries", mask)]
    if sid in SINGLE_QUERY:
        subsets.insert(0, ("paper-0 (the paper's query)", mask & (runs["query_id"] == "paper-0")))
    for subset, m in subsets:
        rec = {"table": p["table"], "scenario": sid, "planner": label, "queries": subset,
               "paper time (s)": f"{p['time_mean_s']:.2f} ± {p['time_std_s']:.2f}",
               "paper length": f"{p['length_mean']:.2f} ± {p['length_std']:.2f}",
               "paper margin": f"{p['margin_mean']:.2f} ± {p['margin_std']:.2f}",
               "paper sr (%)": f"{p['success_rate_pct']:.0f}"}
        if not m.any():
            out.append({**rec, "ours config": "–", "ours time (s)": "–", "ours length": "–", "ours margin": "–",
                        "ours sr (%)": "–", "n": 0, "time ratio": "–", "length ratio": "–",
                        "note": f"no rows of ours for {p['planner']} on {sid} in these results"})
            continue
        for s in summarize(runs[m]).to_dict("records"):
            out.append({**rec, "ours config": s["config"],
                        "ours time (s)": pm(s["time_s_mean"], s["time_s_std"]),
                        "ours length": pm(s["length_mean"], s["length_std"]),
                        "ours margin": pm(s["margin_mean"], s["margin_std"]),
                        "ours sr (%)": f"{_fmt(s['success_rate_pct'], 0)} [{_fmt(s['sr_ci_low_pct'], 0)}, "
                                       f"{_fmt(s['sr_ci_high_pct'], 0)}]",
                        "n": s["n"], "_queries": s["n_queries"],
                        "time ratio": _ratio(s["time_s_mean"], p["time_mean_s"]),
                        "length ratio": _ratio(s["length_mean"], p["length_mean"]),
                        "note": _verdict(s, p) + ("" if label == p["planner"] else
                                                  f"; not a paper planner: beside the paper's {p['planner']}")})
    return out


def _flag_query_sets(table: pd.DataFrame) -> pd.DataFrame:
    """``n`` gets the † of :data:`QUERY_FLAG_NOTE` where a row of ours ran on fewer queries than
    another row of the same table, scenario and query subset."""
    if "_queries" not in table:
        return table
    most = table.groupby(["table", "scenario", "queries"])["_queries"].transform("max")
    fewer = table["_queries"].notna() & (table["_queries"] < most)
    table["n"] = [f"{n} {QUERY_FLAG}" if f else n for n, f in zip(table["n"], fewer)]
    return table.drop(columns="_queries")


def _verdict(ours: dict, paper: dict) -> str:
    """Plain words on where we agree with the paper and where we fall short."""
    notes = []
    sr = ours["success_rate_pct"]
    if not math.isnan(sr):
        if sr + 1e-9 < paper["success_rate_pct"]:
            notes.append(f"success below the paper's ({sr:.0f} % < {paper['success_rate_pct']:.0f} %)")
        else:
            notes.append("success ≥ paper")
    t = ours["time_s_mean"]
    if not math.isnan(t):
        notes.append("faster than paper" if t <= paper["time_mean_s"] else "slower than paper")
    return "; ".join(notes)


def write_paper_comparison(runs: pd.DataFrame, out: Path, costs: pd.DataFrame | None = None) -> list[Path]:
    table = comparison(runs)
    files = [out / "paper_comparison.csv", out / "paper_comparison.md", out / "paper_comparison.tex"]
    table.to_csv(files[0], index=False)
    md = ["# Ours beside the paper", "",
          "Paper: C-NTFields (Ni & Qureshi), measured on an RTX 3090 GPU. Ours: the machine in `manifest.json`. "
          "Ratios are ours / paper; time and length over successful runs.", "", SHORTFALL_NOTE, ""]
    tex = []
    for name, g in table.groupby("table", sort=False):
        md += [f"## {name}", ""] + ([TABLE_NOTES[name], ""] if name in TABLE_NOTES else [])
        flagged = g["n"].astype(str).str.contains(QUERY_FLAG).any()
        md += [to_markdown(g.drop(columns=["table"])), ""] + ([QUERY_FLAG_NOTE, ""] if flagged else [])
        # Rows named by our configuration under "scenario: queries", the paper's planner beside it.
        shown = g.assign(scenario=g["scenario"] + ": " + g["queries"]).rename(columns={"planner": "paper planner"})
        shown = shown[["scenario", "ours config", "paper planner",
                       *(c for c in shown.columns if c not in ("scenario", "ours config", "paper planner", "queries",
                                                               "table", "paper margin", "ours margin"))]]
        tex.append(to_latex(shown, caption=f"{name}: ours vs. the paper", label=f"tab:paper-{name}",
                            note=" ".join(filter(None, [TABLE_NOTES.get(name, ""), QUERY_FLAG_NOTE if flagged else ""]))))
    if costs is not None and len(costs):
        md += ["## Data generation and training time", "", to_markdown(costs), ""]
        tex.append(to_latex(costs, caption="Data generation and training time: ours vs. the paper",
                            label="tab:paper-costs", group_column="planner"))
        files.append(out / "costs.csv")
        costs.to_csv(files[-1], index=False)
    files[1].write_text("\n".join(md))
    files[2].write_text(tex_fragment(tex))
    return files


#: The committed checkpoints (package data of cmpbench.planners; as provenance.CHECKPOINT_ROOT).
CHECKPOINTS = Path(cmpbench.planners.__file__).resolve().parent / "checkpoints"
PAPER_NAME = {"cntfields": "C-NTFields", "pntfields": "P-NTFields", "compnetx": "CoMPNetX"}
SCENARIO_GROUP = {"bunny-v1": "bunny", "geometric-v1": "geometric", "geometric-obstacles-v1": "geometric",
                  "cup-v1": "manipulator", "door-v1": "manipulator"}


def _find(meta, key: str):
    """The first value stored under ``key`` anywhere in a nested checkpoint metadata dict."""
    if isinstance(meta, dict):
        if key in meta and isinstance(meta[key], (int, float)):
            return float(meta[key])
        for v in meta.values():
            found = _find(v, key)
            if found is not None:
                return found
    return None


def training_costs(checkpoints: Path = CHECKPOINTS) -> pd.DataFrame:
    """Data-generation and training seconds recorded in each committed checkpoint's metadata,
    beside the paper's (which are per scenario group)."""
    import json

    paper = {(r["planner"], r["scenario_group"]): r for r in paper_costs().to_dict("records")}
    rows = []
    for meta_file in sorted(checkpoints.glob("*/*.json")):
        planner, scenario = meta_file.parent.name, meta_file.stem
        meta = json.loads(meta_file.read_text())
        data_s = _find(meta, "data_generation_s")
        data_s = _find(meta.get("expert", {}), "generation_s") if data_s is None else data_s  # compnetx: expert data
        train_s = _find(meta, "training_s")
        ref = paper.get((PAPER_NAME.get(planner, planner), SCENARIO_GROUP.get(scenario, "")), {})
        rows.append({"planner": planner, "scenario": scenario, "ours data generation (s)": _fmt(data_s, 1),
                     "ours training (s)": _fmt(train_s, 0),
                     "paper data generation (s)": _fmt(ref.get("data_generation_s", math.nan), 0),
                     "paper training (s)": _fmt(ref.get("training_s", math.nan), 0),
                     "training ratio": _ratio(train_s if train_s is not None else math.nan,
                                              float(ref.get("training_s", math.nan)))})
    return pd.DataFrame(rows)
