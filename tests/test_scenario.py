"""The scenario format: the paper scenario against docs/model.md §4, TOML round trip, overrides."""

from __future__ import annotations

import dataclasses
import math
import tomllib

import numpy as np
import pytest

from engine import ScenarioError, build_problem, load_scenario
from engine.config import builtin_names, parse_override, scenario_from_dict


def test_paper_matches_spec_section_4_number_by_number():
    sc = load_scenario("paper")
    g = sc.graph
    assert g.n == 4
    # docs/model.md §4 edges (1-based) {(1,2), (1,3), (1,4), (2,3), (3,4)} -> 0-based
    assert g.edges == ((0, 1), (0, 2), (0, 3), (1, 2), (2, 3))
    assert g.distances == (1.0, 1.414, 1.0, 1.0, 1.0)
    # [D10] (revised): minus signs on phi_2's first and phi_3's second coordinate
    assert g.initial == ((0.3639, 0.6361), (-1.7026, 0.4526), (0.4919, -0.2706), (2.0789, 0.0179))
    gen = sc.generator
    assert (gen.gain, gen.safety_radius, gen.comm_radius) == (0.2, 0.2, 5.0)
    assert (gen.rho_inf, gen.decay, gen.form) == (0.03, 1.0, "exponential")
    assert (gen.velocity_mode, gen.leader) == ("leader", 0)
    assert (gen.velocity_amplitude, gen.velocity_frequency) == (1.0, 0.5)
    assert sc.observer.alpha == (7.0, 15.0, 10.0) and sc.observer.beta == 0.5
    assert sc.observer.bandwidth is None
    c = sc.controller
    assert (c.k, c.lam, c.rho0, c.rho_inf, c.decay) == (5.0, 5.0, 6.0, 0.03, 1.0)
    assert c.rho0_rule == "auto"
    assert c.rho0_margin == 1.25
    a = sc.arms
    assert a.theta == (
        (0.64, 1.10, 0.08, 0.64, 0.32),
        (0.76, 1.17, 0.14, 0.96, 0.44),
        (0.91, 1.26, 0.22, 1.27, 0.58),
        (1.10, 1.36, 0.32, 1.67, 0.73),
    )
    assert a.q0 == ((0.3, 1.4), (0.2, 0.8), (0.6, 0.5), (0.3, 0.7))
    assert a.dq0 == ((0.0, 0.0),) * 4 and a.g == 9.81 and a.nominal == ()
    d = sc.disturbance
    assert (d.model, d.amplitude, d.omega) == ("sine", 0.5, 1.0)
    assert d.phase_step == pytest.approx(math.pi / 4, abs=1e-15)
    assert sc.run.t_end == 20.0


def test_paper_problem_derived_quantities():
    prob = build_problem(load_scenario("paper"))
    np.testing.assert_allclose(prob.edges.r, 0.4)
    np.testing.assert_allclose(prob.edges.R, 5.2)
    np.testing.assert_allclose(prob.edges.h_lo, prob.edges.delta**2 - 0.16)
    np.testing.assert_allclose(prob.edges.h_hi, 5.2**2 - prob.edges.delta**2)
    # [D2] leader mode: the leader gets n v0, the others nothing
    np.testing.assert_array_equal(prob.generator.v_weight, [4.0, 0.0, 0.0, 0.0])
    # [D9]: the paper's agents 2 and 4 (0-based 1 and 3) exceed rho0 = 6 on joint 1
    assert prob.controller.rho0_raised.tolist() == [[False, False], [True, False], [False, False],
                                         [True, False]]
    assert np.all(prob.controller.rho0 >= 6.0)
    # FTESO exponent a = (beta + 1)/2
    assert prob.observer.a == 0.75
    assert prob.certificate.infinitesimally_rigid
    # sigma_min/sigma_max of R = sqrt((3 - sqrt 5)/(3 + sqrt 5)) = (3 - sqrt 5)/2
    assert prob.certificate.conditioning == pytest.approx((3 - 5**0.5) / 2, rel=1e-12)


def test_every_builtin_round_trips_through_toml():
    for name in builtin_names():
        sc = load_scenario(name)
        again = scenario_from_dict(tomllib.loads(sc.to_toml()))
        assert again == sc


def test_override_parsing_and_application():
    assert parse_override("run.t_end=5") == ("run.t_end", 5)
    assert parse_override("run.backend=reference") == ("run.backend", "reference")
    assert parse_override("observer.alpha=[1, 2, 3]") == ("observer.alpha", [1, 2, 3])
    sc = load_scenario("paper", {"observer.bandwidth": 10.0, "run.dt": "auto"})
    prob = build_problem(sc)
    assert prob.observer.alpha == (30.0, 300.0, 1000.0)
    # auto dt: a quarter of the RK4 bound 2.785 / (k / rho_inf^2), dividing sample_dt
    assert prob.time.dt <= 0.25 * 2.785 / (5.0 / 0.03**2) + 1e-15
    assert round(prob.scenario.run.sample_dt / prob.time.dt, 9).is_integer()


def test_user_toml_file_works_like_a_builtin(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(load_scenario("paper").to_toml().replace('name = "paper"', 'name = "mine"'))
    sc = load_scenario(str(path), {"run.t_end": 1.0})
    assert sc.name == "mine" and sc.run.t_end == 1.0


def test_sample_grid_includes_zero_and_t_end():
    prob = build_problem(load_scenario("paper", {"run.t_end": 1.0, "run.sample_dt": 0.3}))
    np.testing.assert_allclose(prob.time.sample_times, [0.0, 0.3, 0.6, 0.9, 1.0])


@pytest.mark.parametrize(
    ("overrides", "key", "fragment"),
    [
        ({"run.bogus": 1}, "run.bogus", "unknown key"),
        ({"run.t_end": "soon"}, "run.t_end", "finite number"),
        ({"run.t_end": -1.0}, "run.t_end", "must be > 0"),
        ({"run.dt": float("nan")}, "run.dt", "finite number"),
        ({"observer.beta": 1.5}, "observer.beta", "<= 1"),
        ({"run.backend": "gpu"}, "run.backend", "one of"),
        ({"graph.initial": [[0.0, 0.0]]}, "graph.initial", "shape [4, 2]"),
        ({"graph.distances": [1.0, 1.414, 1.0, 1.0, 0.3]}, "graph.distances[4]", "(r_ij, R_ij)"),
        ({"controller.rho0_rule": "fixed"}, "controller.rho0", "agent 1 joint 0"),
        ({"run.sample_dt": 0.00015}, "run.sample_dt", "whole multiple"),
        ({"graph.edges": [[0, 1], [0, 2], [0, 3], [1, 2], [2, 2]]}, "graph.edges[4]", "different"),
        ({"generator.leader": 9}, "generator.leader", "agent id"),
    ],
)
def test_bad_input_names_key_value_and_expectation(overrides, key, fragment):
    with pytest.raises(ScenarioError) as info:
        build_problem(load_scenario("paper", overrides))
    assert info.value.key == key
    assert fragment in str(info.value)
    assert str(info.value).startswith(key)


def test_step_bound_is_the_engines_own_check(tmp_path):
    """RK4's stability bound belongs to the engine: the problem builds, the engine refuses
    it before any file is touched, and the adaptive reference accepts the same problem."""
    from engine import simulate
    from engine.executors import executor_class

    # the bound shrinks with the funnel: 1e-3 is stable early, not at t_end = 20 s
    prob = build_problem(load_scenario("paper", {"run.dt": 1e-3, "run.step_policy": "fixed"}))
    out = tmp_path / "never.h5"
    with pytest.raises(ScenarioError) as info:
        simulate(prob, backend="taichi", out=out)
    assert info.value.key == "run.dt" and "stability bound" in str(info.value)
    assert not out.exists()
    executor_class("reference").check(prob)  # no step bound for the adaptive solver


def test_paper_folded_is_the_first_reading_of_d10():
    """`paper_folded` differs from `paper` in phi_2's first sign only; there agents 1 and 3
    start on the same side of the 0-2 diagonal, in `paper` on opposite sides."""
    paper, folded = load_scenario("paper"), load_scenario("paper_folded")
    assert folded.graph.initial[1] == (1.7026, 0.4526)
    assert folded.graph.initial[0] == paper.graph.initial[0]
    assert folded.graph.initial[2:] == paper.graph.initial[2:]
    assert dataclasses.replace(folded, name="paper", description=paper.description,
                               graph=paper.graph) == paper

    def side(sc, k):
        p = np.array(sc.graph.initial)
        a, b = p[2] - p[0], p[k] - p[0]
        return np.sign(a[0] * b[1] - a[1] * b[0])

    assert side(paper, 1) == -side(paper, 3)
    assert side(folded, 1) == side(folded, 3)


def test_backends_in_the_schema_are_the_registered_executors():
    import typing

    from engine.config.schema import RunConfig
    from engine.executors import EXECUTORS, executor_class

    hints = typing.get_type_hints(RunConfig)
    assert set(typing.get_args(hints["backend"])) == set(EXECUTORS)
    for name in EXECUTORS:
        assert executor_class(name).name == name
    with pytest.raises(ScenarioError, match="gpu"):
        executor_class("gpu")


def test_numpy_scalars_are_accepted_like_python_numbers():
    sc = load_scenario("strip", {"graph.n": np.int64(50), "generator.gain": np.float32(0.25),
                                 "run.seed": np.uint8(3)})
    assert sc.graph.n == 50 and type(sc.graph.n) is int
    assert sc.generator.gain == pytest.approx(0.25) and sc.run.seed == 3
    for bad in (np.bool_(True), True):
        with pytest.raises(ScenarioError, match="integer"):
            load_scenario("strip", {"graph.n": bad})


def test_absurd_thread_counts_are_refused_before_taichi_starts():
    from engine.executors import executor_class

    prob = build_problem(load_scenario("paper", {"run.threads": 100_000}))
    with pytest.raises(ScenarioError) as info:
        executor_class("taichi").check(prob)
    assert info.value.key == "run.threads" and "CPUs of this machine" in str(info.value)
