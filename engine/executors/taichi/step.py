"""The engine's kernels: one RK4 step, many serialized steps, a recorded sample, and the
right-hand side at one instant.

`rk4_step` is one classical RK4 step of the whole closed loop, its four stages unrolled
statically. Each stage is an edge loop (forces) followed by an agent loop (gather,
controller, plant, observer, RK4 update).
- Called at kernel top level (`step_parallel`), its loops run in parallel.
- Called inside a serialized loop (`steps_serial`), the same code runs many steps in one
  launch, which is what small n needs (docs/engine.md: launches dominate below ~10³
  agents).
Both execute the same arithmetic in the same order, so they give the same bits.

Guards: every stage checks both funnels at its input, and stage 0 also checks that the
state is finite, by integer atomics into ``status`` (flags, smallest culprit id, step and
stage). Once a flag is set, the later stages are skipped, so a crossing inside a step is
reported at that stage instead of turning into NaNs. The state is then not advanced,
except for the agents already updated when the last stage itself fails.

Every kernel takes the arrays as one argpack ``A`` (`layout.EngineArrays.pack`).
"""

import taichi as ti

from .blocks import DERIVATIVE, RECORD, agent_stage, edge_stage, time_scalars
from .layout import argpack_type
from .params import INT, REAL, STATUS

Arrays = argpack_type()


@ti.func
def _stage(stage: ti.template(), t, A: ti.template()):
    """One evaluation of the closed loop at time t: edge loop, then agent loop.

    A loop runs only if no flag was set before it. For stage 0 that is before the step,
    so both its loops run and every culprit of the step's start state is recorded; an
    evaluation (`RECORD`, `DERIVATIVE`) always runs. The flag is read once per loop, not
    per iteration, so a loop runs all its checks or none, whatever the scheduling: the
    culprits are the same for any thread count.
    """
    ts = time_scalars(t, A)
    gradient = A.ints[INT.gradient]
    inv_rho_g = 1.0 / ts[0]
    b = 0 if ti.static(stage == 0 or stage < 0) else 1
    edges_go = A.status[STATUS.flags] == 0 or ti.static(stage < 0)
    for e in range(A.ends.shape[0]):
        if edges_go:
            edge_stage(e, b, A, inv_rho_g, gradient, stage == RECORD)
    agents_go = A.status[STATUS.flags] == 0 or ti.static(stage < 0)
    if ti.static(stage == 0):
        agents_go = edges_go
    for i in range(A.vw.shape[0]):
        if agents_go:
            agent_stage(i, stage, ts, A)


@ti.func
def rk4_step(k, A: ti.template()):
    """One RK4 step from t = k dt; stages at t, t + dt/2, t + dt/2, t + dt."""
    dt = A.reals[REAL.dt]
    t = k * dt
    for stage in ti.static(range(4)):
        ts_t = t
        if ti.static(stage == 1 or stage == 2):
            ts_t = t + 0.5 * dt
        elif ti.static(stage == 3):
            ts_t = t + dt
        _stage(stage, ts_t, A)
        if A.status[STATUS.flags] != 0 and A.status[STATUS.step] < 0:
            A.status[STATUS.step] = k
            A.status[STATUS.stage] = stage


@ti.kernel
def step_parallel(k: ti.i32, A: Arrays):
    """One RK4 step from step k, every loop parallel over edges or agents."""
    rk4_step(k, A)


@ti.kernel
def steps_serial(k0: ti.i32, count: ti.i32, A: Arrays):
    """``count`` RK4 steps from step k0 in one launch on one thread; stops at a guard."""
    ti.loop_config(serialize=True)
    for s in range(count):
        if A.status[STATUS.flags] == 0:
            rk4_step(k0 + s, A)


@ti.kernel
def record(k: ti.i32, A: Arrays):
    """Evaluate the closed loop at the state of step k into the record arrays, with guards."""
    _stage(RECORD, k * A.reals[REAL.dt], A)
    if A.status[STATUS.flags] != 0 and A.status[STATUS.step] < 0:
        A.status[STATUS.step] = k
        A.status[STATUS.stage] = 0


@ti.kernel
def evaluate(t: float, A: Arrays):
    """f(t, y) of the state in buffer 0 into buffer 2 of every state array (with guards):
    the engine's right-hand side at one instant, for tests against `engine.model`."""
    _stage(DERIVATIVE, t, A)
