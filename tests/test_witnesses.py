"""Every published test query has a stored witness that the certified validator accepts: the
witnesses are re-judged here, never re-planned; a rule-drawn test split is exactly the first
witnessed candidates of its stream, and the replaced ones are counted."""
import numpy as np
import pytest
import yaml

from cmpbench.registry import make_scenario
from cmpbench.scenarios import witnesses
from cmpbench.scenarios.witnesses import STEP, WITNESS_DIR, load_witnesses, simplify, witness_key, witnessed_split
from cmpbench.suite import SUITE_DIR
from cmpbench.types import CmpbenchError
from cmpbench.validator import validate

WITNESSED = sorted(f.stem for f in WITNESS_DIR.glob("*.npz"))


def _suite_scenarios(name: str) -> set[str]:
    raw = yaml.safe_load((SUITE_DIR / f"{name}.yaml").read_text())
    return {sid for group in raw.get("groups", [raw]) for sid in group["scenarios"]}


@pytest.mark.parametrize("suite", ["imacs", "scaling"])
def test_every_scenario_of_the_suite_has_its_witnesses(suite):
    assert _suite_scenarios(suite) <= set(WITNESSED)


@pytest.mark.parametrize("scenario_id", WITNESSED)
def test_every_test_query_has_a_certified_witness(scenario_id):
    sc = make_scenario(scenario_id)
    paths, record = load_witnesses(scenario_id)
    queries = sc.queries("test")
    assert [witness_key(q) for q in queries] == record["witnessed"]
    for q in queries:
        path = paths[witness_key(q)]
        assert np.abs(path[[0, -1]] - [q.start, q.goal]).max() <= STEP          # the stored grid's rounding
        verdict = validate(sc, q, path)
        assert verdict.status == "success", f"{q.id}: {verdict.reason}"


@pytest.mark.parametrize("scenario_id", WITNESSED)
def test_replaced_candidates_are_counted_and_were_searched_as_long(scenario_id):
    """The candidates without a witness are exactly the searched ones not in the split, each
    tried with at least the budget that found the others'."""
    _, record = load_witnesses(scenario_id)
    failed = [k for k in record["searched"] if k not in record["witnessed"]]
    assert record["replaced"] == len(failed)
    found_budget = min(a["budget_s"] for k in record["witnessed"] for a in record["searched"][k])
    for key in failed:
        attempts = record["searched"][key]
        assert all(a["status"] != "success" for a in attempts)
        assert sum(a["budget_s"] for a in attempts) >= found_budget


def test_simplify_keeps_a_valid_path_valid_with_fewer_waypoints():
    sc = make_scenario("sphere-v1")
    q = next(q for q in sc.queries("test") if validate(sc, q, _great_circle(q.start, q.goal)).status == "success")
    dense = _great_circle(q.start, q.goal)
    short = simplify(sc, dense)
    assert len(short) < len(dense) / 2 and np.array_equal(short[[0, -1]], dense[[0, -1]])
    assert validate(sc, q, short).status == "success"
    assert all(sc.segment_free(a, b) for a, b in zip(short[:-1], short[1:]))


def _great_circle(a, b, n=400):
    angle = np.arccos(np.clip(a @ b, -1, 1))
    t = np.linspace(0, 1, n)[:, None]
    return (np.sin((1 - t) * angle) * a + np.sin(t * angle) * b) / np.sin(angle)


def test_a_candidate_never_searched_is_an_error_naming_the_search(monkeypatch):
    sc = make_scenario("chain-l5-w2-e1-v1")
    stream = iter([{"id": "ompl-0", "start": [0.0], "goal": [0.0], "key": "ompl-0"},
                   {"id": "candidate-0", "start": [0.0], "goal": [0.0], "meta": {"candidate": 0}, "key": "candidate-0"}])
    record = {"searched": {"ompl-0": []}, "witnessed": ["ompl-0"]}
    monkeypatch.setattr(witnesses, "load_witnesses", lambda sid: ({"ompl-0": np.zeros((2, 1))}, record))
    with pytest.raises(CmpbenchError, match="never searched.*witnesses search"):
        witnessed_split(sc, stream, 2)
