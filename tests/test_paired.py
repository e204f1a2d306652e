"""Paired statistics on a hand-made table whose answers are known in closed form."""
import math

import pandas as pd
import pytest

from cmpbench.report.paired import compare, mcnemar_exact, wilcoxon_p


def _row(config, qid, status, time_s=math.nan, length=math.nan, rep=0, scenario="sphere-v1"):
    return {"config": config, "planner": config, "params": "{}", "scenario": scenario, "split": "test",
            "query_id": qid, "repetition": rep, "status": status, "time_s": time_s, "length": length}


def hand_made() -> pd.DataFrame:
    rows = []
    for i in range(6):           # both solve q0..q5; A is faster on all six, shorter on q0..q2, equal after
        rows.append(_row("A", f"q{i}", "success", time_s=1.0 + i, length=2.0 if i < 3 else 3.0))
        rows.append(_row("B", f"q{i}", "success", time_s=2.0 * (1.0 + i), length=2.5 if i < 3 else 3.0))
    for i in range(6, 9):        # A only
        rows += [_row("A", f"q{i}", "success", 1.0, 1.0), _row("B", f"q{i}", "no_solution")]
    rows += [_row("A", "q9", "invalid_path"), _row("B", "q9", "success", 1.0, 1.0)]          # B only
    rows += [_row("A", "q10", "no_solution"), _row("B", "q10", "skipped")]                   # not a pair
    rows += [_row("A", "q11", "success", 1.0, 1.0)]                                          # A only ran it
    # B's second repetition of q0 fails: it still solved q0 (1 of 2), time = its successful one's
    rows += [_row("B", "q0", "no_solution", rep=1)]
    return pd.DataFrame(rows)


def test_paired_counts_and_tests_match_the_closed_forms():
    (r,) = compare(hand_made(), "A", "B")
    assert (r["pairs"], r["both_solved"]) == (10, 6)
    assert (r["success_wins"], r["success_ties"], r["success_losses"]) == (3, 6, 1)
    assert r["success_p"] == pytest.approx(10 / 16)          # P(X <= 1 or X >= 3), X ~ Bin(4, 1/2)
    assert (r["time_wins"], r["time_ties"], r["time_losses"]) == (6, 0, 0)
    assert r["time_p"] == pytest.approx(2 / 64)              # exact signed-rank: all six of one sign
    assert r["time_median_ratio"] == pytest.approx(0.5)
    assert (r["length_wins"], r["length_ties"], r["length_losses"]) == (3, 3, 0)
    assert r["length_p"] == pytest.approx(2 / 8)             # the three non-zero differences, one sign
    assert r["length_median_ratio"] == pytest.approx((0.8 + 1.0) / 2)


def test_the_tests_are_symmetric_and_neutral_without_evidence():
    assert mcnemar_exact(0, 0) == 1.0
    assert mcnemar_exact(5, 1) == mcnemar_exact(1, 5)
    assert wilcoxon_p([1.0, 2.0], [1.0, 2.0]) == 1.0
    (r,) = compare(hand_made(), "B", "A")
    assert (r["success_wins"], r["success_losses"], r["time_losses"]) == (1, 3, 6)
