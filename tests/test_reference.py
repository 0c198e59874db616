"""The scipy reference: docs/model.md §5 invariants at every sample, both observers, its guards."""

from __future__ import annotations

import numpy as np
import pytest

from engine import ScenarioError, build_problem, load_scenario, model
from engine.errors import SimulationError
from engine.executors.reference import locate_failure, simulate_reference
from engine.state import State

from .conftest import VARIANTS, paper_problem


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_reference_holds_every_funnel_and_distance_bound(variant, run_cached):
    result = run_cached(variant, "reference")
    prob = result.problem
    assert result.ok and result.stats.steps > 0 and result.stats.nfev > result.stats.steps
    for f in result.frames:
        lo, hi = f.edge_bounds(prob)
        assert np.all(f.edge_varpi > lo) and np.all(f.edge_varpi < hi)  # docs/model.md §5, claim 1
        assert np.all(f.edge_dist > prob.edges.r) and np.all(f.edge_dist < prob.edges.R)  # 5.2
        assert np.all(np.abs(f.s) < f.rho)  # 5.3
        assert np.all(np.isfinite(f.tau)) and np.all(np.isfinite(f.sigma))  # 5.5


def test_fteso_and_leso_differ_and_both_run(run_cached):
    ft = run_cached("leader-fteso", "reference")
    le = run_cached("leader-leso", "reference")
    assert ft.problem.observer.a == 0.75 and le.problem.observer.a == 1.0
    diff = np.abs(ft.frames[-1].xhat - le.frames[-1].xhat).max()
    assert diff > 1e-3  # the exponent matters


def test_rhs_matches_a_hand_computed_value():
    """One right-hand side at t = 0 against values worked out from docs/model.md §3 by hand."""
    prob = paper_problem()
    x = State.from_flat(prob.initial.flat(), prob.dims)
    cl = model.closed_loop(0.0, x.phi, x.q, x.dq, x.xhat, prob)
    # Agent 0 at rest: C q' = 0, d = A [sin 0, cos 0] = [0, 0.5]; x3 = M^-1 (d - G)
    th = prob.arms.theta[0]
    c2, c1, c12 = np.cos(0.3 + 0 * 1.4), np.cos(0.3), np.cos(0.3 + 1.4)
    c2 = np.cos(1.4)
    m = np.array([[th[0] + th[1] + 2 * th[2] * c2, th[1] + th[2] * c2],
                  [th[1] + th[2] * c2, th[1]]])
    g = np.array([th[3] * 9.81 * c1 + th[4] * 9.81 * c12, th[4] * 9.81 * c12])
    np.testing.assert_allclose(cl.x3[0], np.linalg.solve(m, np.array([0.0, 0.5]) - g),
                               rtol=1e-12)
    # observer starts exact in x1: epsilon = 0, so dx1 = x2 = 0 and dx3 = 0
    np.testing.assert_array_equal(cl.dxhat[:, 0], 0.0)
    np.testing.assert_array_equal(cl.dxhat[:, 2], 0.0)


def test_locate_failure_names_the_edge_and_the_joint():
    prob = paper_problem()
    x = prob.initial
    phi, q, dq, xhat = x.phi.copy(), x.q.copy(), x.dq.copy(), x.xhat.copy()
    far = phi.copy()
    far[3] += 20.0
    f = locate_failure(prob, 0.0, State(far, q, dq, xhat).flat())
    assert f.kind == "generator funnel" and f.edge == 2
    bad = xhat.copy()
    bad[1, 1, 0] = 100.0  # x2 estimate of agent 1 joint 0 far off: |s| > rho
    f = locate_failure(prob, 0.0, State(phi, q, dq, bad).flat())
    assert f.kind == "tracking funnel" and (f.agent, f.joint) == (1, 0)
    nan = q.copy()
    nan[2, 0] = np.nan
    assert locate_failure(prob, 0.0, State(phi, nan, dq, xhat).flat()).agent == 2


def test_solver_failure_raises_with_the_solver_message(monkeypatch):
    # A right-hand side that turns NaN after t = 0.01 makes every step fail its error test
    # until the step size underflows: the solver's own failure, reported with its message.
    real = model.rhs

    def broken(t, y, prob, *latched):
        out = real(t, y, prob, *latched)
        return out * np.nan if t > 0.01 else out

    monkeypatch.setattr(model, "rhs", broken)
    prob = paper_problem(t_end=0.2)
    frames = []
    with pytest.raises(SimulationError) as info:
        for f in simulate_reference(prob):
            frames.append(f)
    failure = info.value.failure
    assert failure.kind == "solver" and "DOP853" in str(info.value)
    assert "step size" in failure.detail
    # the culprit: the funnel nearest its boundary at the last accepted state, inside it
    assert "the nearest funnel: " in failure.detail and ".;" not in failure.detail
    margin = float(failure.detail.rsplit("margin ", 1)[1])
    assert 0 < margin <= 1 and (failure.agent is not None or failure.edge is not None)
    assert 0.0099 < failure.time < 0.05 and frames[-1].time <= 0.01


@pytest.mark.parametrize("backend_key", [True, False])
def test_an_implicit_method_whose_dense_jacobian_cannot_fit_is_refused_by_name(backend_key):
    """LSODA, BDF and Radau hold dense N × N matrices (N = 12 n): at n = 2·10⁴, 9.2e11
    bytes for LSODA, refused on ``run.method`` with the bytes before any compute, whether the
    scenario names the reference (at build) or the run is handed to it (its ``check``);
    DOP853 at the same n is not refused for it."""
    from engine.executors.reference import ReferenceExecutor

    keys = {"graph.n": 20_000, "run.t_end": 0.2, "run.method": "LSODA"}
    if backend_key:
        with pytest.raises(ScenarioError, match=r"run\.method = 'LSODA'.*240000 × 240000.*GiB"):
            build_problem(load_scenario("strip", {**keys, "run.backend": "reference"}))
        return
    prob = build_problem(load_scenario("strip", keys))
    with pytest.raises(ScenarioError, match=r"run\.method = 'LSODA'.*use an explicit method"):
        ReferenceExecutor.check(prob)
    ReferenceExecutor.check(build_problem(load_scenario("strip", {**keys,
                                                                   "run.method": "DOP853"})))
