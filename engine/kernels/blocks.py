"""@ti.func building blocks of the closed loop (SPEC §2–3), one per equation group.

Written independently of `engine.model` (the numpy reference); the two are checked
against each other. All arithmetic is in Taichi's default float (f64 or f32, set at
`ti.init`); vectors are 2-vectors per agent (two joints, or the plane's two axes).
"""


import taichi as ti

from .layout import (
    F_GENERATOR,
    F_NONFINITE,
    F_TRACKING,
    I_D_MODEL,
    I_G_FORM,
    I_SIG,
    I_T_FORM,
    P_A,
    P_ALPHA1,
    P_ALPHA2,
    P_ALPHA3,
    P_D_AMP,
    P_D_OMEGA,
    P_D_STEP_TIME,
    P_DT,
    P_G_DECAY,
    P_G_KAPPA,
    P_G_RHO_INF,
    P_G_TF,
    P_GRAV,
    P_K,
    P_LAM,
    P_T_DECAY,
    P_T_KAPPA,
    P_T_RHO_INF,
    P_T_TF,
    P_V_AMP,
    P_V_FREQ,
    REC_DQ,
    REC_PHI,
    REC_Q,
    REC_RHO,
    REC_S,
    REC_SIGMA,
    REC_TAU,
    REC_U,
    REC_X3,
    REC_XHAT,
    S_AGENT,
    S_EDGE,
    S_FLAGS,
    S_JOINT,
)

#: Stage index of the "record a sample" evaluation (reads buffer 0, writes the outputs).
RECORD = -1


@ti.func
def decay_factor(t, form, decay, t_f, kappa):
    """E(t) of ϱ = (ϱ_0 − ϱ_∞) E(t) + ϱ_∞: e^{−decay t}, or (1 − t/T_f)^κ before T_f."""
    f = ti.exp(-decay * t)
    if form == 1:
        f = 0.0
        if t < t_f:
            f = ti.pow(1.0 - t / t_f, kappa)
    return f


@ti.func
def time_scalars(t, par: ti.template(), ipar: ti.template()):
    """Everything that depends on time only, computed once per stage.

    Returns (ϱ_ij(t), E_track(t), v0_x, v0_y, A sin ωt, A cos ωt, step term); the
    disturbance of agent i is then (ds cψ + dc sψ + st, dc cψ − ds sψ + st).
    """
    g_inf = par[P_G_RHO_INF]
    rho_g = (1.0 - g_inf) * decay_factor(
        t, ipar[I_G_FORM], par[P_G_DECAY], par[P_G_TF], par[P_G_KAPPA]) + g_inf
    e_t = decay_factor(t, ipar[I_T_FORM], par[P_T_DECAY], par[P_T_TF], par[P_T_KAPPA])
    wt = par[P_V_FREQ] * t
    vx = par[P_V_AMP] * ti.sin(wt)
    vy = par[P_V_AMP] * ti.cos(wt)
    ds = 0.0
    dc = 0.0
    st = 0.0
    model = ipar[I_D_MODEL]
    if model == 1:
        ot = par[P_D_OMEGA] * t
        ds = par[P_D_AMP] * ti.sin(ot)
        dc = par[P_D_AMP] * ti.cos(ot)
    elif model == 2:
        if t >= par[P_D_STEP_TIME]:
            st = par[P_D_AMP]
    return ti.Vector([rho_g, e_t, vx, vy, ds, dc, st])


@ti.func
def edge_stage(e, b: ti.template(), phi: ti.template(), ends: ti.template(),
               epar: ti.template(), force: ti.template(), edge_out: ti.template(),
               edge_rec: ti.template(), status: ti.template(), inv_rho_g, gradient,
               check: ti.template(), record: ti.template()):
    """Generator edge e at buffer b (SPEC §2): ϖ, Λ, ξ, p and the force k p ξ (φ_i − φ_j)
    (``gradient`` ≠ 0: k ϖ (φ_i − φ_j), and no funnel check).

    Every evaluation checks Λ against (−h̲, h̄) (a non-finite Λ fails too) and sets the
    generator flag and the smallest such edge id in ``status``; with ``check`` (stage 0
    and samples) it also stores ϖ, Λ, ξ, p in ``edge_out``.
    """
    i = ends[e][0]
    j = ends[e][1]
    d = phi[b, i] - phi[b, j]
    dist2 = d.dot(d)
    varpi = dist2 - epar[e][0]
    lam = varpi * inv_rho_g
    lo = epar[e][1]
    hi = epar[e][2]
    # two divisions: ξ = ½ ln[(h̄/h̲)(Λ + h̲) / (h̄ − Λ)], p = (1/(Λ + h̲) + 1/(h̄ − Λ)) / ϱ
    a_lo = 1.0 / (lam + lo)
    b_hi = 1.0 / (hi - lam)
    xi = 0.5 * ti.log(epar[e][4] * (lam + lo) * b_hi)
    p = (a_lo + b_hi) * inv_rho_g
    if gradient:  # the comparison law without the log transform: k ϖ (φ_i − φ_j)
        force[e] = (epar[e][3] * varpi) * d
    else:
        force[e] = (epar[e][3] * p * xi) * d
    if ti.static(check):
        edge_out[e] = ti.Vector([varpi, lam, xi, p])
    if not gradient and (ti.math.isnan(lam) or not (lam > -lo and lam < hi)):
        ti.atomic_or(status[S_FLAGS], F_GENERATOR)
        ti.atomic_min(status[S_EDGE], e)
    if ti.static(record):
        edge_rec[e, 0] = ti.sqrt(dist2)
        edge_rec[e, 1] = varpi


@ti.func
def rk_update(a: ti.template(), i, kv, stage: ti.template(), dt):
    """Classical RK4 bookkeeping of one state array at agent i for stage 0..3."""
    if ti.static(stage == 0):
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
def agent_stage(i, stage: ti.template(), ts, phi: ti.template(), q: ti.template(),
                dq: ti.template(), x1: ti.template(), x2: ti.template(), x3: ti.template(),
                offs: ti.template(), inc_e: ti.template(), inc_s: ti.template(),
                force: ti.template(), theta: ti.template(), theta_hat: ti.template(),
                rho0: ti.template(), vw: ti.template(), cpsi: ti.template(),
                par: ti.template(), ipar: ti.template(), status: ti.template(),
                agent_rec: ti.template()):
    """Agent i: gather ς from its edges, then controller, plant and observer (SPEC §2–3).

    ``stage`` 0..3 advances the RK4 stage; `RECORD` writes the sample outputs instead.
    Every evaluation checks the tracking funnel; stage 0 and `RECORD` also check that
    the state is finite. An agent that fails a check does not update its state.
    """
    b = 0 if ti.static(stage == 0 or stage == RECORD) else 1
    # Module I: ς_i = v_i − Σ_c sign_c · force[e_c], in the fixed CSR order (no atomics).
    sig = vw[i] * ti.Vector([ts[2], ts[3]])
    for c in range(offs[i], offs[i + 1]):
        sig -= inc_s[c] * force[inc_e[c]]
    ph = phi[b, i]
    qq = q[b, i]
    w = dq[b, i]
    xh1 = x1[b, i]
    xh2 = x2[b, i]
    xh3 = x3[b, i]
    # Tracking controller (SPEC §3.3): z = φ, ż = ς.
    t_inf = par[P_T_RHO_INF]
    rho = (rho0[i] - t_inf) * ts[1] + t_inf
    inv_rho = 1.0 / rho
    s = (xh2 - sig) + par[P_LAM] * (xh1 - ph)
    lam = s * inv_rho
    r = 1.0 / ((1.0 + lam) * (1.0 - lam))
    xi = 0.5 * ti.log((1.0 + lam) * (1.0 + lam) * r)  # ½ ln((1 + Λ)/(1 − Λ))
    u = -(par[P_K] * inv_rho) * r * xi - xh3
    # Plant (SPEC §3.1): M q̈ + C q̇ + G = τ + d, τ = M̂ u [D4].
    th = theta[i]
    tn = theta_hat[i]
    c1 = ti.cos(qq[0])
    c2 = ti.cos(qq[1])
    s2 = ti.sin(qq[1])
    c12 = ti.cos(qq[0] + qq[1])
    tau = ti.Vector([
        (tn[0] + tn[1] + 2.0 * tn[2] * c2) * u[0] + (tn[1] + tn[2] * c2) * u[1],
        (tn[1] + tn[2] * c2) * u[0] + tn[1] * u[1],
    ])
    h = th[2] * s2
    cdq = ti.Vector([-h * w[1] * w[0] - h * (w[0] + w[1]) * w[1], h * w[0] * w[0]])
    grav = par[P_GRAV]
    gq = ti.Vector([th[3] * grav * c1 + th[4] * grav * c12, th[4] * grav * c12])
    cp = cpsi[i]
    dist = ti.Vector([ts[4] * cp[0] + ts[5] * cp[1] + ts[6], ts[5] * cp[0] - ts[4] * cp[1] + ts[6]])
    rhs = tau + dist - cdq - gq
    m11 = th[0] + th[1] + 2.0 * th[2] * c2
    m12 = th[1] + th[2] * c2
    m22 = th[1]
    inv_det = 1.0 / (m11 * m22 - m12 * m12)
    ddq = ti.Vector([m22 * rhs[0] - m12 * rhs[1], m11 * rhs[1] - m12 * rhs[0]]) * inv_det
    # FTESO (SPEC §3.2): sig^a(ε), once per joint for the three gains; the paper's
    # a = 3/4 (and a = 1/2) by square roots, any other a by exp(a ln|ε|).
    eps = qq - xh1
    se = eps
    kind = ipar[I_SIG]
    if kind != 1:
        a = par[P_A]
        for k in ti.static(range(2)):
            ae = ti.abs(eps[k])
            mag = 0.0
            if kind == 2:
                r2 = ti.sqrt(ae)
                mag = r2 * ti.sqrt(r2)
            elif kind == 3:
                mag = ti.sqrt(ae)
            elif ae > 0.0:
                mag = ti.exp(a * ti.log(ae))
            se[k] = ti.math.sign(eps[k]) * mag
    ok = 1
    if ti.static(stage == 0 or stage == RECORD):
        total = ph.sum() + qq.sum() + w.sum() + xh1.sum() + xh2.sum() + xh3.sum()
        if ti.math.isnan(total) or ti.math.isinf(total):
            ti.atomic_or(status[S_FLAGS], F_NONFINITE)
            ti.atomic_min(status[S_AGENT], i)
            ok = 0
    for k in ti.static(range(2)):
        if ti.math.isnan(lam[k]) or not (ti.abs(lam[k]) < 1.0):
            ti.atomic_or(status[S_FLAGS], F_TRACKING)
            ti.atomic_min(status[S_JOINT], 2 * i + k)
            ok = 0
    if ti.static(stage == RECORD):
        x3t = ddq - u
        for k in ti.static(range(2)):
            agent_rec[i, REC_PHI + k] = ph[k]
            agent_rec[i, REC_SIGMA + k] = sig[k]
            agent_rec[i, REC_Q + k] = qq[k]
            agent_rec[i, REC_DQ + k] = w[k]
            agent_rec[i, REC_XHAT + k] = xh1[k]
            agent_rec[i, REC_XHAT + 2 + k] = xh2[k]
            agent_rec[i, REC_XHAT + 4 + k] = xh3[k]
            agent_rec[i, REC_X3 + k] = x3t[k]
            agent_rec[i, REC_S + k] = s[k]
            agent_rec[i, REC_RHO + k] = rho[k]
            agent_rec[i, REC_U + k] = u[k]
            agent_rec[i, REC_TAU + k] = tau[k]
    elif ok == 1:
        dt = par[P_DT]
        al1 = par[P_ALPHA1]
        al2 = par[P_ALPHA2]
        al3 = par[P_ALPHA3]
        rk_update(phi, i, sig, stage, dt)
        rk_update(q, i, w, stage, dt)
        rk_update(dq, i, ddq, stage, dt)
        rk_update(x1, i, xh2 + al1 * se, stage, dt)
        rk_update(x2, i, xh3 + al2 * se + u, stage, dt)
        rk_update(x3, i, al3 * se, stage, dt)
