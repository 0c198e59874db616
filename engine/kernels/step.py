"""The engine's kernels: one RK4 step, many serialized steps, and one recorded sample.

`rk4_step` is one classical RK4 step of the whole closed loop, its four stages unrolled
statically, each stage an edge loop (forces) followed by an agent loop (gather, controller,
plant, observer, RK4 update). Called at kernel top level (`step_parallel`) its loops run in
parallel; called inside a serialized loop (`steps_serial`) the same code runs many steps in
one launch, which is what small n needs (TAICHI.md: launches dominate below ~10³ agents).
Both execute the same arithmetic in the same order, so they give the same bits.

Guards: every stage checks both funnels at its input, and stage 0 also checks that the
state is finite, by integer atomics into ``status`` (flags, smallest culprit id, step and
stage). Once a flag is set, the later stages are skipped, so a crossing inside a step is
reported at that stage instead of turning into NaNs; the state is then not advanced (but
for the agents already updated when the last stage itself fails).

Every kernel takes the arrays of `EngineArrays.args` in that order (``A`` below).
"""


import taichi as ti

from .blocks import RECORD, agent_stage, edge_stage, time_scalars
from .layout import I_GRADIENT, P_DT, S_FLAGS, S_STAGE, S_STEP

nd = ti.types.ndarray()
tt = ti.template()


@ti.func
def _stage(stage: tt, t, phi: tt, q: tt, dq: tt, x1: tt, x2: tt, x3: tt, ends: tt, epar: tt,
           offs: tt, inc_e: tt, inc_s: tt, theta: tt, theta_hat: tt, rho0: tt, vw: tt,
           cpsi: tt, par: tt, ipar: tt, force: tt, edge_out: tt, edge_rec: tt, agent_rec: tt,
           status: tt):
    """One evaluation of the closed loop: edge loop, then agent loop.

    A loop runs only if no flag was set before it (stage 0: before the step, so that both
    its loops run and every culprit of the step's start state is recorded; a sample always
    runs). The flag is read once per loop, not per iteration, so a loop runs all its
    checks or none, whatever the scheduling: culprits are the same for any thread count.
    """
    ts = time_scalars(t, par, ipar)
    gradient = ipar[I_GRADIENT]
    inv_rho_g = 1.0 / ts[0]
    b = 0 if ti.static(stage == 0 or stage == RECORD) else 1
    edges_go = status[S_FLAGS] == 0
    for e in range(ends.shape[0]):
        if ti.static(stage == RECORD):
            edge_stage(e, b, phi, ends, epar, force, edge_out, edge_rec, status, inv_rho_g,
                       gradient, True, True)
        else:
            if edges_go:
                edge_stage(e, b, phi, ends, epar, force, edge_out, edge_rec, status, inv_rho_g,
                           gradient, stage == 0, False)
    agents_go = status[S_FLAGS] == 0
    if ti.static(stage == 0):
        agents_go = edges_go
    for i in range(vw.shape[0]):
        if ti.static(stage == RECORD):
            agent_stage(i, stage, ts, phi, q, dq, x1, x2, x3, offs, inc_e, inc_s, force,
                        theta, theta_hat, rho0, vw, cpsi, par, ipar, status, agent_rec)
        else:
            if agents_go:
                agent_stage(i, stage, ts, phi, q, dq, x1, x2, x3, offs, inc_e, inc_s, force,
                            theta, theta_hat, rho0, vw, cpsi, par, ipar, status, agent_rec)


@ti.func
def rk4_step(k, phi: tt, q: tt, dq: tt, x1: tt, x2: tt, x3: tt, ends: tt, epar: tt, offs: tt,
             inc_e: tt, inc_s: tt, theta: tt, theta_hat: tt, rho0: tt, vw: tt, cpsi: tt,
             par: tt, ipar: tt, force: tt, edge_out: tt, edge_rec: tt, agent_rec: tt,
             status: tt):
    """One RK4 step from t = k dt; stages at t, t + dt/2, t + dt/2, t + dt."""
    dt = par[P_DT]
    t = k * dt
    for stage in ti.static(range(4)):
        ts_t = t
        if ti.static(stage == 1 or stage == 2):
            ts_t = t + 0.5 * dt
        elif ti.static(stage == 3):
            ts_t = t + dt
        _stage(stage, ts_t, phi, q, dq, x1, x2, x3, ends, epar, offs, inc_e, inc_s, theta,
               theta_hat, rho0, vw, cpsi, par, ipar, force, edge_out, edge_rec, agent_rec,
               status)
        if status[S_FLAGS] != 0 and status[S_STEP] < 0:
            status[S_STEP] = k
            status[S_STAGE] = stage


@ti.kernel
def step_parallel(k: ti.i32, phi: nd, q: nd, dq: nd, x1: nd, x2: nd, x3: nd, ends: nd,
                  epar: nd, offs: nd, inc_e: nd, inc_s: nd, theta: nd, theta_hat: nd,
                  rho0: nd, vw: nd, cpsi: nd, par: nd, ipar: nd, force: nd, edge_out: nd,
                  edge_rec: nd, agent_rec: nd, status: nd):
    """One RK4 step from step k, every loop parallel over edges or agents."""
    rk4_step(k, phi, q, dq, x1, x2, x3, ends, epar, offs, inc_e, inc_s, theta, theta_hat,
             rho0, vw, cpsi, par, ipar, force, edge_out, edge_rec, agent_rec, status)


@ti.kernel
def steps_serial(k0: ti.i32, count: ti.i32, phi: nd, q: nd, dq: nd, x1: nd, x2: nd, x3: nd,
                 ends: nd, epar: nd, offs: nd, inc_e: nd, inc_s: nd, theta: nd,
                 theta_hat: nd, rho0: nd, vw: nd, cpsi: nd, par: nd, ipar: nd, force: nd,
                 edge_out: nd, edge_rec: nd, agent_rec: nd, status: nd):
    """``count`` RK4 steps from step k0 in one launch on one thread; stops at a guard."""
    ti.loop_config(serialize=True)
    for s in range(count):
        if status[S_FLAGS] == 0:
            rk4_step(k0 + s, phi, q, dq, x1, x2, x3, ends, epar, offs, inc_e, inc_s, theta,
                     theta_hat, rho0, vw, cpsi, par, ipar, force, edge_out, edge_rec,
                     agent_rec, status)


@ti.kernel
def record(k: ti.i32, phi: nd, q: nd, dq: nd, x1: nd, x2: nd, x3: nd, ends: nd, epar: nd,
           offs: nd, inc_e: nd, inc_s: nd, theta: nd, theta_hat: nd, rho0: nd, vw: nd,
           cpsi: nd, par: nd, ipar: nd, force: nd, edge_out: nd, edge_rec: nd,
           agent_rec: nd, status: nd):
    """Evaluate the closed loop at the state of step k into the record arrays, with guards."""
    t = k * par[P_DT]
    _stage(RECORD, t, phi, q, dq, x1, x2, x3, ends, epar, offs, inc_e, inc_s, theta,
           theta_hat, rho0, vw, cpsi, par, ipar, force, edge_out, edge_rec, agent_rec, status)
    if status[S_FLAGS] != 0 and status[S_STEP] < 0:
        status[S_STEP] = k
        status[S_STAGE] = 0
