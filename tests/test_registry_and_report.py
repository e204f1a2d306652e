"""Registry ids and "did you mean", and the report's statistics on hand-made rows."""
import math

import pandas as pd
import pytest

from cmpbench.registry import make_scenario
from cmpbench.report.tables import display_table, summarize, to_latex, wilson_interval
from cmpbench.types import CmpbenchError


def test_unknown_scenario_id_suggests_close_ids():
    with pytest.raises(CmpbenchError, match=r"did you mean 'bunny-v1'"):
        make_scenario("buny-v1")


def test_wilson_interval_matches_reference_values():
    lo, hi = wilson_interval(90, 100)
    assert math.isclose(lo, 0.8256, abs_tol=1e-4) and math.isclose(hi, 0.9448, abs_tol=1e-4)
    assert wilson_interval(0, 10)[0] == 0.0 and math.isclose(wilson_interval(10, 10)[1], 1.0)


def _rows(statuses, times):
    return pd.DataFrame({"group": "g", "scenario": "s", "config": "p", "planner": "p", "query_id": [str(i) for i in range(len(statuses))],
                         "repetition": 0, "status": statuses, "time_s": times, "length": [1.0] * len(statuses),
                         "margin": [0.0] * len(statuses), "setup_s": 0.1, "reason": "", "budget_s": 10.0})


def test_failures_stay_in_the_denominator_and_out_of_the_time_average():
    summary = summarize(_rows(["success", "success", "timeout", "crash", "skipped"], [1.0, 3.0, 15.0, None, None]))
    r = summary.iloc[0]
    assert r["n"] == 4 and r["n_success"] == 2 and r["success_rate_pct"] == 50.0 and r["n_excluded"] == 1
    assert r["time_s_mean"] == 2.0 and r["failed_time_s_median"] == 15.0


def test_latex_is_booktabs_and_escaped():
    tex = to_latex(display_table(summarize(_rows(["success"], [0.5]))), caption="a_b 50%")
    assert r"\toprule" in tex and r"\bottomrule" in tex and r"a\_b 50\%" in tex and r"$\pm$" in tex


def test_cli_list_shows_every_builtin_scenario_and_planner():
    import subprocess
    import sys

    from cmpbench.registry import planners, scenarios

    done = subprocess.run([sys.executable, "-m", "cmpbench", "list"], capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr
    for id in scenarios.ids() + [p for p in planners.ids() if not p.startswith("test-")]:
        assert f"  {id} " in done.stdout and "cannot import" not in done.stdout, id
    lines = done.stdout.splitlines()          # only its list: no banner of a library it imports, anywhere
    assert all(line in ("scenarios:", "planners:") or line.startswith("  ") for line in lines), lines[:3]
    assert "build time" not in done.stdout + done.stderr, done.stderr     # pybullet's banner, from its C code


def test_paper_comparison_names_ompl_rows_by_space_and_edge_check():
    """OMPL run with certified edges stands in its own row, so a reader sees the effect."""
    import json

    from cmpbench.report.paper import comparison

    rows = pd.concat([_rows(["success"], [1.0]).assign(planner=pid, config=cfg, params=json.dumps(params),
                                                         scenario="cup-v1", split="test")
                      for pid, cfg, params in [
                          ("ompl-rrtconnect", "ompl-rrtconnect[space=projected]", {"space": "projected"}),
                          ("ompl-rrtconnect", "ompl-rrtconnect[motion_validator=certified,space=projected]",
                           {"space": "projected", "motion_validator": "certified"})]], ignore_index=True)
    table = comparison(rows)
    by_label = dict(zip(table["ours config"], table["planner"]))
    assert by_label["ompl-rrtconnect[space=projected]"] == "OMPL projected RRT-Connect"
    assert by_label["ompl-rrtconnect[motion_validator=certified,space=projected]"] == \
        "OMPL projected RRT-Connect (certified edges)"
