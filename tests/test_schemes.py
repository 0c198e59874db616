"""The registries of integration schemes and Module I laws: what maps run settings to a
scheme, and what each law contributes (docs/model.md §2, §7)."""

from __future__ import annotations

import numpy as np
import pytest

from engine.errors import ScenarioError
from engine.executors.schemes import SCHEMES, scheme_of
from engine.model.laws import LAWS, law_of

from .conftest import paper_problem


@pytest.mark.parametrize(("settings", "name"), [
    (("rk4", "rk4", "own", False), "rk4"),
    (("rk4", "ars443", "shared", True), "rk4"),
    (("cascade", "rk4", "own", False), "cascade:rk4-substeps"),
    (("cascade", "rk4", "own", True), "cascade:rk4"),  # a digital controller keeps one step
    (("cascade", "rk4", "shared", False), "cascade:rk4"),
    (("cascade", "ars222", "own", False), "cascade:ars222"),
    (("cascade", "ars443", "shared", False), "cascade:ars443"),
])
def test_run_settings_map_to_one_scheme(settings, name):
    assert scheme_of(*settings) is SCHEMES[name]


def test_every_scheme_is_consistent():
    for name, s in SCHEMES.items():
        assert s.name == name
        assert s.whole_loop == (s.tableau is None)
        assert s.implicit == name.startswith("cascade:ars")
        assert len(s.loop_fractions) == (4 if s.whole_loop else 5)
        if s.tableau is not None:
            assert s.tableau.c[-1] == 1.0  # stiffly accurate / ends on t + h


def test_the_schedule_takes_the_schemes_bound():
    from engine.executors.schedule import arm_bound, rates_at

    for scheme, rate in (("rk4", "tracking"), ("ars443", "observer")):
        prob = paper_problem({"run.arm_scheme": scheme, "run.generator_step": "shared"})
        r = rates_at(prob, 3.0)
        expected = {"rk4": 2.785 / max(r.tracking, r.observer), "ars443": 2.0 / r.observer}
        assert arm_bound(prob, 3.0) == pytest.approx(expected[scheme], rel=1e-15), rate


def test_laws_contribute_their_weight_slope_and_funnel():
    prob = paper_problem()
    e, perf = prob.edges, prob.generator.performance
    ppc, grad = LAWS["ppc"], LAWS["gradient"]
    varpi, xi, p = np.full(e.count, 0.1), np.full(e.count, 0.2), np.full(e.count, 3.0)
    np.testing.assert_array_equal(ppc.edge_weight(varpi, xi, p, e), e.k * p * xi)
    np.testing.assert_array_equal(grad.edge_weight(varpi, xi, p, e), e.k * varpi)
    np.testing.assert_array_equal(grad.slope(e, perf), e.k)
    assert ppc.funnel and not grad.funnel and grad.claim_note
    # the paper's slope scales as 1/ϱ(t)²: at t = 0 (ϱ = 1) it is ϱ_∞² of its late value
    assert ppc.rate_factor(0.0, perf) == pytest.approx(perf.rho_inf**2)
    with pytest.raises(ScenarioError, match=r"generator\.law"):
        law_of("barrier")
