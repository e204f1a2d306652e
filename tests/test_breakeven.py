"""Break-even arithmetic: cost / time saved, against the fastest classical planner that is at
least as successful."""
import pytest

from cmpbench.report.breakeven import break_even, paper

CLASSICAL = [("slow-sure", 100.0, 5.0), ("fast-good", 95.0, 3.0), ("fastest-weak", 80.0, 1.5)]


def test_break_even_is_cost_over_the_time_saved_against_the_fastest_as_successful_classical():
    r = break_even(100.0, 1.0, 90.0, CLASSICAL)
    assert (r["comparator"], r["saved_s"]) == ("fast-good", 2.0)
    assert r["break_even"] == pytest.approx(50.0)
    assert break_even(100.0, 1.0, 96.0, CLASSICAL)["break_even"] == pytest.approx(25.0)   # only slow-sure qualifies


def test_never_when_not_faster_or_solving_nothing_and_empty_when_nothing_is_as_successful():
    assert break_even(100.0, 4.0, 90.0, CLASSICAL)["break_even"] == "never"
    assert break_even(100.0, float("nan"), 0.0, CLASSICAL)["break_even"] == "never"
    r = break_even(100.0, 1.0, 100.0, CLASSICAL[1:])
    assert (r["break_even"], r["note"]) == ("", "more successful than every classical planner")


def test_the_papers_geometric_break_even_from_its_tables():
    rows = {(r["planner"], r["scenario"]): r for r in paper()}
    cntf = rows[("C-NTFields", "geometric-v1")]       # (3 + 9000) s / (1.59 - 0.09) s against CBiRRT
    assert cntf["comparator"] == "CBiRRT"
    assert cntf["break_even"] == pytest.approx(9003 / 1.5)
    assert rows[("C-NTFields", "bunny-v1")]["break_even"] == "never"   # HM is faster (0.05 s < 0.06 s)
