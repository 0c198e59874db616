"""The Taichi engine against the scipy reference, its guards, and its determinism."""

from __future__ import annotations

import numpy as np
import pytest

from engine import ScenarioError, build_problem, load_scenario
from engine.analysis.compare import compare
from engine.errors import SimulationError
from engine.executors.taichi.executor import TaichiExecutor
from engine.runner import simulate

from .conftest import VARIANTS, paper_problem

#: f64 agreement required by the engine issue on t in [0, 5], dt = 1e-4.
ABS_TOL = 1e-6


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_engine_matches_reference_at_every_sample(variant, run_cached):
    ref = run_cached(variant, "reference")
    eng = run_cached(variant, "taichi")
    assert ref.ok and eng.ok
    assert len(ref.frames) == len(eng.frames) == 101
    for a, b in zip(ref.frames, eng.frames, strict=True):
        assert a.step == b.step and a.time == b.time
        for name in ("phi", "q", "xhat"):
            err = np.abs(getattr(a, name) - getattr(b, name)).max()
            assert err <= ABS_TOL, f"{variant}: {name} differs by {err:.3g} at t = {a.time}"
    diffs = {d.name: d for d in compare(ref.frames, eng.frames)}
    assert all(d.passes(ABS_TOL) for d in diffs.values()), diffs


def test_engine_holds_every_funnel_over_the_paper_horizon():
    """Full 20 s of the paper case on the engine: every sample inside both funnels."""
    prob = paper_problem(t_end=20.0, sample_dt=0.01)
    result = simulate(prob, backend="taichi", keep_frames=True)
    assert result.ok, result.failure
    assert len(result.frames) == 2001
    for f in result.frames:
        lam = f.edge_varpi / f.rho_gen
        assert np.all(lam > -prob.edges.h_lo) and np.all(lam < prob.edges.h_hi)
        assert np.all(f.edge_dist > prob.edges.r) and np.all(f.edge_dist < prob.edges.R)
        assert np.all(np.abs(f.s) < f.rho)
    assert result.metrics.generator_margin > 0 and result.metrics.tracking_margin > 0


def test_serial_and_parallel_kernels_give_identical_bits():
    frames = {}
    for mode in ("serial", "parallel"):
        prob = paper_problem({"run.engine_mode": mode}, t_end=0.5)
        frames[mode] = simulate(prob, backend="taichi", keep_frames=True).frames
    for a, b in zip(frames["serial"], frames["parallel"], strict=True):
        for name in ("phi", "q", "dq", "xhat", "tau", "s"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_two_runs_with_the_same_seed_are_bit_identical():
    runs = [simulate(paper_problem(t_end=0.5), backend="taichi", keep_frames=True)
            for _ in range(2)]
    for a, b in zip(runs[0].frames, runs[1].frames, strict=True):
        assert np.array_equal(a.q, b.q) and np.array_equal(a.xhat, b.xhat)


def test_tracking_funnel_crossing_stops_with_time_agent_and_joint():
    """At k = 0.01 an explicit step crosses the funnel (the reference does not: a step
    artefact, see the next test); the failure names the time, agent and joint."""
    prob = paper_problem({"controller.k": 0.01}, t_end=1.0)
    result = simulate(prob, backend="taichi", keep_frames=True)
    f = result.failure
    assert f is not None and f.kind == "tracking funnel"
    assert (f.agent, f.joint) == (3, 0)
    assert 0.168 < f.time < 0.169
    assert "ars443" in f.describe()  # the hint to the funnel-preserving scheme
    # frames stop before the failure; the last written one is good
    assert result.frames[-1].time < f.time
    assert np.all(np.abs(result.frames[-1].s) < result.frames[-1].rho)
    # the same crossing in parallel mode: same time and culprit
    par = simulate(paper_problem({"controller.k": 0.01, "run.engine_mode": "parallel"},
                                 t_end=1.0), backend="taichi")
    assert (par.failure.time, par.failure.agent, par.failure.joint) == (f.time, 3, 0)


@pytest.mark.parametrize("scheme", ["ars443", "ars222"])
def test_imex_keeps_the_funnel_where_rk4_crosses_it(scheme):
    """The same k = 0.01 case completes under the IMEX Module II, at steps of 10⁻³ (2.5 x the
    RK4 step that crossed): every sample inside the funnel, as the reference's."""
    ov = {"controller.k": 0.01, "run.arm_scheme": scheme, "run.dt_max": 1e-3}
    result = simulate(paper_problem(ov, t_end=1.0), backend="taichi", keep_frames=True)
    assert result.ok, result.failure
    assert result.stats.h_max == pytest.approx(1e-3)
    assert all(np.all(np.abs(f.s) < f.rho) for f in result.frames)
    ref = simulate(paper_problem({"controller.k": 0.01}, t_end=1.0), backend="reference")
    assert ref.ok


def test_imex_keeps_the_funnel_at_steps_past_rk4s_bound():
    """The paper's 20 s at dt_max 10⁻², IMEX: the steps (set by the generator's bound, 1.4e-3
    late) lie above RK4's bound 2.785 ϱ_∞²/k = 5.0e-4, every sample inside both funnels."""
    ov = {"run.arm_scheme": "ars443", "run.dt_max": 1e-2}
    prob = paper_problem(ov, t_end=20.0, sample_dt=0.05)
    result = simulate(prob, backend="taichi", keep_frames=True)
    assert result.ok, result.failure
    assert result.stats.h_min > 2.785 * 0.03**2 / 5.0
    assert all(np.all(np.abs(f.s) < f.rho) for f in result.frames)
    assert result.metrics.tracking_margin > 0


@pytest.mark.parametrize("mode", ["serial", "parallel"])
def test_injected_nan_stops_with_the_agent(mode):
    prob = paper_problem({"run.engine_mode": mode}, t_end=1.0, sample_dt=0.1)
    run = TaichiExecutor(prob, batch=1)  # the state after a yielded frame is that frame's
    frames = []
    with pytest.raises(SimulationError) as info:
        for frame in run.frames():
            frames.append(frame)
            if len(frames) == 3:
                q = run.arrays.q.to_numpy()
                q[0, 2, 1] = np.nan
                run.arrays.q.from_numpy(q)
    f = info.value.failure
    assert f.kind == "non-finite state" and f.agent == 2
    assert f.time == pytest.approx(0.2)
    assert len(frames) == 3


@pytest.mark.parametrize("mode", ["serial", "parallel"])
def test_agent_moved_out_of_its_edge_funnel_stops_with_the_edge(mode):
    prob = paper_problem({"run.engine_mode": mode}, t_end=1.0, sample_dt=0.1)
    run = TaichiExecutor(prob, batch=1)
    with pytest.raises(SimulationError) as info:
        for k, _frame in enumerate(run.frames()):
            if k == 1:
                phi = run.arrays.phi.to_numpy()
                phi[0, 3] = phi[0, 3] + 20.0  # agent 3 far beyond R_ij of edges 2 and 4
                run.arrays.phi.from_numpy(phi)
    f = info.value.failure
    assert f.kind == "generator funnel" and f.edge == 2  # edge (0, 3), the smallest id
    # the cascade's first check of the moved φ is its first edge loop, at t + h/2
    assert 0.1 <= f.time <= 0.1 + run.stats.h_max


def test_dt_too_large_is_refused_before_the_run_and_auto_picks_a_stable_one():
    fixed = {"run.step_policy": "fixed"}
    with pytest.raises(ScenarioError) as info:
        simulate(build_problem(load_scenario("paper", {"run.dt": 1e-3, **fixed})),
                 backend="taichi")
    msg = str(info.value)
    assert "run.dt" in msg and "stability bound" in msg
    prob = build_problem(load_scenario("paper", {"run.dt": "auto", "run.t_end": 2.0, **fixed}))
    assert prob.time.dt < prob.stiffness.rk4_dt_max
    assert simulate(prob, backend="taichi").ok


@pytest.mark.parametrize(("scenario", "diagonal"), [("paper", np.sqrt(2.0)), ("paper_folded", 0.0)])
def test_d10_reading_decides_whether_the_square_folds(scenario, diagonal):
    """With the revised [D10] the formation converges to the square (agents 1 and 3 end a
    diagonal apart); with the first reading to the folded square (they meet)."""
    prob = build_problem(load_scenario(scenario, {"run.t_end": 6.0, "run.sample_dt": 6.0,
                                                  "generator.velocity_mode": "broadcast"}))
    res = simulate(prob, backend="taichi", keep_frames=True)
    assert res.ok and res.metrics.formation_error_final < 1e-3
    phi = res.frames[-1].phi
    assert np.linalg.norm(phi[1] - phi[3]) == pytest.approx(diagonal, abs=2e-3)


@pytest.mark.parametrize("variant", ["leader-fteso", "leader-leso"])
def test_imex_cascade_matches_reference_at_every_sample(variant, run_cached):
    """ARS(4,4,3) at steps of at most 2·10⁻⁴ stays within 10⁻⁶ of the reference in φ, q, x̂."""
    from .conftest import VARIANTS

    ref = run_cached(variant, "reference")
    ov = {**VARIANTS[variant], "run.arm_scheme": "ars443", "run.dt_max": 2e-4}
    eng = simulate(paper_problem(ov), backend="taichi", keep_frames=True)
    assert eng.ok, eng.failure
    for a, b in zip(ref.frames, eng.frames, strict=True):
        for name in ("phi", "q", "xhat"):
            err = np.abs(getattr(a, name) - getattr(b, name)).max()
            assert err <= ABS_TOL, f"{variant}: {name} differs by {err:.3g} at t = {a.time}"


def test_cascade_rk4_is_the_whole_loop_rk4_in_registers():
    """Module II by RK4 on Module I's stages performs the whole-loop RK4's arithmetic: the two
    integrators agree to rounding over a second of the paper's case, on the same steps."""
    runs = [simulate(paper_problem({"run.integrator": integ, "run.generator_step": "shared"},
                                   t_end=1.0), backend="taichi", keep_frames=True)
            for integ in ("cascade", "rk4")]
    assert runs[0].stats.steps == runs[1].stats.steps
    for a, b in zip(runs[0].frames, runs[1].frames, strict=True):
        for name in ("phi", "q", "dq", "xhat"):
            assert np.allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-12), name


#: A point-mass swarm (its own switch, 4096), and a mix of point masses and two-link arms:
#: a mix has no switch of its own, even of plants that have one (`SERIAL_BELOW`, 1536).
POINT_MASSES = {"arms.model": "point_mass", "arms.theta": [[1.5]]}
MIXED = {"arms.model": ["point_mass", "two_link"],
         "arms.theta": [[1.5], [0.91, 1.26, 0.22, 1.27, 0.58]]}


@pytest.mark.parametrize(("keys", "n", "mode"), [
    ({}, 3000, "serial"),  # the two-link arm's own switch (4096)
    ({}, 5000, "parallel"),
    (POINT_MASSES, 3000, "serial"),
    (POINT_MASSES, 5000, "parallel"),
    (MIXED, 3000, "parallel"),
    (MIXED, 1000, "serial"),
    ({"run.engine_mode": "parallel"}, 3000, "parallel"),  # asked for, kept
    ({"run.engine_mode": "serial"}, 5000, "serial"),
])
def test_auto_mode_switches_at_the_plants_measured_crossover(keys, n, mode):
    from engine.executors.taichi.executor import choose_mode

    prob = build_problem(load_scenario("sheet", {"graph.n": n, "run.t_end": 0.1,
                                                 "run.sample_dt": 0.1, **keys}))
    assert choose_mode(prob) == mode


@pytest.mark.parametrize("keys", [
    {},
    {"run.arm_scheme": "ars443"},
    {"run.integrator": "rk4"},
    {"run.step_policy": "fixed", "run.dt": 1e-4, "run.generator_substeps": 4},
    {"comms.period": 0.0015, "comms.delay": 0.0042, "comms.loss": 0.2},
    {"controller.k": 0.01},
], ids=["cascade", "imex", "whole-loop rk4", "substeps", "sampled links", "a crossing"])
def test_steps_per_launch_give_the_same_bits(keys):
    """Parallel mode's launches of several steps (`steps_parallel`, ``unroll``) give the
    frames and the failure of one step per launch: for each scheme, with latches between
    steps (sampled links), and where a guard fails inside a launch (k = 0.01 crosses the
    tracking funnel at 0.168 s). Two steps per launch (the default is `STEPS_PER_LAUNCH`,
    the same code unrolled further) leave a remainder before some latches and interval
    ends."""
    runs = {}
    for unroll in (1, 2):
        prob = paper_problem({**keys, "run.engine_mode": "parallel"}, t_end=0.2)
        ex = TaichiExecutor(prob, unroll=unroll)
        frames, failure = [], None
        try:
            frames.extend(ex.frames())
        except SimulationError as e:
            failure = e.failure
        runs[unroll] = (frames, failure)
    (one, fail), (frames, failure) = runs[1], runs[2]
    assert (fail is not None) == ("controller.k" in keys), fail
    assert failure == fail
    assert len(frames) == len(one)
    for a, b in zip(one, frames, strict=True):
        for name in ("phi", "q", "dq", "xhat", "tau", "s"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), (a.time, name)


def test_long_runs_on_basic_passes_launch_several_parallel_steps():
    """`choose_unroll`: `STEPS_PER_LAUNCH` steps per launch in parallel mode from
    `UNROLL_FROM_STEPS` steps on, one below, in serial mode and under Taichi's advanced IR
    passes (whose compile of the unrolled kernel is not paid back)."""
    from engine.executors.taichi.executor import (
        STEPS_PER_LAUNCH,
        UNROLL_FROM_STEPS,
        choose_unroll,
    )

    long = UNROLL_FROM_STEPS
    assert STEPS_PER_LAUNCH > 1
    assert choose_unroll("parallel", long, advanced=False) == STEPS_PER_LAUNCH
    assert choose_unroll("parallel", long - 1, advanced=False) == 1
    assert choose_unroll("serial", 10 * long, advanced=False) == 1
    assert choose_unroll("parallel", 10 * long, advanced=True) == 1
