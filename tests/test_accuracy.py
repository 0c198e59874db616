"""The engine's stated accuracy ``run.engine_rtol`` (docs/model.md §7.4)."""

import numpy as np
import pytest

from engine import ScenarioError, build_problem, load_scenario
from engine.analysis.claims import evaluate
from engine.executors.accuracy import MODULE_I, MODULE_II, accuracy_caps
from engine.executors.schedule import (
    arm_bound,
    build_schedule,
    generator_bound,
    scheme,
    step_caps,
)
from engine.runner import simulate
from scaling.accuracy import relative_errors

from .conftest import (
    assert_resumes_bit_for_bit,
    assert_same_bits_for_threads_and_modes,
    paper_problem,
)

SLACK = 1e-9


def test_zero_keeps_the_user_caps_and_the_schedule_bit_for_bit():
    """engine_rtol = 0 (the default): the caps are run.dt_max and run.generator_dt_max, and
    the schedule is the one those keys give (the same arrays)."""
    prob = paper_problem(t_end=20.0)
    caps = step_caps(prob)
    assert (caps.arm, caps.generator) == (prob.run.dt_max, prob.run.generator_dt_max)
    a = build_schedule(prob)
    b = build_schedule(paper_problem({"run.engine_rtol": 0.0}, t_end=20.0))
    assert np.array_equal(a.counts, b.counts) and np.array_equal(a.sub, b.sub)
    assert np.array_equal(a.h, b.h)


@pytest.mark.parametrize("arm_scheme", ["rk4", "ars443", "ars222"])
def test_each_modules_cap_is_its_model_at_half_the_tolerance(arm_scheme):
    for tol in (1e-3, 1e-6, 1e-9):
        prob = paper_problem({"run.engine_rtol": tol, "run.arm_scheme": arm_scheme})
        arm, gen = accuracy_caps(scheme(prob), tol)
        assert MODULE_II[arm_scheme].error(arm) == pytest.approx(tol / 2)
        assert MODULE_I.error(gen) == pytest.approx(tol / 2)
        caps = step_caps(prob)
        assert (caps.arm, caps.generator) == (arm, gen)
        assert caps.shared == min(arm, gen)


def test_a_model_of_several_power_laws_gives_the_step_of_the_one_that_binds():
    """RK4's Module II error falls as h^4 from 2.5e-4 s and only as h^2 below 2e-4 s
    (docs/model.md §7.4): the h^2 law decides the step under ~7e-8, the h^4 law above, so
    the caps at 1e-7 and looser are the h^4 law's alone."""
    rk4 = MODULE_II["rk4"]
    quartic, square = sorted(rk4.laws, key=lambda law: -law.order)
    for tol in (1e-3, 1e-6, 1e-7):
        assert rk4.step_for(tol / 2) == quartic.step_for(tol / 2)
    for tol in (1e-8, 1e-9):
        h = rk4.step_for(tol / 2)
        assert h == square.step_for(tol / 2) < quartic.step_for(tol / 2)
        assert rk4.binding(h) is square and rk4.error(h) == pytest.approx(tol / 2)
        assert quartic.error(h) < tol / 2


def test_every_scheme_of_the_registry_has_an_error_model():
    from engine.executors.schemes import SCHEMES

    for s in SCHEMES.values():
        arm, gen = accuracy_caps(s, 1e-6)
        assert 0 < arm < 1 and 0 < gen < 1, s.name


@pytest.mark.parametrize("arm_scheme", ["rk4", "ars443"])
def test_tighter_tolerances_take_more_steps_inside_the_stability_bounds(arm_scheme):
    prev = None
    for tol in (1e-3, 1e-5, 1e-7, 1e-9):
        prob = paper_problem({"run.engine_rtol": tol, "run.arm_scheme": arm_scheme},
                             t_end=20.0)
        sch, caps, run = build_schedule(prob), step_caps(prob), prob.run
        lower = np.minimum(arm_bound(prob, sch.seg_times[:-1]), arm_bound(prob, sch.seg_times[1:]))
        assert np.all(sch.arm_h <= np.minimum(run.step_safety * lower, caps.arm)
                      * (1 + SLACK))
        gen = np.minimum(generator_bound(prob, sch.seg_times[:-1]),
                         generator_bound(prob, sch.seg_times[1:]))
        limit = run.generator_safety if sch.sub.max() > 1 else run.step_safety
        assert np.all(sch.h <= np.minimum(limit * gen, caps.generator) * (1 + SLACK))
        total = int(sch.arm_counts.sum())
        if prev is not None:
            assert total > prev
        prev = total


@pytest.mark.parametrize("arm_scheme", ["rk4", "ars443"])
@pytest.mark.parametrize("tol", [1e-3, 1e-5, 1e-7])
def test_the_engine_meets_its_tolerance_against_the_reference(run_cached, arm_scheme, tol):
    """Over the 5 s of the cached reference: the largest error relative to each quantity's
    largest magnitude, φ, q and x̂, is at most engine_rtol."""
    ref = run_cached("leader-fteso", "reference")
    res = simulate(paper_problem({"run.engine_rtol": tol, "run.arm_scheme": arm_scheme}),
                   keep_frames=True)
    assert res.ok
    err = relative_errors(res.frames, ref.frames)
    assert err["err"] <= tol, err


def test_every_claims_verdict_is_unchanged_from_the_loosest_to_the_tightest():
    """The paper's case over 20 s: the verdict of each claim of docs/model.md §5 at
    engine_rtol 1e-3 and 1e-9 is the default run's."""
    def verdicts(extra):
        res = simulate(build_problem(load_scenario("paper", extra)))
        return [(c.section, c.definition, c.verdict)
                for c in evaluate(res.problem, res.metrics, res.failure)]

    default = verdicts({})
    assert verdicts({"run.engine_rtol": 1e-3}) == default
    assert verdicts({"run.engine_rtol": 1e-9}) == default


def test_a_fixed_step_and_a_tolerance_are_refused_in_one_line():
    with pytest.raises(ScenarioError, match=r"run.engine_rtol.*step_policy = 'stiffness'"):
        paper_problem({"run.engine_rtol": 1e-6, "run.step_policy": "fixed"})
    with pytest.raises(ScenarioError, match=r"run.engine_rtol"):
        paper_problem({"run.engine_rtol": 0.1})


def test_a_tolerance_too_tight_for_32_bit_step_indices_names_the_tolerance():
    prob = build_problem(load_scenario("paper", {"run.engine_rtol": 1e-10, "run.t_end": 2e5,
                                                 "run.sample_dt": 1.0}))
    with pytest.raises(ScenarioError, match=r"run.engine_rtol"):
        build_schedule(prob)


def test_same_bits_for_threads_and_modes_and_across_resume(tmp_path):
    assert_same_bits_for_threads_and_modes(tmp_path, "run.engine_rtol=1e-4")
    assert_resumes_bit_for_bit(tmp_path, [
        "paper", "--sample-dt", "0.01", "--checkpoint-every", "0.25",
        "--set", "run.engine_rtol=1e-4"], t_cut=0.5, t_end=1.0)


def test_validate_notes_a_tolerance_the_default_reference_cannot_judge():
    """The reference at its defaults errs by 1.9e-8 on the paper's case (docs/model.md §7.1):
    a stated tolerance under that gets a note with the keys that tighten the reference; a
    looser one, a tightened reference, or no tolerance, none."""
    from dataclasses import replace

    from engine.executors.accuracy import reference_note

    run = paper_problem().run
    note = reference_note(replace(run, engine_rtol=1e-9))
    assert note is not None and "1.9e-08" in note and "run.rtol=1e-12" in note
    assert reference_note(replace(run, engine_rtol=1e-7)) is None
    assert reference_note(replace(run, engine_rtol=0.0)) is None
    assert reference_note(replace(run, engine_rtol=1e-9, method="LSODA", rtol=1e-12)) is None
    assert reference_note(replace(run, engine_rtol=1e-9, rtol=1e-13, atol=1e-15)) is None


def test_validate_prints_the_note(capsys):
    from engine.cli import main

    main(["validate", "paper", "--t-end", "0.3", "--engine-rtol", "1e-9", "--quiet"])
    out = capsys.readouterr().out
    assert "note: engine_rtol 1e-09 is under the 1.9e-08" in out


def test_a_tolerance_on_a_plant_the_models_were_not_measured_on_gets_a_note(capsys):
    """The error models hold on the paper's two-link arms and on point masses; on paper3d's
    serial arms their steps end 13–42× over the tolerance (docs/model.md §7.4): `run` and
    `validate` say so for any other plant, and only where a tolerance is set."""
    from dataclasses import replace

    from engine.cli import main
    from engine.executors.accuracy import calibration_note

    run = paper_problem().run
    tol = replace(run, engine_rtol=1e-6)
    for models in (("two_link",), ("point_mass",), ("two_link", "point_mass")):
        assert calibration_note(tol, models) is None  # a mixed swarm of measured plants
    assert calibration_note(run, ("serial",)) is None  # no tolerance: the caps are the user's
    for models, named in ((("serial",), "serial"), (("point_mass", "serial"), "serial"),
                          (("serial", "two_link", "rotor"), "serial and rotor")):
        note = calibration_note(tol, models)
        assert note is not None and f"not promised on {named} agents" in note
        assert "run.dt_max" in note and "ppc-swarm validate" in note
    main(["run", "paper3d", "--t-end", "0.1", "--engine-rtol", "1e-6", "--quiet"])
    assert "note: engine_rtol 1e-06 is not promised on serial agents" in capsys.readouterr().out
    main(["run", "paper_point_mass", "--t-end", "0.1", "--engine-rtol", "1e-6", "--quiet"])
    assert "not promised" not in capsys.readouterr().out
    main(["run", "paper", "--set", 'arms.model=["two_link", "point_mass"]', "--set",  # mixed
          "arms.theta=[[1.0, 1.0, 0.5, 0.5, 0.1], [1.5]]", "--t-end", "0.05",
          "--engine-rtol", "1e-6", "--quiet"])
    assert "not promised" not in capsys.readouterr().out
    main(["validate", "paper3d", "--t-end", "0.05", "--engine-rtol", "1e-6", "--quiet"])
    assert "not promised on serial agents" in capsys.readouterr().out
