"""Ctrl-C: the run stops within about a second, the query in flight gets no row (never a
``crash`` caused by the interrupt), and ``--resume`` plans exactly the missing keys."""
import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
ROWS = 12


def rows(out):
    with open(Path(out) / "runs.csv", newline="") as f:
        return list(csv.DictReader(f))


def _plugin_env(tmp_path):
    """The slow test planner, registered through an installed distribution's entry point."""
    dist = tmp_path / "site" / "cmpbench_testplanners-0.0.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: cmpbench-testplanners\nVersion: 0.0\n")
    (dist / "entry_points.txt").write_text("[cmpbench.planners]\ntest-slow-ep = bench_test_planners:SlowPlanner\n")
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path / "site"), str(HERE), str(REPO)]))


def _live_workers(pgid: int) -> list[int]:
    """Processes of the run's process group still running, other than multiprocessing's idle
    helpers (forkserver, resource tracker), which exit by themselves once the parent is gone."""
    left = []
    for entry in Path("/proc").iterdir():
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes()
        except (OSError, ValueError):
            continue
        fields = stat.rsplit(")", 1)[1].split()
        exiting = fields[0] in "ZX" or not cmdline   # an exiting process has released its command line
        if int(fields[2]) == pgid and not exiting and not any(h in cmdline for h in (b"forkserver", b"resource_tracker")):
            left.append(int(entry.name))
    return left


def _interrupt(cmd, env, out, to: str) -> list[dict]:
    """Start ``cmd``, send SIGINT to the parent or its whole process group once a few rows are
    in (a worker is then mid-query), check it stopped at once; returns the rows."""
    before = len(rows(out)) if (out / "runs.csv").exists() else 0
    proc = subprocess.Popen(cmd, env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.time() + 120
    while time.time() < deadline and not ((out / "runs.csv").exists() and len(rows(out)) >= before + 2):
        time.sleep(0.05)
    t0 = time.monotonic()
    (os.kill if to == "parent" else os.killpg)(proc.pid, signal.SIGINT)
    proc.wait(timeout=30)
    stopped_in = time.monotonic() - t0
    assert proc.returncode == 130, proc.stderr.read()
    assert stopped_in < 2.0, f"SIGINT to the {to}: took {stopped_in:.1f} s to stop"
    partial = rows(out)
    left = _live_workers(proc.pid)
    assert not left, [Path(f"/proc/{pid}/cmdline").read_bytes()[:200] for pid in left]
    assert len(partial) < ROWS
    assert all(r["status"] in ("success", "invalid_path") for r in partial), {(r["status"], r["reason"]) for r in partial}
    assert json.loads((out / "manifest.json").read_text())["batches"][-1]["interrupted"] is True
    return partial


def test_ctrl_c_stops_at_once_without_a_crash_row_and_resume_fills_exactly_the_gap(tmp_path):
    env = _plugin_env(tmp_path)
    suite_file = tmp_path / "slow.yaml"
    suite_file.write_text(textwrap.dedent(f"""
        name: slow
        budget_s: 5
        max_queries: {ROWS // 2}
        scenarios: [sphere-v1]
        planners:
          - {{id: test-slow-ep, params: {{delay_s: 0.3}}, repetitions: 2}}
    """))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "cmpbench", "run", str(suite_file), "--out", str(out)]
    first = _interrupt(cmd, env, out, "parent")
    second = _interrupt(cmd + ["--resume"], env, out, "process group")
    assert len(second) > len(first)
    done = subprocess.run(cmd + ["--resume"], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    keys = [(r["query_id"], r["repetition"]) for r in rows(out)]
    assert len(keys) == ROWS and len(set(keys)) == ROWS
    assert all(r["status"] in ("success", "invalid_path") for r in rows(out))


def test_a_second_ctrl_c_exits_at_once():
    """The first SIGINT asks the run to stop; a second one (the stop is taking too long) kills
    the workers and exits with 130 without waiting."""
    script = textwrap.dedent("""
        import os, signal, threading, time
        from cmpbench.execution.run import _Interrupts
        stop = threading.Event()
        with _Interrupts(stop):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.2)
            assert stop.is_set()
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(30)
        raise SystemExit(0)
    """)
    t0 = time.monotonic()
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60, cwd=REPO)
    assert done.returncode == 130, done.stderr
    assert "stopping (Ctrl-C again to kill at once)" in done.stderr
    assert time.monotonic() - t0 < 20
