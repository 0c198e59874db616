"""The memory estimate before anything is built (`engine.resources`): the sizes it reads from
the scenario are those of the problem built from it, in the plane and in space, and a
formation in space or a plant of wide parameter rows is counted as such."""

from __future__ import annotations

import pytest

from engine import ScenarioError, build_problem, load_scenario, resources
from engine.state import Dims

#: Scenarios across dimensions and plants: the paper's arms, point masses in space (a
#: family), serial arms in space (explicit), and a mixed swarm.
CASES = {
    "paper": ("paper", {}),
    "lattice3d_point_mass": ("lattice3d_point_mass", {"graph.n": 40}),
    "paper3d": ("paper3d", {}),
    "lattice3d": ("lattice3d", {"graph.n": 30}),
    "mixed": ("paper", {"arms.model": ["two_link", "point_mass"],
                        "arms.theta": [[1.0, 1.0, 0.5, 0.5, 0.1], [1.5]]}),
}


@pytest.mark.parametrize("case", CASES)
def test_the_estimate_reads_the_sizes_the_problem_will_have(case):
    name, keys = CASES[case]
    sc = load_scenario(name, keys)
    prob = build_problem(sc)
    assert resources.scenario_dims(sc) == prob.dims
    assert resources.plant_params(sc, prob.dims.d) == prob.arms.theta.shape[1]


def test_a_formation_in_space_and_wide_parameter_rows_are_counted():
    """Point masses in space: 1.5× the plane's per-agent bytes (the packed state's length)
    and frames of d = m = 3 over 3n − 6 edges; serial arms add their 48-wide rows."""
    n = 10**6
    plane = resources.estimate(load_scenario("sheet", {"graph.n": n}))
    space = resources.estimate(load_scenario("lattice3d_point_mass", {"graph.n": n}))
    arms = resources.estimate(load_scenario("lattice3d", {"graph.n": n}))
    assert space.executor == pytest.approx(1.5 * plane.executor)
    assert space.problem == pytest.approx(1.5 * plane.problem)
    frames = resources.FRAMES_IN_FLIGHT * resources.frame_bytes(Dims(n, 3, 3), 3 * n - 6)
    assert space.frames - plane.frames == frames - resources.FRAMES_IN_FLIGHT * (
        resources.frame_bytes(Dims(n, 2, 2), 2 * n - 3))
    wider = resources.PARAM_COPIES * 2 * 8 * (48 - resources.MEASURED_PARAMS) * n
    assert arms.problem - space.problem == wider and arms.executor == space.executor


def test_an_implicit_method_in_space_is_refused_on_the_spaces_matrices(monkeypatch):
    """The dense matrices of Radau are counted at the packed state of d = m = 3: memory
    that would hold the plane's matrices for as many agents refuses them by name."""
    keys = {"graph.n": 400, "run.backend": "reference", "run.method": "Radau"}
    sc = load_scenario("lattice3d_point_mass", keys)
    plane = resources.dense_matrix_bytes("Radau", Dims(400, 2, 2))
    space = resources.dense_matrix_bytes("Radau", resources.scenario_dims(sc))
    assert space == pytest.approx(2.25 * plane, rel=1e-12)
    monkeypatch.setattr(resources, "available", lambda: 2 * plane)
    with pytest.raises(ScenarioError, match=r"run\.method.*dense 7200 × 7200"):
        resources.check_memory(sc)
    resources.check_memory(load_scenario("sheet", {**keys, "graph.n": 400}))
