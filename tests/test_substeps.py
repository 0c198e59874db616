"""Module I on its own step with Module II on substeps of it (docs/model.md §7.2–7.3)."""

import numpy as np
import pytest

from engine import ScenarioError, build_problem, load_scenario
from engine.executors.schedule import arm_bound, build_schedule, generator_bound
from engine.runner import simulate

from .conftest import paper_problem

#: Relative slack of the bound checks (the counts come from floating-point divisions).
SLACK = 1e-9


def _lower_ends(bound: np.ndarray) -> np.ndarray:
    return np.minimum(bound[:-1], bound[1:])


@pytest.mark.parametrize(("scenario", "extra"), [
    ("paper", {}),
    # 2.5× the generator's gain: a generator stiffer than the arms late in the run
    ("random", {"graph.n": 200, "generator.gain": 0.5}),
])
def test_schedule_keeps_both_modules_inside_their_bounds(scenario, extra):
    """Every interval: Module II's step within step_safety × its bound and dt_max; Module I's
    (sub Module II steps) within generator_safety × its bound and generator_dt_max."""
    prob = build_problem(load_scenario(scenario, {"run.t_end": 20.0, **extra}))
    run, sch = prob.run, build_schedule(prob)
    h_arm = sch.h / sch.sub
    assert np.all(h_arm <= np.minimum(run.step_safety * _lower_ends(arm_bound(prob, sch.seg_times)),
                                      run.dt_max) * (1 + SLACK))
    assert np.all(sch.h <= np.minimum(
        run.generator_safety * _lower_ends(generator_bound(prob, sch.seg_times)),
        run.generator_dt_max) * (1 + SLACK))
    assert sch.sub.max() >= 2
    if scenario == "random":  # where Module I is the stiffer both take its steps
        stiff = generator_bound(prob, sch.seg_times[-1]) < arm_bound(prob, sch.seg_times[-1])
        assert stiff and sch.sub[-1] == 1


def test_forced_substeps_are_refused_in_one_line_where_they_cannot_hold():
    fixed = {"run.step_policy": "fixed", "run.dt": 1e-4, "run.sample_dt": 0.01}
    with pytest.raises(ScenarioError, match=r"run.generator_substeps.*must divide the 100"):
        build_schedule(paper_problem({**fixed, "run.generator_substeps": 3}))
    with pytest.raises(ScenarioError, match=r"run.generator_substeps.*above its stability"):
        build_schedule(paper_problem({**fixed, "run.generator_substeps": 25}, t_end=20.0))
    sch = build_schedule(paper_problem({**fixed, "run.generator_substeps": 4}))
    assert np.all(sch.sub == 4) and np.allclose(sch.h, 4e-4)


def test_own_step_takes_fewer_steps_of_module_one_and_agrees_with_the_shared_step():
    """Over 2 s of the paper's case both steppings stay within 10⁻⁶ of each other in φ, q, x̂
    (each is within that of the reference: test_engine); Module I takes half the steps."""
    own = simulate(paper_problem(t_end=2.0), backend="taichi", keep_frames=True)
    shared = simulate(paper_problem({"run.generator_step": "shared"}, t_end=2.0),
                      backend="taichi", keep_frames=True)
    assert own.ok and shared.ok
    # Module II's count rounded up to a multiple of the substeps (143 → 144 per interval)
    assert shared.stats.steps == shared.stats.arm_steps
    assert shared.stats.steps <= own.stats.arm_steps <= 1.01 * shared.stats.steps
    assert own.stats.steps * 2 <= own.stats.arm_steps
    for a, b in zip(own.frames, shared.frames, strict=True):
        for name in ("phi", "q", "xhat"):
            assert np.abs(getattr(a, name) - getattr(b, name)).max() < 1e-6, name


@pytest.mark.parametrize("mode", ["serial", "parallel"])
def test_a_crossing_inside_the_substeps_is_timed_at_its_stage(mode):
    """At k = 0.01 an explicit step crosses the funnel; under the own step the failure's time
    is a stage time of a Module II substep (a multiple of half its step) and its culprit the
    one the shared step names."""
    prob = paper_problem({"controller.k": 0.01, "run.engine_mode": mode}, t_end=1.0)
    sch = build_schedule(prob)
    res = simulate(prob, backend="taichi")
    f = res.failure
    assert f is not None and f.kind == "tracking funnel" and (f.agent, f.joint) == (3, 0)
    j = int(np.searchsorted(sch.seg_times, f.time)) - 1
    half = sch.h[j] / sch.sub[j] / 2
    k = (f.time - sch.seg_times[j]) / half
    assert k == pytest.approx(round(k), abs=1e-6)
    assert 0.16 < f.time < 0.17


@pytest.mark.parametrize("plants", [("two_link",), ("serial",), ("two_link", "serial")])
def test_kinematics_near_matches_the_library(plants):
    """The stages' sin and cos by the addition formulas and Taylor series agree with the
    library's to 2 ulp for |δ| ≤ 1/8, and are the library's beyond (each plant's form, and
    a mixed swarm's side-by-side kinematics)."""
    import taichi as ti

    from engine.model.plants.trig_ti import NEAR_ANGLE
    from engine.taichi_runtime import ensure_runtime

    ensure_runtime("f64")
    from engine.executors.taichi.variant import variant

    form = variant(2, 2, "ppc", plants, False).plant
    width = form.kin_width

    @ti.kernel
    def differences(form: ti.template(), q0: ti.types.ndarray(), q: ti.types.ndarray(),
                    out: ti.types.ndarray()):
        for i in range(q.shape[0]):
            a = ti.Vector([q0[i, 0], q0[i, 1]])
            b = ti.Vector([q[i, 0], q[i, 1]])
            near = form.kinematics_near(form.kinematics(a), a, b)
            exact = form.kinematics(b)
            for c in ti.static(range(width)):
                out[i, c] = near[c] - exact[c]

    rng = np.random.default_rng(3)
    q0 = rng.uniform(-4.0, 4.0, size=(4000, 2))
    delta = rng.uniform(-NEAR_ANGLE, NEAR_ANGLE, size=q0.shape) * np.logspace(-8, 0, 4000)[:, None]
    delta[-5:] = [[0.2, 0.0], [0.0, -0.3], [1.0, 1.0], [NEAR_ANGLE, -NEAR_ANGLE], [0.0, 0.0]]
    out = np.zeros((4000, width))
    differences(form, q0, q0 + delta, out)
    assert np.abs(out).max() < 4.5e-16
