"""The engine's kernels: a step of either integrator, whole sample intervals with their
records, a record, the cascade's priming evaluation, and the right-hand side at one instant.

The kernels take the scheme (`engine.executors.schemes.Scheme`) as a compile-time ``S``:
- the whole-loop RK4 (``S.whole_loop``): one classical RK4 step of the whole closed loop,
  its four stages unrolled statically; each stage is an edge loop (forces) followed by an
  agent loop (gather, controller, plant, observer, RK4 update).
- the cascade (docs/model.md §7.2, Module II by ``S.tableau``): Module I by RK4 on its own
  (an agent loop that reuses the step's first slope, three edge + agent loops), then one
  edge loop at the new φ that gives ς(t1), the next step's first slope (first same as
  last). Module II's whole step runs per agent in registers: by RK4 inside the third agent
  loop (`cascade.module2_rk4`), by RK4 on ``sub`` substeps inside the last one
  (`cascade.module2_rk4_substeps`, Module I on its own step), or by an IMEX tableau inside
  the last one (`cascade.module2_imex`).

Called at kernel top level (`step_parallel`, or `steps_parallel`, several steps unrolled at
compile time, each one's loops still at the top level), a step's loops run in parallel; a
launch's cost in Python (Taichi sets every ndarray of the argpack) is then paid once for
the steps it takes. Called inside
a serialized loop (`advance_serial`), the same code runs many steps in one launch, which is
what small n needs (docs/engine.md: launches dominate below ~10³ agents), and records each
sample into its own slot, so that a batch of samples costs one transfer. Steps follow the
schedule in the argpack (`engine.executors.schedule`): sample interval j is segments
``sched_g[j]`` .. ``sched_g[j + 1]`` − 1, segment g has ``sched_m[g]`` steps of
``sched_h[g]`` from ``sched_t[g]``, and its last step ends exactly on ``sched_t[g + 1]``.

Guards: every loop checks the funnels of its input, by integer atomics into ``status``
(flags, smallest culprit id, global step and stage). Once a flag is set, the later loops
are skipped, so a crossing is reported where it happens instead of turning into NaNs.
The state is then not advanced, except for what a loop that has already run updated.

Every kernel takes the arrays as one argpack ``A`` (`layout.EngineArrays.pack`).
"""

import taichi as ti

from .blocks import (
    DERIVATIVE,
    RECORD,
    agent_stage,
    edge_stage,
    gather_sigma,
    latch_control,
    receive_messages,
    rk_update,
    sample_sensor,
    send_message,
    time_scalars,
)
from .cascade import module2_imex, module2_rk4, module2_rk4_substeps
from .layout import argpack_type
from .params import INT, STATUS, TIME

Arrays = argpack_type()


@ti.func
def _mark(k, stage: ti.template(), A: ti.template()):
    """Record step k and ``stage`` in ``status`` if a flag is set and none was recorded."""
    if A.status[STATUS.flags] != 0 and A.status[STATUS.step] < 0:
        A.status[STATUS.step] = k
        A.status[STATUS.stage] = stage


@ti.func
def _edges(b, ts, A: ti.template(), V: ti.template(), go, record: ti.template(), slot, hp=0.0,
           predict: ti.template() = False):
    """Edge loop on buffer b (or on the predicted first stage input φ0 + hp ς0,
    ``predict``): the forces (and the edge records), if ``go``."""
    inv_rho_g = 1.0 / ts[TIME.rho_g]
    for e in range(A.ends.shape[0]):
        if go:
            edge_stage(e, b, A, V, ts, inv_rho_g, record, slot, hp, predict)


@ti.func
def _stage(stage: ti.template(), t, A: ti.template(), dt, slot, V: ti.template()):
    """One evaluation of the whole closed loop at time t: edge loop, then agent loop.

    A loop runs only if no flag was set before it. For stage 0 that is before the step,
    so both its loops run and every culprit of the step's start state is recorded; an
    evaluation (`RECORD`, `DERIVATIVE`) always runs. The flag is read once per loop, not
    per iteration, so a loop runs all its checks or none, whatever the scheduling: the
    culprits are the same for any thread count.
    """
    ts = time_scalars(t, A)
    b = 0 if ti.static(stage == 0 or stage < 0) else 1
    edges_go = A.status[STATUS.flags] == 0 or ti.static(stage < 0)
    _edges(b, ts, A, V, edges_go, stage == RECORD, slot)
    agents_go = A.status[STATUS.flags] == 0 or ti.static(stage < 0)
    if ti.static(stage == 0):
        agents_go = edges_go
    for i in range(A.vw.shape[0]):
        if agents_go:
            agent_stage(i, stage, ts, A, dt, slot, V)


@ti.func
def rk4_step(t0, h, t1, k, A: ti.template(), V: ti.template()):
    """One RK4 step of the whole loop from t0 to t1 = t0 + h; stages at t0, t0 + h/2 (twice), t1."""
    for stage in ti.static(range(4)):
        ts_t = t0
        if ti.static(stage == 1 or stage == 2):
            ts_t = t0 + 0.5 * h
        elif ti.static(stage == 3):
            ts_t = t1
        _stage(stage, ts_t, A, h, 0, V)
        _mark(k, stage, A)


@ti.func
def _generator_stage(stage: ti.template(), tab: ti.template(), ts, h, A: ti.template(),
                     ts0, tsm, V: ti.template()):
    """RK4 stage 1..3 of Module I alone (time scalars ``ts``): edge loop on buffer 1 (stage
    1: on φ0 + (h/2) k1, computed in the edge loop from the kept first slope k1), then the
    agent loop. The slopes Module II needs are kept in ``gen``: k2, k3 for RK4 (whose
    Module II step then runs in stage 3's loop), the mean slope for the interpolant."""
    _edges(1, ts, A, V, A.status[STATUS.flags] == 0, False, 0, 0.5 * h, stage == 1)
    go = A.status[STATUS.flags] == 0
    for i in range(A.vw.shape[0]):
        if go:
            sigma = gather_sigma(i, A, V, ts)
            if ti.static(stage < 3):
                if ti.static(not tab.interpolated):
                    A.gen[stage + 1, i] = sigma
                if ti.static(stage == 1):  # RK4's stage-0 update k1 → buffer 2, then stage 1's
                    A.phi[2, i] = A.gen[1, i]
                rk_update(A.phi, i, sigma, stage, h)
            elif ti.static(not tab.interpolated):
                module2_rk4(i, A, V, ts0, tsm, ts, h, A.phi[0, i], A.gen[1, i], A.gen[2, i],
                            A.gen[3, i], sigma)
                rk_update(A.phi, i, sigma, stage, h)
            else:  # φ(t1) = φ(t0) + h · mean slope, φ(t0) and the slope kept for the interpolant
                slope = (A.phi[2, i] + sigma) * (1.0 / 6.0)
                A.gen[0, i] = A.phi[0, i]
                A.gen[2, i] = slope
                A.phi[0, i] = A.phi[0, i] + h * slope


@ti.func
def cascade_step(tab: ti.template(), t0, h, t1, k, sub, A: ti.template(), V: ti.template()):
    """One cascade step from t0 to t1 = t0 + h (loops marked as stages 1..4): Module II by
    RK4 in stage 3's agent loop (``tab`` = `schemes.RK4_STAGES`), or in the loop after it, which
    evaluates ς(t1): by RK4 on ``sub`` substeps (`RK4_SUBSTEPS`) or by the IMEX tableau
    ``tab``."""
    ts0 = time_scalars(t0, A)
    tsm = time_scalars(t0 + 0.5 * h, A)
    ts1 = time_scalars(t1, A)
    # stage 0: the first slope is ς(t0), kept from the last step (``gen[1]``); stage 1's
    # edge loop reads its input φ0 + (h/2) k1 directly, so no loop of its own
    for stage in ti.static(range(1, 4)):
        if ti.static(stage == 3):
            _generator_stage(stage, tab, ts1, h, A, ts0, tsm, V)
        else:
            _generator_stage(stage, tab, tsm, h, A, ts0, tsm, V)
        _mark(k, stage, A)
    _edges(0, ts1, A, V, A.status[STATUS.flags] == 0, False, 0)
    go = A.status[STATUS.flags] == 0
    if ti.static(not tab.interpolated):
        for i in range(A.vw.shape[0]):  # ς(t1): the next step's first slope
            if go:
                A.gen[1, i] = gather_sigma(i, A, V, ts1)
    elif ti.static(not tab.implicit):
        hs = h / sub
        ti.loop_config(serialize=True)  # a few rows: one thread, no pool dispatch
        for r in range(2 * sub + 1):  # time scalars at the substeps' ends and midpoints
            t_r = t0 + (0.5 * hs) * r
            if r == 2 * sub:
                t_r = t1
            A.tsub[r] = time_scalars(t_r, A)
        for i in range(A.vw.shape[0]):  # ς(t1), then Module II's substeps from t0 to t1
            if go:
                sg1 = gather_sigma(i, A, V, ts1)
                module2_rk4_substeps(i, A, V, sub, h, A.gen[0, i], A.gen[1, i], A.gen[2, i], sg1)
                A.gen[1, i] = sg1
    else:
        ts = [ts1] * tab.stages  # per IMEX stage: the time scalars at t0 + c h
        for m in ti.static(range(tab.stages - 1)):
            ts[m] = time_scalars(t0 + tab.c[m] * h, A)
        for i in range(A.vw.shape[0]):  # ς(t1), then Module II's IMEX step from t0 to t1
            if go:
                sg1 = gather_sigma(i, A, V, ts1)
                module2_imex(i, A, V, tab, ts, h, A.gen[0, i], A.gen[1, i], A.gen[2, i],
                             A.phi[0, i], sg1)
                A.gen[1, i] = sg1
    _mark(k, 4, A)


@ti.func
def _step(S: ti.template(), V: ti.template(), t0, h, t1, k, sub, A: ti.template()):
    if ti.static(S.whole_loop):
        rk4_step(t0, h, t1, k, A, V)
    else:
        cascade_step(S.tableau, t0, h, t1, k, sub, A, V)


@ti.func
def _latch(S: ti.template(), t, tick, k, A: ti.template(), V: ti.template()):
    """The sampling instant at ``tick`` (time t, before global step k), unless a guard has
    failed; a guard that fails there is marked at step k's start, the instant. What is due
    there, in the reference's order (`engine.executors.reference.latch`): the sensor's
    reading [D13]; the links' sends (ς with the views held before the instant) and
    arrivals [D12]; a digital controller's output (§3.4). Every loop is at the top level
    (parallel when launched alone); what is not due at this tick skips inside it.

    The cascade keeps ς(t) as the next step's first slope (``gen[1]``), computed by the
    step that ends here with the forces of this instant: sends and the controller read it,
    and the arrivals refresh it for their receivers only (`receive_messages`; a continuous
    link's history entry changes no view), so the cascade's latch has no edge loop. The
    whole-loop RK4 keeps no slope: an edge loop gives the forces its sends and its
    controller gather ς from."""
    ts = time_scalars(t, A)
    kept = ti.static(not S.whole_loop)
    if ti.static(V.sensor.sampled):
        every = A.ints[INT.sense_every]
        go = A.status[STATUS.flags] == 0 and tick % every == 0
        for i in range(A.vw.shape[0]):
            if go:
                sample_sensor(i, A, V, tick // every)
    if ti.static(V.links.viewed):  # sends, or a continuous link's history entries
        send = tick % A.ints[INT.link_every] == 0 or A.ints[INT.phased] != 0
        if ti.static(not kept):
            _edges(0, ts, A, V, A.status[STATUS.flags] == 0 and send, False, 0)
        go = A.status[STATUS.flags] == 0 and send
        for i in range(A.vw.shape[0]):
            if go:
                send_message(i, A, V, ts, tick, kept)
    if ti.static(V.links.sampled):  # arrivals change the views, and so ς
        go = A.status[STATUS.flags] == 0
        for i in range(A.vw.shape[0]):
            if go:
                receive_messages(i, A, V, ts, tick, kept)
    if ti.static(V.digital):
        control = tick % A.ints[INT.control_every] == 0
        if ti.static(not kept):
            _edges(0, ts, A, V, A.status[STATUS.flags] == 0 and control, False, 0)
        go = A.status[STATUS.flags] == 0 and control
        for i in range(A.vw.shape[0]):
            if go:
                latch_control(i, A, V, ts, kept)
    _mark(k, 0, A)


@ti.func
def _record(slot, t, k, A: ti.template(), V: ti.template()):
    """Evaluate the closed loop at the current state and time t into record slot ``slot``."""
    _stage(RECORD, t, A, 0.0, slot, V)
    _mark(k, 0, A)


@ti.kernel
def step_parallel(S: ti.template(), V: ti.template(), t0: float, h: float, t1: float,
                  k: ti.i32, sub: ti.i32, A: Arrays):
    """One step (global index k) of scheme ``S`` (`schemes.Scheme`) from t0 to t1 = t0 + h,
    Module II on ``sub`` substeps where the scheme has them, every loop parallel (``V``: the
    run's `variant.Variant`)."""
    _step(S, V, t0, h, t1, k, sub, A)


@ti.kernel
def steps_parallel(S: ti.template(), V: ti.template(), count: ti.template(), t_a: float,
                   h: float, s0: ti.i32, k0: ti.i32, sub: ti.i32, A: Arrays):
    """``count`` steps of scheme ``S`` in one launch, steps s0 .. s0 + count − 1 of a sample
    interval starting at t_a (step s from t_a + s h to t_a + (s + 1) h, global index
    k0 + s), every loop parallel: what as many `step_parallel` launches do, for one
    launch's cost."""
    for u in ti.static(range(count)):
        _step(S, V, t_a + (s0 + u) * h, h, t_a + (s0 + u + 1) * h, k0 + s0 + u, sub, A)


@ti.kernel
def advance_serial(S: ti.template(), V: ti.template(), j0: ti.i32, count: ti.i32,
                   A: Arrays):
    """Sample intervals j0 .. j0 + count − 1 of the schedule in one launch on one thread,
    segment by segment (`_segment`), each interval followed by its record into slot
    j − j0; stops at a guard. ``status.samples`` counts the records written."""
    A.status[STATUS.samples] = 0
    ti.loop_config(serialize=True)
    for jj in range(count):
        if A.status[STATUS.flags] == 0:
            j = j0 + jj
            for g in range(A.sched_g[j], A.sched_g[j + 1]):
                if A.status[STATUS.flags] == 0:
                    _segment(S, V, g, A)
            if A.status[STATUS.flags] == 0:
                end = A.sched_g[j + 1]
                _record(jj, A.sched_t[end], A.sched_k[end], A, V)
                if A.status[STATUS.flags] == 0:
                    A.status[STATUS.samples] = jj + 1


@ti.func
def _segment(S: ti.template(), V: ti.template(), g, A: ti.template()):
    """The steps of segment g of the schedule, on one thread, latching after those that end
    on sampling instants; stops at a guard."""
    t_a = A.sched_t[g]
    t_b = A.sched_t[g + 1]
    h = A.sched_h[g]
    m = A.sched_m[g]
    k0 = A.sched_k[g]
    lf = A.sched_lf[g]
    le = A.sched_le[g]
    sub = A.sched_sub[g]
    for s in range(m):
        if A.status[STATUS.flags] == 0:
            t1 = t_a + (s + 1) * h
            if s == m - 1:
                t1 = t_b
            _step(S, V, t_a + s * h, h, t1, k0 + s, sub, A)
            if ti.static(V.latches):
                if lf >= 0 and s >= lf and (s - lf) % le == 0:
                    tick = A.sched_li[g] + ((s - lf) // le) * A.ints[INT.instant_every]
                    _latch(S, t1, tick, k0 + s + 1, A, V)


@ti.kernel
def latch(S: ti.template(), V: ti.template(), t: float, tick: ti.i32, k: ti.i32, A: Arrays):
    """The sampling instant at ``tick`` (time t, before global step k), its loops parallel
    (`_latch`)."""
    _latch(S, t, tick, k, A, V)


@ti.kernel
def record(V: ti.template(), slot: ti.i32, t: float, k: ti.i32, A: Arrays):
    """Evaluate the closed loop at the current state (time t, before global step k) into
    record slot ``slot``, with guards."""
    _record(slot, t, k, A, V)


@ti.kernel
def prime(V: ti.template(), t: float, k: ti.i32, A: Arrays):
    """The cascade's first slope: ς(t) of the current φ into ``gen[1]``, with the generator
    funnel's guard (run once at the start of a run or a resume, before global step k)."""
    ts = time_scalars(t, A)
    _edges(0, ts, A, V, True, False, 0)
    for i in range(A.vw.shape[0]):
        A.gen[1, i] = gather_sigma(i, A, V, ts)
    _mark(k, 0, A)


@ti.kernel
def evaluate(V: ti.template(), t: float, A: Arrays):
    """f(t, y) of the state in buffer 0 into buffer 2 of every state array (with guards):
    the engine's right-hand side at one instant, for tests against `engine.model`."""
    _stage(DERIVATIVE, t, A, 0.0, 0, V)
