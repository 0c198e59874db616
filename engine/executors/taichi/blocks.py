"""@ti.func building blocks of the closed loop, one per equation group of docs/model.md.

Written independently of `engine.model` (the numpy reference); the two are checked
against each other at single instants (tests/test_rhs.py) and over whole runs. All
arithmetic is in Taichi's default float (f64 or f32, set at `ti.init`). Vectors are
2-vectors per agent: two joints, or the plane's two axes. ``A`` is the argpack of
`engine.executors.taichi.layout.EngineArrays`, and every scalar, column and code is a
name from `engine.executors.taichi.params`.
"""

import taichi as ti

from .params import (
    AGENT_RECORD,
    DISTURBANCE,
    EDGE_RECORD,
    FEEDFORWARD,
    FLAG,
    FORM,
    INT,
    REAL,
    SIG,
    STATUS,
)

#: Stage of the "record a sample" evaluation (reads buffer 0, writes the record columns).
RECORD = -1
#: Stage of the "derivative" evaluation (reads buffer 0, writes f(t, y) into buffer 2).
DERIVATIVE = -2


@ti.func
def input_buffer(stage: ti.template()):
    """Buffer a stage reads: 0 (the state) for stage 0 and the evaluations, else 1."""
    return 0 if ti.static(stage == 0 or stage < 0) else 1


# ----------------------------------------------------------------- time (docs/model.md §2, §3)


@ti.func
def decay_factor(t, form, decay, t_f, kappa):
    """E(t) of ϱ = (ϱ_0 − ϱ_∞) E(t) + ϱ_∞: e^{−decay t}, or (1 − t/T_f)^κ before T_f."""
    f = ti.exp(-decay * t)
    if form == FORM.finite_time:
        f = 0.0
        if t < t_f:
            f = ti.pow(1.0 - t / t_f, kappa)
    return f


@ti.func
def time_scalars(t, A: ti.template()):
    """Everything that depends on time only, computed once per stage.

    Returns (ϱ_ij(t), E_track(t), v0_x, v0_y, A sin ωt, A cos ωt, step term); the
    disturbance of agent i is then (ds cψ + dc sψ + st, dc cψ − ds sψ + st).
    """
    p = ti.static(A.reals)
    mode = ti.static(A.ints)
    g_inf = p[REAL.g_rho_inf]
    rho_g = (1.0 - g_inf) * decay_factor(
        t, mode[INT.g_form], p[REAL.g_decay], p[REAL.g_t_f], p[REAL.g_kappa]) + g_inf
    e_t = decay_factor(t, mode[INT.t_form], p[REAL.t_decay], p[REAL.t_t_f], p[REAL.t_kappa])
    wt = p[REAL.v_freq] * t
    vx = p[REAL.v_amp] * ti.sin(wt)
    vy = p[REAL.v_amp] * ti.cos(wt)
    ds = 0.0
    dc = 0.0
    st = 0.0
    model = mode[INT.d_model]
    if model == DISTURBANCE.sine:
        ot = p[REAL.d_omega] * t
        ds = p[REAL.d_amp] * ti.sin(ot)
        dc = p[REAL.d_amp] * ti.cos(ot)
    elif model == DISTURBANCE.step:
        if t >= p[REAL.d_step_time]:
            st = p[REAL.d_amp]
    return ti.Vector([rho_g, e_t, vx, vy, ds, dc, st])


# ----------------------------------------------------------------- Module I (docs/model.md §2)


@ti.func
def stage_position(i, b, A: ti.template(), hp, predict: ti.template()):
    """φ_i at buffer b, or (``predict``) RK4's first stage input φ_i(t0) + hp · ς_i(t0) from
    buffer 0 and the cascade's kept first slope, as `rk_update` would have stored it."""
    out = A.phi[b, i]
    if ti.static(predict):
        out = A.phi[0, i] + hp * A.gen[1, i]
    return out


@ti.func
def edge_stage(e, b, A: ti.template(), inv_rho_g, gradient, record: ti.template(), slot,
               hp, predict: ti.template()):
    """Generator edge e at buffer b (or at the predicted stage input, `stage_position`):
    ϖ, Λ, ξ, p and the force k p ξ (φ_i − φ_j).

    ``gradient`` ≠ 0: the comparison law's force k ϖ (φ_i − φ_j), and no funnel check.
    Otherwise Λ is checked against (−h̲, h̄) (a non-finite Λ fails too), setting the
    generator flag and the smallest such edge id in ``status``. ``record`` stores the
    edge's record columns in record slot ``slot``.
    """
    i = A.ends[e][0]
    j = A.ends[e][1]
    d = stage_position(i, b, A, hp, predict) - stage_position(j, b, A, hp, predict)
    dist2 = d.dot(d)
    par = A.epar[e]  # (Δ², h̲, h̄, k, h̄/h̲)
    varpi = dist2 - par[0]
    Lam = varpi * inv_rho_g
    lo = par[1]
    hi = par[2]
    # two divisions: ξ = ½ ln[(h̄/h̲)(Λ + h̲) / (h̄ − Λ)], p = (1/(Λ + h̲) + 1/(h̄ − Λ)) / ϱ
    a_lo = 1.0 / (Lam + lo)
    b_hi = 1.0 / (hi - Lam)
    if gradient:  # the comparison law without the log transform: k ϖ (φ_i − φ_j)
        A.force[e] = (par[3] * varpi) * d
    else:
        xi = 0.5 * ti.log(par[4] * (Lam + lo) * b_hi)
        p = (a_lo + b_hi) * inv_rho_g
        A.force[e] = (par[3] * p * xi) * d
        if ti.math.isnan(Lam) or not (Lam > -lo and Lam < hi):
            ti.atomic_or(A.status[STATUS.flags], FLAG.generator)
            ti.atomic_min(A.status[STATUS.edge], e)
    if ti.static(record):
        A.edge_rec[slot, e, EDGE_RECORD.edge_dist] = ti.sqrt(dist2)
        A.edge_rec[slot, e, EDGE_RECORD.edge_varpi] = varpi


@ti.func
def gather_sigma(i, A: ti.template(), ts):
    """ς_i = v_i − Σ_c sign_c · force[e_c] over agent i's edges, in the fixed CSR order
    (no atomics: the same bits for any thread count)."""
    sigma = A.vw[i] * ti.Vector([ts[2], ts[3]])
    for c in range(A.offs[i], A.offs[i + 1]):
        sigma -= A.inc_s[c] * A.force[A.inc_e[c]]
    return sigma


# ----------------------------------------------------------------- Module II (docs/model.md §3)


@ti.func
def tracking_law(i, A: ti.template(), ts, ph, sigma, xh1, xh2, xh3):
    """§3.3: s = (x̂_2 − ς) + λ (x̂_1 − φ), ϱ_i, Λ = s/ϱ and u = −(k/ϱ) r ξ − x̂_3."""
    t_inf = A.reals[REAL.t_rho_inf]
    rho = (A.rho0[i] - t_inf) * ts[1] + t_inf
    inv_rho = 1.0 / rho
    s = (xh2 - sigma) + A.reals[REAL.lam] * (xh1 - ph)
    Lam = s * inv_rho
    r = 1.0 / ((1.0 + Lam) * (1.0 - Lam))
    xi = 0.5 * ti.log((1.0 + Lam) * (1.0 + Lam) * r)  # ½ ln((1 + Λ)/(1 − Λ))
    u = -(A.reals[REAL.k] * inv_rho) * r * xi - xh3
    return s, rho, Lam, u


#: |δ| up to which `joint_trig_near` sums the Taylor series of sin δ and cos δ (its
#: truncation error is below 10⁻²⁰ there); beyond it, the library's sin and cos of q.
NEAR_ANGLE = 0.125
#: Entries of the joint trigonometry vector (`joint_trig`).
C1, S1, C2, S2, C12 = 0, 1, 2, 3, 4


@ti.func
def joint_trig(qq):
    """(cos q1, sin q1, cos q2, sin q2, cos(q1 + q2)) of joint angles ``qq`` (rad), by the
    library's sin and cos (four calls; cos(q1 + q2) by the addition formula)."""
    c1 = ti.cos(qq[0])
    s1 = ti.sin(qq[0])
    c2 = ti.cos(qq[1])
    s2 = ti.sin(qq[1])
    return ti.Vector([c1, s1, c2, s2, c1 * c2 - s1 * s2])


@ti.func
def joint_trig_near(base, q0, qq):
    """`joint_trig` of ``qq`` from ``base`` = `joint_trig` of ``q0``, without library calls
    while every |δ| = |qq − q0| ≤ `NEAR_ANGLE`: sin and cos of δ by their Taylor series
    (Horner, to δ¹¹ and δ¹²), then the addition formulas. Within a step of Module II the
    joints move by |q̇| h ≪ 1 rad, so its stages pay four library calls per step, not per
    stage."""
    d = qq - q0
    tr = base
    if ti.abs(d[0]) <= NEAR_ANGLE and ti.abs(d[1]) <= NEAR_ANGLE:
        sd = ti.Vector([0.0, 0.0])
        cd = ti.Vector([0.0, 0.0])
        for k in ti.static(range(2)):
            x2 = d[k] * d[k]
            sd[k] = d[k] * (1.0 - x2 / 6.0 * (1.0 - x2 / 20.0 * (1.0 - x2 / 42.0 * (
                1.0 - x2 / 72.0 * (1.0 - x2 / 110.0)))))
            cd[k] = 1.0 - x2 / 2.0 * (1.0 - x2 / 12.0 * (1.0 - x2 / 30.0 * (1.0 - x2 / 56.0 * (
                1.0 - x2 / 90.0 * (1.0 - x2 / 132.0)))))
        c1 = base[C1] * cd[0] - base[S1] * sd[0]
        s1 = base[S1] * cd[0] + base[C1] * sd[0]
        c2 = base[C2] * cd[1] - base[S2] * sd[1]
        s2 = base[S2] * cd[1] + base[C2] * sd[1]
        tr = ti.Vector([c1, s1, c2, s2, c1 * c2 - s1 * s2])
    else:
        tr = joint_trig(qq)
    return tr


@ti.func
def bias_torque(i, A: ti.template(), ts, tr, w):
    """§3.1: d − C(q, q̇) q̇ − G(q) of agent i, with a4 in G1 [D3] and d [D5] from ``ts``
    (``tr``: `joint_trig` of q)."""
    th = A.theta[i]
    h = th[2] * tr[S2]
    cdq = ti.Vector([-h * w[1] * w[0] - h * (w[0] + w[1]) * w[1], h * w[0] * w[0]])
    grav = A.reals[REAL.grav]
    gq = ti.Vector([th[3] * grav * tr[C1] + th[4] * grav * tr[C12], th[4] * grav * tr[C12]])
    cp = A.cpsi[i]
    dist = ti.Vector([ts[4] * cp[0] + ts[5] * cp[1] + ts[6], ts[5] * cp[0] - ts[4] * cp[1] + ts[6]])
    return dist - cdq - gq


@ti.func
def feedforward_torque(i, A: ti.template(), tr, w):
    """§3.3: what τ adds to M̂ u: 0, Ĝ(q) ("gravity") or Ĉ(q, q̇) q̇ + Ĝ(q) ("model"), with
    the nominal θ̂ (``controller.feedforward``; ``tr``: `joint_trig` of q)."""
    ff = ti.Vector([0.0, 0.0])
    kind = A.ints[INT.feedforward]
    if kind != FEEDFORWARD.none:
        tn = A.theta_hat[i]
        grav = A.reals[REAL.grav]
        ff = ti.Vector([tn[3] * grav * tr[C1] + tn[4] * grav * tr[C12], tn[4] * grav * tr[C12]])
        if kind == FEEDFORWARD.model:
            h = tn[2] * tr[S2]
            ff += ti.Vector([-h * w[1] * w[0] - h * (w[0] + w[1]) * w[1], h * w[0] * w[0]])
    return ff


@ti.func
def commanded_torque(i, A: ti.template(), tr, w, u):
    """§3.3: τ = M̂(q) u [D4] plus the feedforward (``tr``: `joint_trig` of q)."""
    tn = A.theta_hat[i]
    c2 = tr[C2]
    return ti.Vector([
        (tn[0] + tn[1] + 2.0 * tn[2] * c2) * u[0] + (tn[1] + tn[2] * c2) * u[1],
        (tn[1] + tn[2] * c2) * u[0] + tn[1] * u[1],
    ]) + feedforward_torque(i, A, tr, w)


@ti.func
def arm_dynamics(i, A: ti.template(), ts, tr, w, u, digital: ti.template()):
    """§3.1: the applied (u, τ) and q̈ = M⁻¹(τ + d − C q̇ − G) (``tr``: `joint_trig` of q).

    Continuous control applies the tracking law's u with τ = `commanded_torque`; a digital
    controller (``digital``, compile-time) the (u, τ) held since its last control instant
    (§3.4)."""
    u_applied = u
    tau = ti.Vector([0.0, 0.0])
    if ti.static(digital):
        u_applied = A.held[0, i]
        tau = A.held[1, i]
    else:
        tau = commanded_torque(i, A, tr, w, u)
    th = A.theta[i]
    c2 = tr[C2]
    rhs = tau + bias_torque(i, A, ts, tr, w)
    m11 = th[0] + th[1] + 2.0 * th[2] * c2
    m12 = th[1] + th[2] * c2
    m22 = th[1]
    inv_det = 1.0 / (m11 * m22 - m12 * m12)
    ddq = ti.Vector([m22 * rhs[0] - m12 * rhs[1], m11 * rhs[1] - m12 * rhs[0]]) * inv_det
    return u_applied, tau, ddq


@ti.func
def latch_agent(i, A: ti.template(), ts):
    """§3.4: a digital controller's output at a control instant, from the state in buffer 0
    (the forces of buffer 0 at this instant must be computed): u of the tracking law and
    τ = `commanded_torque`, into ``held``."""
    sigma = gather_sigma(i, A, ts)
    qq = A.q[0, i]
    _, _, _, u = tracking_law(i, A, ts, A.phi[0, i], sigma, A.xh1[0, i], A.xh2[0, i],
                              A.xh3[0, i])
    A.held[0, i] = u
    A.held[1, i] = commanded_torque(i, A, joint_trig(qq), A.dq[0, i], u)


@ti.func
def sig_pow(eps, A: ti.template()):
    """§3.2: sig^a(ε) per joint, once for the three gains; the paper's a = 3/4 (and a = 1/2)
    by square roots, a = 1 as is, any other a by exp(a ln|ε|)."""
    se = eps
    kind = A.ints[INT.sig_kind]
    if kind != SIG.linear:
        a = A.reals[REAL.a]
        for k in ti.static(range(2)):
            ae = ti.abs(eps[k])
            mag = 0.0
            if kind == SIG.three_quarter:
                r2 = ti.sqrt(ae)
                mag = r2 * ti.sqrt(r2)
            elif kind == SIG.half:
                mag = ti.sqrt(ae)
            elif ae > 0.0:
                mag = ti.exp(a * ti.log(ae))
            se[k] = ti.math.sign(eps[k]) * mag
    return se


@ti.func
def observer_rates(A: ti.template(), xh2, xh3, se, u):
    """§3.2: (x̂̇_1, x̂̇_2, x̂̇_3) = (x̂_2 + α1 sig^a ε, x̂_3 + α2 sig^a ε + u, α3 sig^a ε)."""
    p = ti.static(A.reals)
    return (xh2 + p[REAL.alpha1] * se, xh3 + p[REAL.alpha2] * se + u, p[REAL.alpha3] * se)


# ----------------------------------------------------------------- guards, record, RK4


@ti.func
def agent_guards(i, A: ti.template(), stage: ti.template(), state_sum, Lam):
    """1 if agent i may update: its state is finite (checked at stage 0 and in the
    evaluations) and both joints are inside the tracking funnel |Λ| < 1; else sets the
    flag and the smallest culprit (agent, or joint 2 i + k) in ``status`` and returns 0."""
    ok = 1
    if ti.static(stage == 0 or stage < 0):
        if ti.math.isnan(state_sum) or ti.math.isinf(state_sum):
            ti.atomic_or(A.status[STATUS.flags], FLAG.nonfinite)
            ti.atomic_min(A.status[STATUS.agent], i)
            ok = 0
    for k in ti.static(range(2)):
        if ti.math.isnan(Lam[k]) or not (ti.abs(Lam[k]) < 1.0):
            ti.atomic_or(A.status[STATUS.flags], FLAG.tracking)
            ti.atomic_min(A.status[STATUS.joint], 2 * i + k)
            ok = 0
    return ok


@ti.func
def record_agent(i, A: ti.template(), slot, ph, sigma, qq, w, xh1, xh2, xh3, x3, s, rho, u,
                 tau):
    """Write agent i's record columns (`AGENT_RECORD`) in record slot ``slot``."""
    for k in ti.static(range(2)):
        A.agent_rec[slot, i, AGENT_RECORD.phi + k] = ph[k]
        A.agent_rec[slot, i, AGENT_RECORD.sigma + k] = sigma[k]
        A.agent_rec[slot, i, AGENT_RECORD.q + k] = qq[k]
        A.agent_rec[slot, i, AGENT_RECORD.dq + k] = w[k]
        A.agent_rec[slot, i, AGENT_RECORD.xhat + k] = xh1[k]
        A.agent_rec[slot, i, AGENT_RECORD.xhat + 2 + k] = xh2[k]
        A.agent_rec[slot, i, AGENT_RECORD.xhat + 4 + k] = xh3[k]
        A.agent_rec[slot, i, AGENT_RECORD.x3 + k] = x3[k]
        A.agent_rec[slot, i, AGENT_RECORD.s + k] = s[k]
        A.agent_rec[slot, i, AGENT_RECORD.rho + k] = rho[k]
        A.agent_rec[slot, i, AGENT_RECORD.u + k] = u[k]
        A.agent_rec[slot, i, AGENT_RECORD.tau + k] = tau[k]


@ti.func
def rk_update(a: ti.template(), i, kv, stage: ti.template(), dt):
    """Classical RK4 bookkeeping of one state array at agent i for stage 0..3, or the
    derivative itself into buffer 2 for `DERIVATIVE`."""
    if ti.static(stage == DERIVATIVE):
        a[2, i] = kv
    elif ti.static(stage == 0):
        a[2, i] = kv
        a[1, i] = a[0, i] + (0.5 * dt) * kv
    elif ti.static(stage == 1):
        a[2, i] = a[2, i] + 2.0 * kv
        a[1, i] = a[0, i] + (0.5 * dt) * kv
    elif ti.static(stage == 2):
        a[2, i] = a[2, i] + 2.0 * kv
        a[1, i] = a[0, i] + dt * kv
    else:
        a[0, i] = a[0, i] + (dt / 6.0) * (a[2, i] + kv)


@ti.func
def agent_stage(i, stage: ti.template(), ts, A: ti.template(), dt, slot, digital: ti.template()):
    """Agent i: gather ς, tracking law, arm, observer, guards, then update or record.

    ``stage`` 0..3 advances the RK4 stage of step ``dt``; `RECORD` writes the sample
    outputs into record slot ``slot`` and `DERIVATIVE` the right-hand side instead. An
    agent that fails a guard does not update its state. ``digital``: the held output
    drives plant and observer (a digital controller, §3.4).
    """
    b = input_buffer(stage)
    sigma = gather_sigma(i, A, ts)
    ph = A.phi[b, i]
    qq = A.q[b, i]
    w = A.dq[b, i]
    xh1 = A.xh1[b, i]
    xh2 = A.xh2[b, i]
    xh3 = A.xh3[b, i]
    s, rho, Lam, u_law = tracking_law(i, A, ts, ph, sigma, xh1, xh2, xh3)
    u, tau, ddq = arm_dynamics(i, A, ts, joint_trig(qq), w, u_law, digital)
    se = sig_pow(qq - xh1, A)
    state_sum = ph.sum() + qq.sum() + w.sum() + xh1.sum() + xh2.sum() + xh3.sum()
    ok = agent_guards(i, A, stage, state_sum, Lam)
    if ti.static(stage == RECORD):
        record_agent(i, A, slot, ph, sigma, qq, w, xh1, xh2, xh3, ddq - u, s, rho, u, tau)
    elif ok == 1:
        d1, d2, d3 = observer_rates(A, xh2, xh3, se, u)
        rk_update(A.phi, i, sigma, stage, dt)
        rk_update(A.q, i, w, stage, dt)
        rk_update(A.dq, i, ddq, stage, dt)
        rk_update(A.xh1, i, d1, stage, dt)
        rk_update(A.xh2, i, d2, stage, dt)
        rk_update(A.xh3, i, d3, stage, dt)
