"""An imperfect world (docs/model.md §9): a sampled, noisy, rounded sensor [D13] and
saturated actuators [D14], each on alone and all together, on both executors; the noise
realisation shared bit for bit; off, the kernels are today's."""

from __future__ import annotations

import numpy as np
import pytest

from engine.analysis.compare import validate
from engine.errors import ScenarioError
from engine.executors.schedule import scheme
from engine.model.sensing import measure
from engine.runner import simulate

from .conftest import (
    assert_resumes_bit_for_bit,
    assert_same_bits_for_threads_and_modes,
    paper_problem,
)

#: Each item alone, then all together (a digital controller shares its instants with the
#: sensor). Module II's step at most 1e-4 s: at the default 3.5e-4 s the engine's x̂ is
#: 2e-6 off the reference after 2 s with noise (the innovation jumps at every instant, and
#: sig^a is not smooth where it crosses 0). The clip's kinks fall inside steps and cost a
#: fixed-order step more: x̂ 2e-6 off at 1e-4 s, 6.5e-7 at 5e-5 s, 7.8e-8 at 2.5e-5 s.
FINE = {"run.dt_max": 1e-4}
KINKED = {"run.dt_max": 2.5e-5}
ITEMS = {
    "noise": {"sensing.noise": 1e-3, **FINE},
    "quantum": {"sensing.quantum": 1e-3, **FINE},
    "sampled": {"sensing.period": 2e-3, **FINE},
    "saturation": {"actuation.tau_max": 2.0, "observer.input": "commanded", **KINKED},
    "mixed periods": {"controller.sample_period": 3e-3, "sensing.period": 2e-3,
                      "sensing.noise": 1e-3, **FINE},
    "all": {"controller.sample_period": 1e-3, "sensing.noise": 1e-3,
            "sensing.quantum": 5e-4, "actuation.tau_max": 20.0,
            "observer.input": "commanded", **FINE},
}


@pytest.mark.parametrize("item", list(ITEMS))
def test_engine_matches_the_reference_with_each_item_and_all(item):
    """φ, q and x̂ within 1e-6 over 2 s (the full 20 s: scaling/imperfect.py)."""
    val = validate(paper_problem(ITEMS[item], t_end=2.0, sample_dt=0.01))
    assert val.ok, [(d.name, d.max_abs, d.scaled) for d in val.differences]
    held = {d.name: d.max_abs for d in val.differences if d.name in ("phi", "q", "xhat")}
    assert max(held.values()) <= 1e-6, held
    frames = val.results["taichi"].frames
    if "actuation.tau_max" in ITEMS[item]:  # the clip acts
        tau = np.stack([f.tau for f in frames])
        assert np.abs(tau).max() == ITEMS[item]["actuation.tau_max"]
    # every item changes the run
    plain = simulate(paper_problem(t_end=2.0, sample_dt=0.01), "taichi", keep_frames=True)
    assert not np.allclose(plain.frames[-1].xhat, frames[-1].xhat, rtol=0, atol=1e-9)


def test_validate_names_the_steps_the_executors_agree_at_with_imperfections_on(capsys):
    """At the defaults' steps an imperfect run's x̂ can miss 1e-6 (the innovation jumps at
    each sensor instant, the views at each arrival): `validate` says at which steps the
    executors were measured to agree, only where an imperfection is on and the steps are not
    those; a tolerance's steps, fitted without imperfections, are not promised."""
    from engine.cli import main
    from engine.executors.accuracy import IMPERFECT_DT_MAX, imperfect_note

    assert imperfect_note(paper_problem()) is None  # the paper's exact world
    for keys, said in (({"sensing.noise": 1e-3}, "a sampled sensor"),
                       ({"comms.period": 1e-3}, "sampled links"),
                       ({"comms.delay": 5e-3}, "continuous delayed links"),
                       ({"actuation.tau_max": 20.0, "sensing.period": 2e-3},
                        "a sampled sensor and a torque clip")):
        note = imperfect_note(paper_problem(keys))
        assert note is not None and note.startswith(f"note: with {said} on, "), note
        assert note.endswith(f"--set run.dt_max={IMPERFECT_DT_MAX:g}"), note
        assert ("torque clip's kinks" in note) == ("actuation.tau_max" in keys), note
        assert imperfect_note(paper_problem({**keys, **FINE})) is None
        tol = imperfect_note(paper_problem({**keys, **FINE, "run.engine_rtol": 1e-6}))
        assert tol is not None and "engine_rtol 1e-06 is not promised" in tol, tol
    main(["validate", "paper", "--t-end", "0.05", "--set", "sensing.noise=1e-3", "--quiet"])
    assert "note: with a sampled sensor on, the engine's steps" in capsys.readouterr().out
    main(["validate", "paper", "--t-end", "0.05", "--set", "sensing.noise=1e-3",
          "--set", "run.dt_max=1e-4", "--quiet"])
    assert "note: with" not in capsys.readouterr().out


def test_applied_input_saturation_stops_both_executors_at_the_same_crossing():
    """[D14]'s default observer input: the clip costs the funnel, found by both at once."""
    prob = paper_problem({"actuation.tau_max": 2.0}, t_end=0.3, sample_dt=0.01)
    runs = {b: simulate(prob, b, keep_frames=True) for b in ("reference", "taichi")}
    engine = runs["taichi"].failure
    assert engine is not None and engine.kind == "tracking funnel", engine
    ref = runs["reference"].failure
    assert ref is not None and ref.kind in ("tracking funnel", "solver"), ref
    assert abs(engine.time - ref.time) < 1e-3, (engine, ref)
    if ref.kind == "tracking funnel":
        assert (ref.agent, ref.joint) == (engine.agent, engine.joint)
    # the clip named, not the explicit step's cure, which a saturated run cannot take
    assert engine.detail.startswith("τ clipped to ±actuation.tau_max = 2 N·m"), engine
    for a, b in zip(runs["reference"].frames, runs["taichi"].frames, strict=False):
        np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-6)


def test_the_clips_hint_is_in_the_plants_unit_of_force():
    """A point mass's τ is a force: the hint names its limit in N, an arm's in N·m."""
    from engine import build_problem, load_scenario
    from engine.executors.base import clip_hint

    for name, unit in (("paper", "N·m"), ("paper_point_mass", "N")):
        prob = build_problem(load_scenario(name, {"actuation.tau_max": 3.0}))
        assert clip_hint(prob).startswith(f"τ clipped to ±actuation.tau_max = 3 {unit}; "), name


def test_the_engine_draws_the_references_noise_bit_for_bit():
    """The engine's held reading at its last instant is `sensing.measure` of its own q there:
    the same draws, the same rounding, bit for bit."""
    from engine.executors.taichi.executor import TaichiExecutor

    prob = paper_problem({"sensing.noise": 0.01, "sensing.quantum": 1e-3}, t_end=0.05,
                         sample_dt=0.01)
    ex = TaichiExecutor(prob)
    for _ in ex.frames():
        pass
    state = ex.state()
    last = prob.time.n_steps // prob.time.instant_every  # t_end is an instant
    np.testing.assert_array_equal(state["y_held"], measure(state["q"], last, prob.sensing))
    assert not np.array_equal(state["y_held"], np.round(state["q"], 3))  # the noise is there


def test_a_checkpoint_between_sensor_instants_resumes_bit_for_bit(tmp_path):
    assert_resumes_bit_for_bit(tmp_path, [
        "paper", "--sample-dt", "0.001", "--checkpoint-every", "0.25",
        "--set", "sensing.noise=0.001", "--set", "sensing.period=0.003",
        "--set", "actuation.tau_max=30", "--set", "observer.input='commanded'"],
        t_cut=0.5, t_end=1.0)  # 0.5: mid-period


def test_one_and_two_threads_and_both_modes_draw_the_same_noise(tmp_path):
    assert_same_bits_for_threads_and_modes(tmp_path, "sensing.noise=0.01")


def test_off_the_kernels_and_the_schedule_are_todays():
    """Nothing set: the exact sensor and ideal actuators, no sampling instants, Module I on
    its own step; a sensor period alone: instants, and one shared step."""
    from engine.executors.taichi.executor import TaichiExecutor

    prob = paper_problem(t_end=0.1)
    assert not prob.sensing.sampled and not prob.actuation.saturated
    assert prob.time.instant_every == 0 and scheme(prob).substeps
    v = TaichiExecutor(prob).variant
    assert (type(v.sensor).__name__, type(v.actuator).__name__) == (
        "ExactSensorForm", "IdealActuatorForm")
    assert not v.latches
    sensed = paper_problem({"sensing.noise": 1e-3}, t_end=0.1)
    assert sensed.time.instant_every == 10 and not scheme(sensed).substeps  # 1 ms of 0.1 ms
    both = paper_problem({"sensing.noise": 1e-3, "sensing.period": 2e-3,
                          "controller.sample_period": 3e-3}, t_end=0.1)
    assert (both.time.sense_every, both.time.control_every, both.time.instant_every) == (
        20, 30, 10)


@pytest.mark.parametrize(("overrides", "key"), [
    ({"sensing.noise": -1e-3}, "sensing.noise"),
    ({"sensing.period": 1.5e-4}, "sensing.period"),
    ({"actuation.tau_max": 0.0}, "actuation.tau_max"),
    ({"observer.input": "measured"}, "observer.input"),
])
def test_bad_imperfections_are_refused_by_name(overrides, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        paper_problem(overrides, t_end=0.1)


def test_saturation_with_an_implicit_module_ii_is_refused():
    from engine.executors.taichi.executor import TaichiExecutor

    with pytest.raises(ScenarioError, match=r"actuation\.tau_max.*arm_scheme"):
        TaichiExecutor.check(paper_problem({"actuation.tau_max": 5.0,
                                            "run.arm_scheme": "ars443"}, t_end=0.1))
