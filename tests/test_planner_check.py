"""`cmpbench check planner`: every path judged, a hard timeout, beside cbirrt; it fails each broken
planner of issue 32 with the reason on its own line and passes the shipped ones."""
import pytest

from bench_test_planners import register_all
from cmpbench.planner_checks import planner_checks
from test_cli import run_cli

register_all()


def failures(results) -> dict[str, str]:
    return {r.name: r.problem for r in results if r.problem}


@pytest.mark.parametrize("planner_id, scenario, fails, says", [
    ("test-chord", "sphere-v1", {"claimed paths pass the validator", "solves what cbirrt solves"},
     "2 of 2 paths it claims as solutions fail the validator (pole-to-pole: invalid_path: segment 0 of 29"),
    ("test-through-obstacles", "geometric-obstacles-v1", {"claimed paths pass the validator"},
     "paths it claims as solutions fail the validator"),
    ("test-nan", "sphere-v1", {"paths are finite", "claimed paths pass the validator", "solves what cbirrt solves"},
     "contains NaN or inf"),
    ("test-array", "sphere-v1", {"setup() and solve() run"},
     "solve returned numpy.ndarray, not a cmpbench.PlanResult"),
    ("test-gives-up", "sphere-v1", {"solves what cbirrt solves"}, "planner reported no solution: budget exhausted"),
    ("test-unseeded", "sphere-v1", {"seeded determinism"}, "the same query.seed must give the same path"),
])
def test_each_broken_planner_fails_its_checks_with_a_reason(planner_id, scenario, fails, says):
    got = failures(planner_checks(planner_id, scenario, budget_s=2.0))
    assert fails <= set(got) and any(says in p for p in got.values()), got
    if planner_id == "test-array":   # nothing finished: the checks of its paths are not run, and say so
        assert got["paths are finite"] == "not run: setup() and solve() run failed"


def test_a_solve_that_overruns_is_killed_at_the_hard_timeout():
    from bench_test_planners import SleepPlanner

    got = failures(planner_checks(SleepPlanner(on=("test-0",), sleep_s=60.0), "sphere-v1", budget_s=0.5))
    assert "test-0: timeout: killed after the hard timeout of 2.5 s (budget 0.5 s)" in got["solve() keeps its budget"]


def test_the_command_prints_one_line_per_check_and_exits_1_on_a_failure(capsys):
    code, out, _ = run_cli(capsys, "check", "planner", "test-chord", "--budget", "2")
    lines = out.strip().splitlines()
    assert code == 1 and lines[0].startswith("planner 'test-chord' on 'sphere-v1'") and len(lines) == 11
    assert lines[7].startswith("  FAIL  claimed paths pass the validator: ") and lines[-1] == "2 of 9 checks fail"
    code, out, _ = run_cli(capsys, "check", "planner", "great-circle[step=0.05]", "--budget", "2")
    assert code == 0 and out.strip().splitlines()[-1] == "all 9 checks pass"


def test_check_scenario_prints_its_checks_and_refuses_planner_options(capsys):
    code, out, _ = run_cli(capsys, "check", "scenario", "sphere-v1")
    assert code == 0 and out.strip().splitlines()[-1] == "all 10 checks pass"
    code, _, err = run_cli(capsys, "check", "scenario", "sphere-v1", "--budget", "3")
    assert code == 2 and "--budget applies to `cmpbench check planner`" in err
