"""The command line as a researcher meets it: runs without a suite file, shipped suite names,
overrides, the default output folder, readers of unfinished results, one-line errors."""
import csv
import json
from pathlib import Path

import pytest

from cmpbench.cli import main
from cmpbench.results import read_runs

REPO = Path(__file__).resolve().parent.parent


def run_cli(capsys, *argv):
    """``cmpbench ARGV`` in this process: (exit code, stdout, stderr)."""
    try:
        main(list(map(str, argv)))
        code = 0
    except SystemExit as exit:
        code = exit.code
    out, err = capsys.readouterr()
    return code, out, err


def rows(out):
    with open(Path(out) / "runs.csv", newline="") as f:
        return list(csv.DictReader(f))


def one_line_error(code, err, expected):
    lines = [line for line in err.strip().splitlines() if line.startswith("cmpbench: error")]
    assert code == 2 and len(lines) == 1 and len(err.strip().splitlines()) == 1 and expected in lines[0], err


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A small finished results directory (3 queries, one planner)."""
    out = tmp_path_factory.mktemp("finished")
    main(["run", "--scenario", "sphere-v1", "--planner", "great-circle", "--queries", "test-0:3", "--out", str(out),
          "--resume"])
    return out


def test_a_run_without_a_suite_file_takes_inline_params_grids_budget_repetitions_and_queries(tmp_path, capsys):
    code, out, err = run_cli(capsys, "run", "--scenario", "sphere-v1", "--planner", "great-circle",
                             "--planner", "straight-projection[step=[0.02,0.05]]", "--budget", 4, "--repetitions", 2,
                             "--queries", "test-0:2", "--out", tmp_path / "o")
    got = rows(tmp_path / "o") if code == 0 else []
    assert code == 0, err
    assert {r["config"] for r in got} == {"great-circle", "straight-projection[step=0.02]",
                                          "straight-projection[step=0.05]"}
    assert len(got) == 3 * 2 * 2 and {r["query_id"] for r in got} == {"test-0", "test-1"}
    assert {r["budget_s"] for r in got} == {"4.0"} and {r["repetition"] for r in got} == {"0", "1"}
    assert "12 rows ->" in out


def test_query_selection_by_id_list_and_by_slice(tmp_path, capsys):
    code, _, err = run_cli(capsys, "run", "--scenario", "sphere-v1", "--planner", "great-circle",
                           "--queries", "pole-to-pole,test-4,0:1", "--out", tmp_path / "o")
    assert code == 0, err
    assert [r["query_id"] for r in rows(tmp_path / "o")] == ["pole-to-pole", "test-4"]


def test_a_shipped_suite_by_name_writes_under_build_by_default_and_takes_overrides(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(capsys, "run", "smoke", "--budget", 3, "--repetitions", 1, "--queries", "test-0:2")
    assert code == 0, err
    got = rows(tmp_path / "build" / "smoke")
    assert len(got) == 4 and {r["budget_s"] for r in got} == {"3.0"} and {r["repetition"] for r in got} == {"0"}
    assert not (tmp_path / "results").exists()
    assert "-> build/smoke/runs.csv" in out


def test_the_paper_suite_is_found_by_name():
    from cmpbench.suite import load_suite

    assert load_suite("paper").name == "paper"


@pytest.mark.parametrize("argv, expected", [
    (["--planner", "great-circle", "--jobs", "-1"], "--jobs must be a whole number ≥ 1, got -1"),
    (["--planner", "great-circle", "--device", "tpu"], "--device: unknown device 'tpu'"),
    (["--planner", "great-circle[stp=0.1]"], "planner 'great-circle' has no parameter 'stp'; it accepts: chunk, n_via, step"),
    (["--planner", "great-circel"], "--planner 'great-circel': unknown planner id 'great-circel'; did you mean"),
    (["--planner", "great-circle", "--scenario", "sphere-v2"], "--scenario 'sphere-v2': unknown scenario id"),
    (["--planner", "great-circle", "--queries", "test-900:901"], "'test-900:901' matches no query"),
    (["--planner", "great-circle", "--budget", "-1"], "--budget must be a finite number > 0, got -1.0"),
])
def test_bad_command_lines_exit_2_with_one_line_before_anything_is_written(tmp_path, capsys, argv, expected):
    code, _, err = run_cli(capsys, "run", "--scenario", "sphere-v1", *argv, "--out", tmp_path / "o")
    one_line_error(code, err, expected)
    assert not (tmp_path / "o").exists()


def test_a_suite_name_that_does_not_exist_lists_the_shipped_ones(capsys):
    from cmpbench.suite import SUITE_DIR

    code, _, err = run_cli(capsys, "run", "papr")
    shipped = ", ".join(sorted(p.stem for p in SUITE_DIR.glob("*.yaml")))
    assert {"paper", "smoke"} <= set(shipped.split(", "))
    one_line_error(code, err, f"no shipped suite of that name (shipped: {shipped})")


@pytest.mark.parametrize("content", [None, b"", b"suite,group,config\n"])
@pytest.mark.parametrize("command", ["report", "validate", "export"])
def test_no_finished_rows_is_one_line_for_every_reader(tmp_path, capsys, content, command):
    if content is not None:
        (tmp_path / "runs.csv").write_bytes(content)
    code, _, err = run_cli(capsys, command, tmp_path)
    one_line_error(code, err, f"no finished rows in {tmp_path}: run `cmpbench run")


def test_export_without_a_manifest_is_one_line(tmp_path, capsys, finished):
    (tmp_path / "runs.csv").write_bytes((finished / "runs.csv").read_bytes())
    code, _, err = run_cli(capsys, "export", tmp_path)
    one_line_error(code, err, f"no manifest.json in {tmp_path}")


def test_readers_drop_a_half_written_last_line_as_the_writer_does(tmp_path, capsys, finished):
    for name in ("runs.csv", "paths.jsonl", "manifest.json"):
        data = (finished / name).read_bytes()
        last = data[:-1].rsplit(b"\n", 1)[1]
        # A kill in the middle of appending a fourth row (here: a copy of the last one, cut short).
        (tmp_path / name).write_bytes(data + last[: len(last) // 2] if name != "manifest.json" else data)
    assert len(read_runs(tmp_path)) == 3
    code, out, err = run_cli(capsys, "validate", tmp_path)
    assert code == 0 and "re-scored 3 stored paths: 3 agree" in out, err
    code, out, err = run_cli(capsys, "export", tmp_path)
    assert code == 0, err
    import sqlite3

    with sqlite3.connect(out.strip()) as db:
        assert db.execute("SELECT count(*) FROM runs").fetchone()[0] == 3


def test_train_refuses_a_planner_that_is_not_learned(capsys):
    code, _, err = run_cli(capsys, "train", "great-circle")
    one_line_error(code, err, "planner 'great-circle' is not a learned planner")


def test_manifest_names_the_distribution_behind_every_id_used(finished):
    batch = json.loads((finished / "manifest.json").read_text())["batches"][0]
    assert batch["entry_points"]["planners"]["great-circle"]["distribution"] == "cmpbench"
    assert batch["entry_points"]["scenarios"]["sphere-v1"]["target"] == "cmpbench.scenarios.sphere:SphereScenario"


def test_resuming_a_finished_run_changes_nothing(finished, capsys):
    before = {name: (finished / name).read_bytes() for name in ("runs.csv", "manifest.json")}
    code, out, err = run_cli(capsys, "run", "--scenario", "sphere-v1", "--planner", "great-circle", "--queries",
                             "test-0:3", "--out", finished, "--resume")
    assert code == 0 and "nothing left to run" in out, err
    assert {name: (finished / name).read_bytes() for name in before} == before
