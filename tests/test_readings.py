"""The claims under both error definitions, the search for what each failing claim needs,
and the control-period search, each against inputs whose answer is known."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from engine.analysis import claims, readings
from engine.analysis.digital import longest_period
from engine.errors import Failure
from engine.runner import simulate

from .conftest import paper_problem


@pytest.fixture(scope="module")
def short():
    return simulate(paper_problem(t_end=1.0, sample_dt=0.01), "taichi")


def test_tracking_claims_come_in_both_definitions(short):
    table = claims.evaluate(short.problem, short.metrics, short.failure)
    m = short.metrics
    defs = [(c.section, c.definition) for c in table if c.definition]
    assert defs == [("5.3", claims.PAPER), ("5.3", claims.TRUE), ("5.6", claims.PAPER),
                    ("5.6", claims.TRUE)]
    # the paper's surface is built on x̂ and stays in the funnel; the arm's own does not
    assert m.tracking_margin > 0 > m.true_tracking_margin
    lines = claims.definitions_differ(table)
    assert len(lines) == 1 and lines[0].startswith("§5.3: holds with the paper's")
    # the estimate-based error is a different number from q − φ
    assert m.estimate_error_final != pytest.approx(m.tracking_error_final, rel=1e-3)
    same = [dataclasses.replace(c, verdict=claims.HOLDS) for c in table]
    assert claims.definitions_differ(same) == []


def test_single_readings_cover_every_group_nearest_first():
    prob = paper_problem()
    singles = readings.single_readings(prob.scenario)
    groups = [r.groups[0] for r in singles]
    assert groups[0] == "velocity" and set(groups) == {
        "velocity", "disturbance", "feedforward", "observer", "funnel", "funnel-decay"}
    assert {r.overrides.get("disturbance.model") for r in singles} >= {"none", "step"}
    scales = [r.overrides["observer.scale"] for r in singles
              if r.overrides.get("observer.beta") == 0.5 and "observer.scale" in r.overrides]
    assert scales == sorted(scales) == list(readings.SCALES)
    assert any(r.overrides.get("observer.beta") == 1.0 and "observer.bandwidth" in r.overrides
               for r in singles)
    pairs = list(readings.paired_readings(singles))
    assert pairs and all(len(set(p.groups)) == 2 for p in pairs)


def test_search_takes_the_first_reading_that_holds_and_prefers_one_change(short):
    prob = short.problem
    base = claims.evaluate(prob, short.metrics, short.failure)
    k = next(i for i, c in enumerate(base) if c.statement.startswith("formation"))
    assert base[k].verdict != claims.HOLDS
    calls = []

    def run(ov):  # a stand-in engine: the formation settles under broadcast + model ff
        calls.append(ov)
        m = dataclasses.replace(short.metrics)
        if ov.get("generator.velocity_mode") == "broadcast" and ov.get(
                "controller.feedforward") == "model":
            m.formation_error_final, m.formation_settle = 1e-4, 0.5
        return prob, m, None

    needs, runs = readings.search(prob, run, base)
    need = next(n for n in needs if n.index == k)
    assert need.found is not None and need.found.reading.groups == ("velocity", "feedforward")
    assert need.found.reading.overrides == {"generator.velocity_mode": "broadcast",
                                            "controller.feedforward": "model"}
    singles = readings.single_readings(prob.scenario)
    assert calls[: len(singles)] == [r.overrides for r in singles]  # one-group readings first
    assert runs == len(calls)
    # claims no reading fixes keep their best row
    other = [n for n in needs if n.found is None]
    assert other and all(n.best is not None for n in other)


@pytest.mark.parametrize("threshold", [1, 3, 4, 33, 1000])
def test_period_search_brackets_a_known_threshold(threshold):
    res = 1e-5

    def run(period):
        k = round(period / res)
        return None if k <= threshold else Failure(1.0, "tracking funnel", agent=0, joint=0)

    found = longest_period(run, res, max_period=0.005)
    if threshold >= 500:  # nothing fails up to the longest period searched
        assert found.fails == np.inf and found.holds == pytest.approx(500 * res)
        return
    assert found.holds == pytest.approx(threshold * res)
    assert found.fails == pytest.approx((threshold + 1) * res)
    assert "keeps every funnel" in found.describe()


def test_period_search_when_nothing_holds():
    found = longest_period(lambda p: Failure(0.1, "tracking funnel", agent=0, joint=0), 1e-5,
                           0.01)
    assert found.holds == 0 and found.fails == pytest.approx(1e-5)
    assert "no period" in found.describe()


def test_observer_scale_multiplies_the_gains_by_powers_of_c():
    from engine.errors import ScenarioError

    assert paper_problem({"observer.scale": 2.0}).observer.alpha == (14.0, 60.0, 80.0)
    bw = paper_problem({"observer.bandwidth": 10.0, "observer.scale": 2.0}).observer.alpha
    assert bw == pytest.approx(paper_problem({"observer.bandwidth": 20.0}).observer.alpha)
    with pytest.raises(ScenarioError, match=r"observer\.scale"):
        paper_problem({"observer.scale": 0.0})
