"""Stored paths re-judge their rows: the lossless archive, `cmpbench validate`, and the
committed paths of results/paper."""
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cmpbench import make_scenario, validate
from cmpbench.rescore import read_paths_archive, rescore, write_paths_archive, write_paths_jsonl
from cmpbench.results import ResultStore, read_paths

PAPER = Path(__file__).resolve().parent.parent / "results" / "paper"


def meridian(azimuth, n=120):
    t = np.linspace(0, np.pi, n)
    return np.stack([np.sin(t) * np.cos(azimuth), np.sin(t) * np.sin(azimuth), np.cos(t)], axis=1)


@pytest.fixture()
def run_dir(tmp_path, sphere):
    query = sphere.queries("test")[0]                      # pole to pole
    store = ResultStore(tmp_path)
    for rep, azimuth in enumerate([0.0, np.pi, 0.1]):       # through the gap, the band, the gap
        path = meridian(azimuth) + np.random.default_rng(rep).normal(scale=1e-13, size=(120, 3))
        row = dict(config="hand", scenario=sphere.id, split="test", query_id=query.id, repetition=rep,
                   **validate(sphere, query, path).as_row())
        store.append(row, path)
    store.close()
    return tmp_path


def test_archive_is_lossless_and_rescoring_from_it_reproduces_the_rows(run_dir, tmp_path_factory):
    published = tmp_path_factory.mktemp("published")
    write_paths_archive(run_dir, published / "paths")
    original, restored = read_paths(run_dir), read_paths_archive(published)
    assert original.keys() == restored.keys()
    assert all(np.array_equal(original[k], restored[k]) for k in original)   # bit for bit
    (published / "runs.csv").write_bytes((run_dir / "runs.csv").read_bytes())
    report = rescore(published)
    assert report["n"] == report["same"] == 3 and not report["differ"] and report["missing"] == 0


def test_a_run_committed_as_rows_and_archive_resumes_with_its_paths(run_dir, tmp_path_factory):
    committed = tmp_path_factory.mktemp("committed")
    write_paths_archive(run_dir, committed / "paths")
    (committed / "runs.csv").write_bytes((run_dir / "runs.csv").read_bytes())
    write_paths_jsonl(committed, committed)
    original, restored = read_paths(run_dir), read_paths(committed)
    assert original.keys() == restored.keys() and all(np.array_equal(original[k], restored[k]) for k in original)
    assert rescore(committed)["same"] == 3
    with pytest.raises(Exception, match="exists"):
        write_paths_jsonl(committed, committed)            # never over stored paths


def test_a_tampered_row_is_reported(run_dir):
    runs = pd.read_csv(run_dir / "runs.csv", dtype=str, keep_default_na=False)
    assert set(runs["status"]) == {"success", "invalid_path"}
    runs.loc[runs["status"] == "invalid_path", "status"] = "success"
    runs.to_csv(run_dir / "runs.csv", index=False)
    assert len(rescore(run_dir)["differ"]) == 1


def test_committed_paths_reproduce_the_published_rows():
    if not (PAPER / "paths").is_dir():
        pytest.skip("results/paper has no committed paths archive yet (make bench publishes it)")
    report = rescore(PAPER, per_scenario=4)
    assert report["missing"] == 0 and not report["differ"], report["differ"][:5]
    assert report["n"] >= 4
