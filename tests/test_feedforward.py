"""``controller.feedforward``: τ = M̂u, M̂u + Ĝ(q), M̂u + Ĉ(q, q̇)q̇ + Ĝ(q), with the nominal θ̂,
the same in both executors (explicit and IMEX Module II) and as the model defines it."""

from __future__ import annotations

import numpy as np
import pytest

from engine.analysis.compare import validate

from .conftest import paper_problem


@pytest.mark.parametrize(("feedforward", "scheme"),
                         [("gravity", "rk4"), ("model", "rk4"), ("model", "ars443")])
def test_engine_matches_reference_with_feedforward(feedforward, scheme):
    prob = paper_problem({"controller.feedforward": feedforward, "run.arm_scheme": scheme},
                         t_end=2.0)
    val = validate(prob)
    assert val.ok, [(d.name, d.max_abs) for d in val.differences]
    frame = val.results["taichi"].frames[10]
    arms, plant = prob.arms, prob.arms.plant
    expect = np.einsum("nij,nj->ni", plant.inertia(frame.q, arms.theta_hat), frame.u) + \
        plant.gravity(frame.q, arms.theta_hat, arms.g)
    if feedforward == "model":
        expect = expect + plant.coriolis(frame.q, frame.dq, arms.theta_hat)
    np.testing.assert_allclose(frame.tau, expect, rtol=1e-12, atol=1e-12)


def test_feedforward_is_refused_when_unknown():
    from engine.errors import ScenarioError

    with pytest.raises(ScenarioError, match=r"controller\.feedforward"):
        paper_problem({"controller.feedforward": "full"})
