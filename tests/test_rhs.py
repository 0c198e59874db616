"""The engine's right-hand side against `engine.model.closed_loop` at single instants.

At random states inside both funnels and random times, every derivative the engine
computes (φ̇ = ς, q̇, q̈, x̂̇_1, x̂̇_2, x̂̇_3) must equal the numpy model's, so a mismatch points
at one equation group instead of showing up after a whole trajectory.
"""

from __future__ import annotations

import numpy as np
import pytest

from engine import build_problem, load_scenario, model
from engine.executors.taichi.executor import TaichiExecutor
from engine.frames import STATE_NAMES
from engine.model.generator import edge_signals, generator_velocity
from engine.model.performance import performance
from engine.model.plants import PAPER_THETA
from engine.model.plants.serial import planar_two_link_row

CASES = {
    "paper ppc FTESO": ("paper", {}),
    "paper LESO": ("paper", {"observer.beta": 1.0}),
    "paper general a, step": ("paper", {"observer.beta": 0.3, "disturbance.model": "step",
                                        "disturbance.step_time": 0.0}),
    "paper gradient, broadcast": ("paper", {"generator.law": "gradient",
                                            "generator.velocity_mode": "broadcast"}),
    "finite-time funnels": ("paper", {"generator.form": "finite_time",
                                      "controller.form": "finite_time",
                                      "observer.bandwidth": 20.0}),
    "nominal inertia, no disturbance": ("paper", {"arms.nominal": [[0.7, 1.2, 0.1, 0.7, 0.3]],
                                                  "disturbance.model": "none"}),
    "random family": ("random", {"graph.n": 60}),
    "point masses": ("paper_point_mass", {"arms.theta": [[1.0], [2.5]]}),
    "three plants in one swarm": ("paper", {
        "arms.model": ["point_mass", "serial", "two_link"], "arms.group": [2, 0, 1, 2],
        "arms.theta": [[1.5], list(planar_two_link_row(PAPER_THETA[1])), list(PAPER_THETA[2])],
        "arms.theta_band": 0.1}),
}


def _random_state(prob, t: float, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """A state near the target formation with every edge and every surface strictly inside
    its funnel (the generator funnel has shrunk to ϱ_∞ for t ≳ 5 s)."""
    n = prob.n
    phi = prob.target + rng.uniform(-0.002, 0.002, (n, 2))
    sigma = generator_velocity(phi, t, prob.edges, prob.generator)
    e = edge_signals(phi, t, prob.edges, prob.generator)
    assert np.all(np.abs(e.Lam) < 0.5 * np.minimum(prob.edges.h_lo, prob.edges.h_hi))
    xh1 = phi + rng.uniform(-0.3, 0.3, (n, 2))
    q = xh1 + rng.uniform(-0.2, 0.2, (n, 2))
    q[0, 0] = xh1[0, 0]  # ε = 0 exactly on one joint: sig^a(0) = 0
    dq = rng.uniform(-2.0, 2.0, (n, 2))
    xh3 = rng.uniform(-5.0, 5.0, (n, 2))
    rho = performance(t, prob.controller.performance, prob.controller.rho0)
    s = rho * rng.uniform(-0.9, 0.9, (n, 2))
    xh2 = s + sigma - prob.controller.lam * (xh1 - phi)
    return dict(zip(STATE_NAMES, (phi, q, dq, xh1, xh2, xh3), strict=True))


@pytest.mark.parametrize("case", list(CASES))
def test_every_derivative_matches_the_model(case):
    name, overrides = CASES[case]
    prob = build_problem(load_scenario(name, {"run.t_end": 1.0, **overrides}))
    rng = np.random.default_rng(7)
    for t in (0.0, *rng.uniform(0.0, 8.0, 3)):
        state = _random_state(prob, float(t), rng)
        engine = TaichiExecutor(prob, start=(0, state)).derivative(float(t))
        assert engine["status"][0] == 0, f"a guard fired at t = {t}"
        xhat = np.stack([state["xh1"], state["xh2"], state["xh3"]], axis=1)
        cl = model.closed_loop(float(t), state["phi"], state["q"], state["dq"], xhat, prob)
        expected = {"phi": cl.sigma, "q": state["dq"], "dq": cl.ddq, "xh1": cl.dxhat[:, 0],
                    "xh2": cl.dxhat[:, 1], "xh3": cl.dxhat[:, 2]}
        for key, want in expected.items():
            scale = 1.0 + np.abs(want).max()
            err = np.abs(engine[key] - want).max() / scale
            assert err < 1e-12, f"{case}: d{key}/dt differs by {err:.3g} (relative) at t = {t}"


def test_a_state_outside_the_funnel_is_flagged_not_differentiated():
    prob = build_problem(load_scenario("paper", {"run.t_end": 1.0}))
    state = _random_state(prob, 0.5, np.random.default_rng(1))
    rho = performance(0.5, prob.controller.performance, prob.controller.rho0)
    state["xh2"][2, 1] += 3.0 * rho[2, 1]  # agent 2 joint 1 leaves the tracking funnel
    out = TaichiExecutor(prob, start=(0, state)).derivative(0.5)
    from engine.executors.taichi.params import FLAG, STATUS

    assert out["status"][STATUS.flags] == FLAG.tracking
    assert out["status"][STATUS.joint] == 2 * 2 + 1
