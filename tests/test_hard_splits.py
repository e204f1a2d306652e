"""The hard splits: frozen, of the promised size, valid, and what their rule says they are.

Regenerating a split byte for byte is checked for every scenario's whole query file in
test_conformance; here the rules themselves are checked on the stored queries."""
import numpy as np
import pytest

from cmpbench.registry import make_scenario, scenarios
from cmpbench.scenario import Scenario
from cmpbench.validator import check_query
from cmpbench.scenarios import hard_splits as hs

CHEAP_RULES = {"sphere-v1": hs.band_blocks_great_circle, "geometric-v1": hs.projected_chord_fails_or_long,
               "geometric-obstacles-v1": hs.projected_chord_fails}


@pytest.mark.parametrize("scenario_id", scenarios.ids())
def test_hard_split_has_its_size_and_valid_queries(scenario_id):
    sc = make_scenario(scenario_id)
    hard = sc.queries("hard")
    assert len(hard) == sc.hard_count >= 10
    assert [q.id for q in hard] == [f"hard-{i}" for i in range(len(hard))]
    assert all(check_query(sc, q) is None for q in hard)
    others = {(tuple(q.start), tuple(q.goal)) for split in ("test", "train", "warmup") for q in sc.queries(split)}
    assert not others & {(tuple(q.start), tuple(q.goal)) for q in hard}


@pytest.mark.parametrize("scenario_id", sorted(CHEAP_RULES))
def test_every_stored_hard_query_satisfies_its_rule(scenario_id):
    sc = make_scenario(scenario_id)
    assert all(CHEAP_RULES[scenario_id](sc, q.start, q.goal) for q in sc.queries("hard"))
    assert all(sc.is_hard_query(q.start, q.goal) for q in sc.queries("hard")[:5])   # the scenario chose it


def test_each_scenario_chooses_its_rule_and_the_default_is_the_projected_chord():
    assert scenarios.resolve("door-v1").hard_count == 25 and scenarios.resolve("sphere-v1").hard_count == 50
    sc = make_scenario("geometric-obstacles-v1")
    a, b = np.array([2 * np.cos(1.3), 2 * np.sin(1.3), 1.5]), np.array([2 * np.cos(1.85), 2 * np.sin(1.85), 1.5])
    assert Scenario.is_hard_query(sc, a, b) and sc.is_hard_query(a, b)
    assert sc.reference_method() is not None
    assert Scenario.reference_method(sc) is None and Scenario.reference_length(sc, a, b) is None   # the defaults


def test_the_band_rule_sees_the_band_and_the_gap():
    sc = make_scenario("sphere-v1")
    assert hs.band_blocks_great_circle(sc, np.array([0.0, 0.8, 0.6]), np.array([0.0, 0.8, -0.6]))   # through the band
    assert not hs.band_blocks_great_circle(sc, np.array([0.8, 0.0, 0.6]), np.array([0.8, 0.0, -0.6]))  # through the gap
    assert not hs.band_blocks_great_circle(sc, np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, -1.0]))  # antipodal


def test_the_projected_chord_rule_sees_a_box():
    sc = make_scenario("geometric-obstacles-v1")
    # both on the cylinder at z = 1.5, on either side of the box along +y: the chord's projection hits it
    a, b = np.array([2 * np.cos(1.3), 2 * np.sin(1.3), 1.5]), np.array([2 * np.cos(1.85), 2 * np.sin(1.85), 1.5])
    assert hs.projected_chord_fails(sc, a, b)
    # the same pair below the boxes (|z| < 0.5) is free
    a[2] = b[2] = 0.0
    assert not hs.projected_chord_fails(sc, a, b)
