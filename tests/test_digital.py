"""``controller.sample_period``: a digital controller whose u and τ are computed at each
control instant and held between them (docs/model.md §3.4), the same in both executors,
resumable bit for bit from a checkpoint between two instants, and refused or reported
clearly where it cannot work."""

from __future__ import annotations

import numpy as np
import pytest

from engine.analysis.compare import validate
from engine.cli import main
from engine.errors import ScenarioError
from engine.runner import simulate

from .conftest import assert_resumes_bit_for_bit, paper_problem


@pytest.mark.parametrize(("period", "sample_dt"), [(1e-3, 0.01), (3e-3, 1e-3), (7e-4, 0.01)])
def test_engine_matches_reference_with_a_held_torque(period, sample_dt):
    """1 ms: ten instants per sample; 3 ms: samples between instants (τ held across them);
    0.7 ms: instants prime to the samples, each interval cut into a head, a body of whole
    periods and a tail (`schedule.segment_grid`)."""
    prob = paper_problem({"controller.sample_period": period}, t_end=1.0, sample_dt=sample_dt)
    val = validate(prob)
    assert val.ok, [(d.name, d.max_abs) for d in val.differences]
    for res in val.results.values():
        tau = np.stack([f.tau for f in res.frames])  # [T, n, 2]
        u = np.stack([f.u for f in res.frames])
        if period > sample_dt:  # samples at 0, 1, 2 ms share the output latched at 0
            np.testing.assert_array_equal(tau[1], tau[0])
            np.testing.assert_array_equal(u[2], u[0])
            assert not np.array_equal(tau[3], tau[2])  # t = 3 ms: a new instant
        else:
            assert not np.array_equal(tau[1], tau[0])
    # the held torque differs from the continuous controller's
    cont = simulate(paper_problem(t_end=1.0, sample_dt=0.01), "taichi", keep_frames=True)
    assert not np.allclose(cont.frames[-1].tau, val.results["taichi"].frames[-1].tau)


def test_a_checkpoint_between_instants_resumes_bit_for_bit(tmp_path):
    assert_resumes_bit_for_bit(tmp_path, [
        "paper", "--sample-dt", "0.001", "--checkpoint-every", "0.25",
        "--set", "controller.sample_period=0.003"], t_cut=0.5, t_end=1.0)  # 0.5: mid-period


def test_bad_periods_are_refused_before_any_compute(capsys):
    with pytest.raises(ScenarioError, match=r"controller\.sample_period.*whole multiple"):
        paper_problem({"controller.sample_period": 1.5e-4})
    with pytest.raises(ScenarioError, match=r"controller\.sample_period"):
        paper_problem({"controller.sample_period": -0.01})
    from engine.executors.taichi.executor import TaichiExecutor

    with pytest.raises(ScenarioError, match=r"arm_scheme"):
        TaichiExecutor.check(paper_problem({"controller.sample_period": 0.001,
                                            "run.arm_scheme": "ars443"}))
    assert main(["run", "paper", "--set", "controller.sample_period=0.00015",
                 "--t-end", "0.1", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "controller.sample_period" in err[0], err


@pytest.mark.parametrize("backend", ["taichi", "reference"])
def test_a_period_too_long_for_the_funnel_stops_with_its_period(backend):
    prob = paper_problem({"controller.sample_period": 0.05}, t_end=2.0, sample_dt=0.01)
    res = simulate(prob, backend)
    f = res.failure
    assert f is not None and f.kind == "tracking funnel", f
    assert "controller.sample_period = 0.05 s" in f.describe()
    assert 0.0 < f.time < 2.0


def test_parallel_mode_latches_like_serial_mode_and_rk4_agrees():
    """The parallel path latches from Python between step launches, the serial one inside
    its kernel: the same bits. The whole-loop RK4 holds the same output as the cascade."""
    ov = {"controller.sample_period": 0.003}
    runs = [simulate(paper_problem({**ov, "run.engine_mode": mode}, t_end=0.3,
                                   sample_dt=0.001), "taichi", keep_frames=True)
            for mode in ("serial", "parallel")]
    assert all(r.failure is None for r in runs)
    for fa, fb in zip(runs[0].frames, runs[1].frames, strict=True):
        for name in ("q", "dq", "xhat", "tau", "u"):
            np.testing.assert_array_equal(getattr(fa, name), getattr(fb, name), err_msg=name)
    val = validate(paper_problem({**ov, "run.integrator": "rk4"}, t_end=0.3, sample_dt=0.001))
    assert val.ok, [(d.name, d.max_abs) for d in val.differences]
