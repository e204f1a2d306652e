"""Bad inputs a user meets first: parameters of the wrong type, numbers that are not numbers of
the right kind, paths that are not what the command needs, and resuming into someone else's
results. Each is one line naming the field or path and the fix, exit 2, and nothing written."""
import json

import pytest

from cmpbench.suite import parse_suite
from cmpbench.types import CmpbenchError
from test_cli import one_line_error, run_cli

SPHERE = "name: x\nscenarios: [sphere-v1]\n"


@pytest.mark.parametrize("planners, expected", [
    ("[{id: great-circle, params: {step: fast}}]",
     "suite field planners[0].params.step: planner 'great-circle' takes a number (float) for 'step', got 'fast'"),
    ("[{id: great-circle, params: {n_via: 2.5}}]", "planners[0].params.n_via: planner 'great-circle' takes a whole"),
    ("[{id: great-circle, params: {step: true}}]", "planners[0].params.step: planner 'great-circle' takes a number"),
    ("[{id: great-circle, grid: {step: [0.02, '0.05']}}]", "planners[0].grid.step[1]: planner 'great-circle' takes"),
    ("[{id: cbirrt, params: {lazy: 1}}]", "planners[0].params.lazy: planner 'cbirrt' takes true or false"),
    ("[{id: cbirrt, params: {sequence: 3}}]", "planners[0].params.sequence: planner 'cbirrt' takes a string"),
    ("[{id: straight-projection, params: {step: [1]}}]", "planners[0].params.step: planner 'straight-projection'"),
])
def test_a_parameter_of_the_wrong_type_is_one_line_before_anything_runs(tmp_path, capsys, planners, expected):
    suite_file = tmp_path / "s.yaml"
    suite_file.write_text(SPHERE + f"planners: {planners}\n")
    code, _, err = run_cli(capsys, "run", suite_file, "--out", tmp_path / "o")
    one_line_error(code, err, expected)
    assert not (tmp_path / "o").exists()


def test_parameters_of_the_right_type_are_accepted():
    s = parse_suite({"scenarios": ["sphere-v1"], "planners": [
        {"id": "great-circle", "params": {"step": 1, "n_via": 10}},          # an int where a float is expected
        {"id": "straight-projection", "params": {"step": None}},             # None where the default is None
        {"id": "cbirrt", "params": {"lazy": False, "step": 0.1, "sequence": "stages"}}]})
    assert len(s.shards) == 3


def test_a_parameter_given_on_the_command_line_is_checked_too(tmp_path, capsys):
    code, _, err = run_cli(capsys, "run", "--scenario", "sphere-v1", "--planner", "great-circle[step=fast]",
                           "--out", tmp_path / "o")
    one_line_error(code, err, "--planner 'great-circle[step=fast]': planner 'great-circle' takes a number (float)")
    assert "suite field" not in err and not (tmp_path / "o").exists()


@pytest.mark.parametrize("content, expected", [
    (SPHERE + "budget_s: .inf\nplanners: [great-circle]\n", "suite field budget_s: expected a finite number > 0, got inf"),
    (SPHERE + "budget_s: .nan\nplanners: [great-circle]\n", "suite field budget_s: expected a finite number > 0"),
    (SPHERE + "repetitions: 1.5\nplanners: [great-circle]\n", "suite field repetitions: expected a whole number > 0, got 1.5"),
    (SPHERE + "max_iterations: 10.5\nplanners: [great-circle]\n", "suite field max_iterations: expected a whole number"),
    (SPHERE + "threads: 1.5\nplanners: [great-circle]\n", "suite field threads: expected a whole number > 0"),
    (SPHERE + "max_queries: 2.5\nplanners: [great-circle]\n", "suite field max_queries: expected a whole number > 0"),
    (SPHERE + "base_seed: -1\nplanners: [great-circle]\n", "suite field base_seed: expected a whole number >= 0"),
    (SPHERE + "setup_timeout_s: .inf\nplanners: [great-circle]\n", "suite field setup_timeout_s: expected a finite"),
    (SPHERE + "planners: [{id: great-circle, repetitions: 2.5}]\n", "planners[0].repetitions: expected a whole number"),
    (SPHERE + "planners: [{id: great-circle, budget_s: .inf}]\n", "planners[0].budget_s: expected a finite number"),
    (SPHERE + "planners: [{id: great-circle, max_iterations: '9'}]\n", "planners[0].max_iterations: expected a whole"),
    ("name: x\ngroups: [{name: g, max_queries: 0.5, scenarios: [sphere-v1], planners: [great-circle]}]\n",
     "suite field groups[0].max_queries: expected a whole number > 0, got 0.5"),
])
def test_numbers_are_checked_wherever_they_appear(tmp_path, capsys, content, expected):
    suite_file = tmp_path / "s.yaml"
    suite_file.write_text(content)
    code, _, err = run_cli(capsys, "run", suite_file, "--out", tmp_path / "o")
    one_line_error(code, err, expected)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("flag, value", [("--budget", "inf"), ("--budget", "nan")])
def test_a_non_finite_budget_on_the_command_line_is_refused(tmp_path, capsys, flag, value):
    code, _, err = run_cli(capsys, "run", "smoke", flag, value, "--out", tmp_path / "o")
    one_line_error(code, err, f"{flag} must be a finite number > 0, got {value}")
    assert not (tmp_path / "o").exists()


def test_a_directory_given_as_the_suite_file(tmp_path, capsys):
    code, _, err = run_cli(capsys, "run", tmp_path, "--out", tmp_path / "o")
    one_line_error(code, err, f"suite file {tmp_path} is a directory; give a suite .yaml file")
    assert not (tmp_path / "o").exists()


def test_a_suite_file_that_is_not_text(tmp_path, capsys):
    (tmp_path / "s.yaml").write_bytes(b"\xff\xfe\x00binary")
    code, _, err = run_cli(capsys, "run", tmp_path / "s.yaml", "--out", tmp_path / "o")
    one_line_error(code, err, f"suite file {tmp_path / 's.yaml'} is not a text file")


RUN = ("run", "--scenario", "sphere-v1", "--planner", "great-circle", "--queries", "test-0:2")


def test_an_out_that_is_an_existing_file(tmp_path, capsys):
    (tmp_path / "f").write_text("mine")
    code, _, err = run_cli(capsys, *RUN, "--out", tmp_path / "f")
    one_line_error(code, err, f"--out {tmp_path / 'f'} is a file, not a directory; give a directory")
    assert (tmp_path / "f").read_text() == "mine"


def test_an_out_that_cannot_be_written(tmp_path, capsys):
    (tmp_path / "f").write_text("mine")
    code, _, err = run_cli(capsys, *RUN, "--out", tmp_path / "f" / "sub")
    one_line_error(code, err, f"--out {tmp_path / 'f' / 'sub'} cannot be created: {tmp_path / 'f'} is a file")
    assert (tmp_path / "f").read_text() == "mine"


@pytest.fixture()
def finished(tmp_path, capsys):
    out = tmp_path / "done"
    code, _, err = run_cli(capsys, *RUN, "--out", out)
    assert code == 0, err
    return out


def _snapshot(out):
    return {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.is_file()}


def test_resume_refuses_a_directory_of_another_suite(finished, capsys):
    before = _snapshot(finished)
    code, _, err = run_cli(capsys, "run", "smoke", "--queries", "test-0:2", "--out", finished, "--resume")
    one_line_error(code, err, f"{finished} holds rows of suite 'sphere-v1', not 'smoke'; give another --out")
    assert _snapshot(finished) == before


def test_resume_refuses_a_configuration_that_changed(finished, capsys):
    before = _snapshot(finished)
    code, _, err = run_cli(capsys, *RUN, "--budget", "3", "--out", finished, "--resume")
    one_line_error(code, err, f"rows of 'great-circle' in {finished} were planned with budget_s 10.0, "
                              "this suite gives 3.0; give another --out")
    assert _snapshot(finished) == before


def test_resume_may_add_queries_and_planners_to_the_same_suite(finished, capsys):
    code, out, err = run_cli(capsys, "run", "--scenario", "sphere-v1", "--planner", "great-circle",
                             "--queries", "test-0:3", "--out", finished, "--resume")
    assert code == 0 and "1 rows ->" in out, err


@pytest.mark.parametrize("header", [b"a,b\n1,2\n", b"config,scenario\nx,y\n"])
def test_resume_refuses_a_runs_csv_that_cmpbench_did_not_write(tmp_path, capsys, header):
    (tmp_path / "runs.csv").write_bytes(header)
    code, _, err = run_cli(capsys, *RUN, "--out", tmp_path, "--resume")
    one_line_error(code, err, f"{tmp_path / 'runs.csv'} is not a cmpbench results file (no column 'suite'")
    assert (tmp_path / "runs.csv").read_bytes() == header and sorted(p.name for p in tmp_path.iterdir()) == ["runs.csv"]


def test_resume_refuses_a_manifest_of_another_suite_even_without_rows(tmp_path, capsys):
    (tmp_path / "manifest.json").write_text(json.dumps({"batches": [{"suite_name": "paper", "suite": {}}]}))
    code, _, err = run_cli(capsys, *RUN, "--out", tmp_path, "--resume")
    one_line_error(code, err, f"{tmp_path} holds rows of suite 'paper', not 'sphere-v1'")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["manifest.json"]


@pytest.mark.parametrize("command", [["report"], ["validate"], ["export"], ["compare", "_", "a", "b"]])
def test_readers_given_a_file_or_a_missing_directory(tmp_path, capsys, command):
    (tmp_path / "f").write_text("x")
    argv = [*command[:1], tmp_path / "f", *command[2:]]
    code, _, err = run_cli(capsys, *argv)
    one_line_error(code, err, f"{tmp_path / 'f'} is a file, not a results directory; give the directory that holds "
                              "runs.csv")
    argv[1] = tmp_path / "missing"
    code, _, err = run_cli(capsys, *argv)
    one_line_error(code, err, f"no results directory {tmp_path / 'missing'}; run `cmpbench run SUITE --out")
    assert not (tmp_path / "missing").exists()


def test_report_into_a_directory_whose_report_is_a_file(finished, capsys):
    (finished / "report").write_text("mine")
    code, _, err = run_cli(capsys, "report", finished)
    one_line_error(code, err, f"{finished / 'report'} is a file, not a directory")
    assert (finished / "report").read_text() == "mine"


def test_export_to_a_db_that_cannot_be_written(finished, capsys, tmp_path):
    (tmp_path / "f").write_text("x")
    code, _, err = run_cli(capsys, "export", finished, "--db", tmp_path / "f" / "x.db")
    one_line_error(code, err, f"--db {tmp_path / 'f' / 'x.db'} cannot be created: {tmp_path / 'f'} is a file")
    code, _, err = run_cli(capsys, "export", finished, "--db", tmp_path)
    one_line_error(code, err, f"--db {tmp_path} is a directory; give a file path")


def test_train_to_an_out_that_cannot_be_written(tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    code, _, err = run_cli(capsys, "train", "cntfields", "--scenario", "sphere-v1", "--preset", "tiny",
                           "--out", tmp_path / "f" / "c.pt")
    one_line_error(code, err, f"--out {tmp_path / 'f' / 'c.pt'} cannot be created: {tmp_path / 'f'} is a file")


def test_make_planner_checks_parameter_types_too():
    from cmpbench.registry import make_planner

    with pytest.raises(CmpbenchError, match="bad parameters for planner 'great-circle': planner 'great-circle' takes a "
                                            r"number \(float\) for 'step', got 'fast'"):
        make_planner("great-circle", step="fast")
    assert make_planner("great-circle", step=1).step == 1
    with pytest.raises(CmpbenchError, match="planner 'great-circle' has no parameter 'stpe'; it accepts: chunk, n_via"):
        make_planner("great-circle", stpe=1)


def test_export_of_a_directory_whose_manifest_is_not_cmpbench_s(finished, capsys):
    (finished / "manifest.json").write_text("{not json")
    code, _, err = run_cli(capsys, "export", finished)
    one_line_error(code, err, f"{finished / 'manifest.json'} is not a cmpbench manifest")
    assert not (finished / "benchmark.db").exists()


def test_the_registry_checks_parameters_without_importing_the_suite_parser():
    """The parameter check has one home (cmpbench.params), which the registry and the suite
    parser both import: no registry <-> suite import circle."""
    import subprocess
    import sys

    code = ("import sys, cmpbench.registry as r; r.make_planner('great-circle', step=0.1); "
            "print(sorted(m for m in ('cmpbench.suite', 'cmpbench.params') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "['cmpbench.params']"
