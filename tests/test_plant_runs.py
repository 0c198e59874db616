"""Plants other than the paper's two-link closed form, run on both executors.

- The paper's case with its arms written as planar `serial` chains equals the `two_link`
  runs on each executor (the two forms are different arithmetic: equal to rounding).
- A four-agent case of `point_mass` agents: engine against reference over 20 s.
"""

from __future__ import annotations

import numpy as np
import pytest

from engine import build_problem, load_scenario
from engine.analysis.compare import validate
from engine.model.plants import PAPER_THETA
from engine.model.plants.serial import planar_two_link_row
from engine.runner import simulate

SERIAL_ROWS = [list(planar_two_link_row(th)) for th in PAPER_THETA]
FIELDS = ("phi", "q", "dq", "xhat", "tau", "s")


def _series(result, name: str) -> np.ndarray:
    return np.stack([getattr(f, name) for f in result.frames])


#: How close the two forms' runs must be: the engine steps on one fixed schedule, so only
#: rounding separates them (measured 2e-13 in τ); the reference's adaptive steps (rtol 1e-10)
#: are chosen anew from each form's arithmetic (measured 3e-9 in q).
FORM_TOL = {"taichi": 1e-11, "reference": 1e-7}


@pytest.mark.parametrize("backend", ["reference", "taichi"])
def test_serial_chains_equal_the_two_link_closed_form(backend):
    ov = {"run.t_end": 2.0, "run.sample_dt": 0.05}
    closed = simulate(build_problem(load_scenario("paper", ov)), backend=backend,
                      keep_frames=True)
    chain = simulate(build_problem(load_scenario(
        "paper", {**ov, "arms.model": "serial", "arms.theta": SERIAL_ROWS})), backend=backend,
        keep_frames=True)
    assert len(closed.frames) == len(chain.frames) == 41
    for name in FIELDS:
        a, b = _series(closed, name), _series(chain, name)
        err = np.abs(a - b).max() / (1.0 + np.abs(a).max())
        assert err < FORM_TOL[backend], f"{backend}: {name} differs by {err:.3g} (relative)"


def test_point_mass_agents_engine_matches_reference_over_20_s():
    prob = build_problem(load_scenario("paper_point_mass", {"run.sample_dt": 0.05}))
    assert prob.arms.plant.name == "point_mass" and prob.time.t_end == 20.0
    val = validate(prob)
    assert val.ok, [(d.name, d.max_abs) for d in val.differences]
    worst = {d.name: d.max_abs for d in val.differences}
    for name in ("phi", "q", "xhat"):
        assert worst[name] <= 1e-6, f"{name}: {worst[name]:.3g}"


@pytest.mark.parametrize(("overrides", "match"), [
    ({"arms.model": "serial", "arms.theta": []}, "has no default parameters"),
    ({"arms.model": "serial"}, "serial takes 16 numbers per link"),
    ({"arms.model": "serial", "arms.theta": [[0.0] * 48]},
     "the output map z = q \\[D11\\] needs m = d = 2"),
    ({"arms.model": "point_mass", "arms.theta": [[1.0, 2.0]]}, "point_mass takes 1 parameter"),
    ({"arms.theta": [[1.0, 1.0, 0.1, 1.0]]}, "two_link takes 5 parameters"),
    ({"arms.theta": [[1.0, -1.0, 0.1, 1.0, 1.0]]}, "a1..a5 > 0"),
    ({"arms.gravity_direction": [0.0, 0.0, -1.0]}, "applies to arms.model = 'serial' only"),
    ({"arms.nominal": [[1.0]]}, "needs the same width"),
])
def test_plant_keys_are_refused_by_name_before_any_compute(overrides, match):
    from engine.errors import ScenarioError

    with pytest.raises(ScenarioError, match=match):
        build_problem(load_scenario("paper", overrides))
