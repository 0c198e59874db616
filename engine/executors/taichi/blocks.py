"""@ti.func building blocks of the closed loop, one per equation group of docs/model.md.

Written independently of `engine.model` (the numpy reference); the two are checked
against each other at single instants (tests/test_rhs.py) and over whole runs. All
arithmetic is in Taichi's default float (f64 or f32, set at `ti.init`). Per agent, φ and
ς are d-vectors and the joint quantities m-vectors; ``V`` is the run's compile-time
`variant.Variant` (d, m, the law's and the plant's Taichi forms, digital control, record
columns): the law's edge force and the plant's equations are those forms' methods
(``V.law.edge_force``, ``V.plant.inertia`` …). ``A`` is the
argpack of `engine.executors.taichi.layout.EngineArrays`, and every scalar, column and
code is a name from `engine.executors.taichi.params`.
"""

import taichi as ti

from ...model.links_ti import message_lost
from .params import (
    DISTURBANCE,
    EDGE_RECORD,
    FEEDFORWARD,
    FLAG,
    FORM,
    INT,
    REAL,
    SIG,
    STATUS,
    TIME,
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
    """Everything that depends on time only, computed once per stage: the vector of
    `TIME` (ϱ_ij(t), E_track(t), the two nonzero entries of v0, A sin ωt, A cos ωt and
    the step term of the disturbance, `disturbance`)."""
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
    out = ti.Vector([0.0] * TIME.size)
    out[TIME.rho_g] = rho_g
    out[TIME.e_track] = e_t
    out[TIME.v0] = vx
    out[TIME.v0 + 1] = vy
    out[TIME.d_sin] = ds
    out[TIME.d_cos] = dc
    out[TIME.d_step] = st
    out[TIME.t] = t
    return out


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
def view_position(c, A: ti.template(), V: ti.template(), ts):
    """φ̃ of directed edge c = 2e + end at the stage's time [D12]: from the newest message
    (``V.links.view``), or under continuous links the sender's past at t − τ_c
    (``V.links.past``)."""
    out = ti.Vector([0.0] * V.d)
    if ti.static(V.links.continuous):
        dt = A.reals[REAL.dt]
        sender = A.ends[c // 2][1 - c % 2]
        out = V.links.past(A.ring_phi, A.ring_sigma, sender, ts[TIME.t] - A.link_delay[c] * dt,
                           A.ints[INT.link_every] * dt, A.ints[INT.ring])
    else:
        out = V.links.view(A.view_phi[c], A.view_sigma[c], A.view_time[c], ts[TIME.t])
    return out


@ti.func
def edge_term(d, par, A: ti.template(), V: ti.template(), inv_rho_g):
    """An edge's term from its difference vector d (the true φ_i − φ_j, or an agent's own
    view): ϖ, and the law's force (``V.law``: k p ξ d for the paper's) with 1 where ϖ is
    inside the funnel the law keeps (0 outside, or for a non-finite Λ); and ‖d‖²."""
    dist2 = d.dot(d)
    varpi = dist2 - par[0]
    Lam = varpi * inv_rho_g
    # two divisions: ξ = ½ ln[(h̄/h̲)(Λ + h̲) / (h̄ − Λ)], p = (1/(Λ + h̲) + 1/(h̄ − Λ)) / ϱ
    a_lo = 1.0 / (Lam + par[1])
    b_hi = 1.0 / (par[2] - Lam)
    force, inside = V.law.edge_force(d, varpi, Lam, a_lo, b_hi, inv_rho_g, par)
    return varpi, force, inside, dist2


@ti.func
def own_view_term(c, pos, A: ti.template(), V: ti.template(), ts, inv_rho_g):
    """Directed edge c's own view [D12]: `edge_term` of pos − φ̃_c, pos the holder's φ (m);
    its ϖ, its force and whether it lies inside its funnel."""
    varpi, force, inside, _ = edge_term(pos - view_position(c, A, V, ts), A.epar[c // 2], A, V,
                                        inv_rho_g)
    return varpi, force, inside


@ti.func
def flag_view(c, A: ti.template()):
    """An own view outside its funnel: the view flag, and directed edge c if it is the
    smallest such."""
    ti.atomic_or(A.status[STATUS.flags], FLAG.view)
    ti.atomic_min(A.status[STATUS.view], c)


@ti.func
def edge_stage(e, b, A: ti.template(), V: ti.template(), ts, inv_rho_g, record: ti.template(),
               slot, hp, predict: ti.template()):
    """Generator edge e at buffer b (or at the predicted stage input, `stage_position`): ϖ,
    Λ and the law's force (`edge_term`).

    Exact links: one term, from φ_i − φ_j; an edge outside the funnel the law keeps sets the
    generator flag and the smallest such edge id in ``status``. Own views (``V.links.viewed``,
    [D12]): each endpoint's own view, φ_i − φ̃_ij into ``force`` and φ_j − φ̃_ji into
    ``force_b``; a view outside its funnel sets the view flag and the smallest directed edge
    2e + end. ``record`` stores the edge's record columns (true distance and ϖ, and the
    views' ϖ) in record slot ``slot``.
    """
    i = A.ends[e][0]
    j = A.ends[e][1]
    pi = stage_position(i, b, A, hp, predict)
    pj = stage_position(j, b, A, hp, predict)
    par = A.epar[e]  # (Δ², h̲, h̄, k, h̄/h̲)
    if ti.static(not V.links.viewed):
        varpi, force, inside, dist2 = edge_term(pi - pj, par, A, V, inv_rho_g)
        A.force[e] = force
        if inside == 0:
            ti.atomic_or(A.status[STATUS.flags], FLAG.generator)
            ti.atomic_min(A.status[STATUS.edge], e)
        if ti.static(record):
            A.edge_rec[slot, e, EDGE_RECORD.edge_dist] = ti.sqrt(dist2)
            A.edge_rec[slot, e, EDGE_RECORD.edge_varpi] = varpi
    else:
        va, fa, ina = own_view_term(2 * e, pi, A, V, ts, inv_rho_g)
        vb, fb, inb = own_view_term(2 * e + 1, pj, A, V, ts, inv_rho_g)
        A.force[e] = fa
        A.force_b[e] = fb
        if ina == 0 or inb == 0:
            flag_view(2 * e + (0 if ina == 0 else 1), A)
        if ti.static(record):
            d = pi - pj
            A.edge_rec[slot, e, EDGE_RECORD.edge_dist] = ti.sqrt(d.dot(d))
            A.edge_rec[slot, e, EDGE_RECORD.edge_varpi] = d.dot(d) - par[0]
            A.edge_rec[slot, e, EDGE_RECORD.edge_views] = va
            A.edge_rec[slot, e, EDGE_RECORD.edge_views + 1] = vb


@ti.func
def gather_sigma(i, A: ti.template(), V: ti.template(), ts):
    """ς_i = v_i − Σ_c sign_c · force[e_c] over agent i's edges, in the fixed CSR order
    (no atomics: the same bits for any thread count); v0 = A_v [sin, cos, 0, …] in R^d.
    Where agents act on own views (sampled or continuous delayed links) each end takes its
    own view's force (``force`` or ``force_b``)."""
    sigma = A.vw[i] * ti.Vector([ts[TIME.v0], ts[TIME.v0 + 1]] + [0.0] * (V.d - 2))
    for c in range(A.offs[i], A.offs[i + 1]):
        if ti.static(V.links.viewed):
            if A.inc_s[c] > 0:
                sigma -= A.force[A.inc_e[c]]
            else:
                sigma -= A.force_b[A.inc_e[c]]
        else:
            sigma -= A.inc_s[c] * A.force[A.inc_e[c]]
    return sigma


# ----------------------------------------------------------------- Module II (docs/model.md §3)


@ti.func
def surface(A: ti.template(), ph, sigma, xh1, xh2):
    """§3.3 [D7]: the sliding surface s = e2 + λ e1 = (x̂_2 − ς) + λ (x̂_1 − φ) per joint."""
    return (xh2 - sigma) + A.reals[REAL.lam] * (xh1 - ph)


@ti.func
def tracking_law(i, A: ti.template(), ts, ph, sigma, xh1, xh2, xh3):
    """§3.3: s (`surface`), ϱ_i, Λ = s/ϱ and u = −(k/ϱ) r ξ − x̂_3."""
    t_inf = A.reals[REAL.t_rho_inf]
    rho = (A.rho0[i] - t_inf) * ts[TIME.e_track] + t_inf
    inv_rho = 1.0 / rho
    s = surface(A, ph, sigma, xh1, xh2)
    Lam = s * inv_rho
    r = 1.0 / ((1.0 + Lam) * (1.0 - Lam))
    xi = 0.5 * ti.log((1.0 + Lam) * (1.0 + Lam) * r)  # ½ ln((1 + Λ)/(1 − Λ))
    u = -(A.reals[REAL.k] * inv_rho) * r * xi - xh3
    return s, rho, Lam, u


@ti.func
def disturbance(i, A: ti.template(), V: ti.template(), ts):
    """d_i(t) [D5, §8]: joint k gets A sin(ωt + ψ_i + kπ/2), i.e. ± A sin or ± A cos of
    ωt + ψ_i from the time scalars and (cos ψ_i, sin ψ_i), plus the step term."""
    cp = A.cpsi[i]
    wave = ti.Vector([ts[TIME.d_sin] * cp[0] + ts[TIME.d_cos] * cp[1],
                      ts[TIME.d_cos] * cp[0] - ts[TIME.d_sin] * cp[1]])
    out = ti.Vector([0.0] * V.m)
    for k in ti.static(range(V.m)):
        if ti.static(k % 4 < 2):
            out[k] = wave[k % 2] + ts[TIME.d_step]
        else:
            out[k] = -wave[k % 2] + ts[TIME.d_step]
    return out


@ti.func
def param_row(a: ti.template(), i, V: ti.template()):
    """Agent i's parameter row of ``a`` (``A.theta`` or ``A.theta_hat``, [n, P]) as a
    P-vector."""
    return ti.Vector([a[i, c] for c in ti.static(range(V.params))])


@ti.func
def nominal_row(i, A: ti.template(), V: ti.template()):
    """Agent i's nominal θ̂_i: θ_i's row itself where θ̂ = θ for every agent
    (`Variant.exact_nominal`), so that what θ and θ̂ give alike is computed once."""
    if ti.static(V.exact_nominal):
        return param_row(A.theta, i, V)
    else:
        return param_row(A.theta_hat, i, V)


@ti.func
def nominal_inertia(i, A: ti.template(), V: ti.template(), kin, mass):
    """M̂(q) of agent i: ``mass`` (M(q), already computed) where θ̂ = θ for every agent
    (`Variant.exact_nominal`), else from its nominal row."""
    nominal = mass
    if ti.static(not V.exact_nominal):
        nominal = V.plant.inertia(param_row(A.theta_hat, i, V), kin)
    return nominal


@ti.func
def gravity_direction(A: ti.template()):
    """The unit direction of gravity in the base frame (plants that use it)."""
    return ti.Vector([A.reals[REAL.gdir_x], A.reals[REAL.gdir_y], A.reals[REAL.gdir_z]])


@ti.func
def bias_torque(i, A: ti.template(), V: ti.template(), ts, kin, w):
    """§3.1: d − C(q, q̇) q̇ − G(q) of agent i with its true θ (``kin``: the plant's
    kinematics of q)."""
    return V.plant.net_load(param_row(A.theta, i, V), kin, w, disturbance(i, A, V, ts),
                            A.reals[REAL.grav], gravity_direction(A))


@ti.func
def feedforward_torque(i, A: ti.template(), V: ti.template(), kin, w):
    """§3.3: what τ adds to M̂ u: 0, Ĝ(q) ("gravity") or Ĉ(q, q̇) q̇ + Ĝ(q) ("model"), with
    the nominal θ̂ (``controller.feedforward``; ``kin``: the plant's kinematics of q)."""
    ff = ti.Vector([0.0] * V.m)
    kind = A.ints[INT.feedforward]
    if kind != FEEDFORWARD.none:
        tn = nominal_row(i, A, V)
        ff = V.plant.gravity(tn, kin, A.reals[REAL.grav], gravity_direction(A))
        if kind == FEEDFORWARD.model:
            ff += V.plant.coriolis(tn, kin, w)
    return ff


@ti.func
def actuation(i, A: ti.template(), V: ti.template(), kin, w, u, nominal):
    """§3.3, [D14]: (the input the observer is told, the applied τ): τ = M̂(q) u [D4] plus
    the feedforward, through the actuators ``V.actuator`` (a clip, or none), and the
    observer told M̂⁻¹(τ − feedforward) where the actuator ``corrects_input`` (``kin``: the
    plant's kinematics of q; ``nominal``: M̂(q), `nominal_inertia`)."""
    ff = feedforward_torque(i, A, V, kin, w)
    tau = V.actuator.apply(V.plant.times(nominal, u) + ff, A.reals[REAL.tau_max])
    told = u
    if ti.static(V.actuator.corrects_input):
        told = V.plant.solve(nominal, tau - ff)
    return told, tau


@ti.func
def arm_dynamics(i, A: ti.template(), V: ti.template(), ts, kin, w, u):
    """§3.1: the applied (u, τ) and q̈ = M⁻¹(τ + d − C q̇ − G) (``kin``: the plant's
    kinematics of q; u as told to the observer, `actuation`).

    Continuous control applies the tracking law's u through `actuation`; a digital
    controller (``V.digital``, compile-time) the (u, τ) held since its last control instant
    (§3.4)."""
    mass, load = V.plant.dynamics(param_row(A.theta, i, V), kin, w, disturbance(i, A, V, ts),
                                  A.reals[REAL.grav], gravity_direction(A))
    u_applied = u
    tau = u  # an m-vector, set below
    if ti.static(V.digital):
        u_applied = A.held[0, i]
        tau = A.held[1, i]
    else:
        u_applied, tau = actuation(i, A, V, kin, w, u, nominal_inertia(i, A, V, kin, mass))
    ddq = V.plant.solve(mass, tau + load)
    return u_applied, tau, ddq


@ti.func
def sample_sensor(i, A: ti.template(), V: ti.template(), index):
    """[D13]: the sampled sensor's reading at its instant ``index`` from buffer 0's q, into
    ``sensed``."""
    A.sensed[i] = V.sensor.sample(A.rng_key[0], i, index, A.q[0, i], A.reals[REAL.noise],
                                  A.reals[REAL.quantum])


@ti.func
def send_message(i, A: ti.template(), V: ti.template(), ts, tick, kept: ti.template()):
    """[D12]: agent i's message at ``tick`` if it sends there (k · every + its phase): its
    φ (buffer 0) and ς, into ring slot k mod K. ς is the cascade's kept first slope
    (``kept``: ς at this instant with the views held before it, as the step that ends here
    left it), else gathered from the forces of buffer 0, which must be computed."""
    late = tick - A.link_phase[i]
    every = A.ints[INT.link_every]
    if late >= 0 and late % every == 0:
        slot = (late // every) % A.ints[INT.ring]
        A.ring_phi[slot, i] = A.phi[0, i]
        if ti.static(kept):
            A.ring_sigma[slot, i] = A.gen[1, i]
        else:
            A.ring_sigma[slot, i] = gather_sigma(i, A, V, ts)


@ti.func
def receive_messages(i, A: ti.template(), V: ti.template(), ts, tick, kept: ti.template()):
    """[D12]: every message due at ``tick`` on agent i's incoming directed edges, each lost
    (`links_ti.message_lost`), cut (range: the true distance at least R_ij), or delivered
    (the sender's ring slot becomes the view). Agent i's own edges only: no atomics but
    the guard's.

    ``kept``: the cascade keeps ς(t) as the next step's first slope, and a new view changes
    it. A delivered view's force (φ_i − φ̃ at buffer 0, `own_view_term`, with its guard)
    replaces its end's, and agent i's kept ς is gathered again; the other ends' forces are
    those the step that ends here computed at this instant, so only the receivers of an
    arrival pay for it."""
    every = A.ints[INT.link_every]
    inv_rho_g = 1.0 / ts[TIME.rho_g]
    changed = 0
    for c in range(A.offs[i], A.offs[i + 1]):
        e = A.inc_e[c]
        end = 0 if A.inc_s[c] > 0 else 1
        dv = 2 * e + end
        sender = A.ends[e][1 - end]
        offset = A.link_delay[dv] + A.link_phase[sender]  # message k arrives k every later
        if tick >= offset and (tick - offset) % every == 0:
            k = (tick - offset) // every
            lost, bad = message_lost(A.rng_key[0], i, sender, k, A.view_bad[dv],
                                     A.reals[REAL.loss], A.ints[INT.burst],
                                     A.reals[REAL.good_to_bad], A.reals[REAL.bad_to_good])
            A.view_bad[dv] = bad
            cut = 0
            if lost == 0 and A.ints[INT.range_cut] != 0:
                d = A.phi[0, i] - A.phi[0, sender]
                par = A.epar[e]
                if d.dot(d) >= par[0] + par[2]:  # ‖φ_i − φ_j‖² ≥ Δ² + h̄ = R²
                    cut = 1
            if lost != 0:
                A.msg_lost[i] += 1.0
            elif cut != 0:
                A.msg_cut[i] += 1.0
            else:
                slot = k % A.ints[INT.ring]
                A.view_phi[dv] = A.ring_phi[slot, sender]
                A.view_sigma[dv] = A.ring_sigma[slot, sender]
                A.view_time[dv] = (k * every + A.link_phase[sender]) * A.reals[REAL.dt]
                if ti.static(kept):
                    _, force, inside = own_view_term(dv, A.phi[0, i], A, V, ts, inv_rho_g)
                    if end == 0:
                        A.force[e] = force
                    else:
                        A.force_b[e] = force
                    if inside == 0:
                        flag_view(dv, A)
                    changed = 1
    if ti.static(kept):
        if changed != 0:
            A.gen[1, i] = gather_sigma(i, A, V, ts)


@ti.func
def latch_control(i, A: ti.template(), V: ti.template(), ts, kept: ti.template()):
    """§3.4: a digital controller's output at a control instant from buffer 0: u of the
    tracking law through `actuation`, into ``held``. ς is the cascade's kept first slope
    (``kept``: ς at this instant with the views after its arrivals), else gathered from the
    forces of buffer 0, which must be computed."""
    qq = A.q[0, i]
    sigma = A.gen[1, i]
    if ti.static(not kept):
        sigma = gather_sigma(i, A, V, ts)
    _, _, _, u = tracking_law(i, A, ts, A.phi[0, i], sigma, A.xh1[0, i], A.xh2[0, i],
                              A.xh3[0, i])
    kin = V.plant.kinematics(qq)
    told, tau = actuation(i, A, V, kin, A.dq[0, i], u,
                          V.plant.inertia(nominal_row(i, A, V), kin))
    A.held[0, i] = told
    A.held[1, i] = tau


@ti.func
def measured(i, A: ti.template(), V: ti.template(), qq):
    """[D13]: what the observer's innovation reads for agent i: the sampled sensor's held y,
    or (the paper's exact sensor) q itself."""
    y = qq
    if ti.static(V.sensor.sampled):
        y = A.sensed[i]
    return y


@ti.func
def sig_pow(eps, A: ti.template(), V: ti.template()):
    """§3.2: sig^a(ε) per joint, once for the three gains; the paper's a = 3/4 (and a = 1/2)
    by square roots, a = 1 as is, any other a by exp(a ln|ε|)."""
    se = eps
    kind = A.ints[INT.sig_kind]
    if kind != SIG.linear:
        a = A.reals[REAL.a]
        for k in ti.static(range(V.m)):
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
def agent_guards(i, A: ti.template(), V: ti.template(), stage: ti.template(), state_sum, Lam):
    """1 if agent i may update: its state is finite (checked at stage 0 and in the
    evaluations) and every joint is inside the tracking funnel |Λ| < 1; else sets the
    flag and the smallest culprit (agent, or joint m i + k) in ``status`` and returns 0."""
    ok = 1
    if ti.static(stage == 0 or stage < 0):
        if ti.math.isnan(state_sum) or ti.math.isinf(state_sum):
            ti.atomic_or(A.status[STATUS.flags], FLAG.nonfinite)
            ti.atomic_min(A.status[STATUS.agent], i)
            ok = 0
    for k in ti.static(range(V.m)):
        if ti.math.isnan(Lam[k]) or not (ti.abs(Lam[k]) < 1.0):
            ti.atomic_or(A.status[STATUS.flags], FLAG.tracking)
            ti.atomic_min(A.status[STATUS.joint], V.m * i + k)
            ok = 0
    return ok


@ti.func
def record_agent(i, A: ti.template(), V: ti.template(), slot, ph, sigma, qq, w, xh1, xh2,
                 xh3, x3, s, rho, u, tau):
    """Write agent i's record columns (``V.record``) in record slot ``slot``."""
    for k in ti.static(range(V.d)):
        A.agent_rec[slot, i, V.record.phi + k] = ph[k]
        A.agent_rec[slot, i, V.record.sigma + k] = sigma[k]
    for k in ti.static(range(V.m)):
        A.agent_rec[slot, i, V.record.q + k] = qq[k]
        A.agent_rec[slot, i, V.record.dq + k] = w[k]
        A.agent_rec[slot, i, V.record.xhat + k] = xh1[k]
        A.agent_rec[slot, i, V.record.xhat + V.m + k] = xh2[k]
        A.agent_rec[slot, i, V.record.xhat + 2 * V.m + k] = xh3[k]
        A.agent_rec[slot, i, V.record.x3 + k] = x3[k]
        A.agent_rec[slot, i, V.record.s + k] = s[k]
        A.agent_rec[slot, i, V.record.rho + k] = rho[k]
        A.agent_rec[slot, i, V.record.u + k] = u[k]
        A.agent_rec[slot, i, V.record.tau + k] = tau[k]
    if ti.static(V.links.viewed):
        A.agent_rec[slot, i, V.record.messages] = A.msg_lost[i]
        A.agent_rec[slot, i, V.record.messages + 1] = A.msg_cut[i]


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
def agent_stage(i, stage: ti.template(), ts, A: ti.template(), dt, slot, V: ti.template()):
    """Agent i: gather ς, tracking law, arm, observer, guards, then update or record.

    ``stage`` 0..3 advances the RK4 stage of step ``dt``; `RECORD` writes the sample
    outputs into record slot ``slot`` and `DERIVATIVE` the right-hand side instead. An
    agent that fails a guard does not update its state. ``V.digital``: the held output
    drives plant and observer (a digital controller, §3.4).
    """
    b = input_buffer(stage)
    sigma = gather_sigma(i, A, V, ts)
    ph = A.phi[b, i]
    qq = A.q[b, i]
    w = A.dq[b, i]
    xh1 = A.xh1[b, i]
    xh2 = A.xh2[b, i]
    xh3 = A.xh3[b, i]
    s, rho, Lam, u_law = tracking_law(i, A, ts, ph, sigma, xh1, xh2, xh3)
    u, tau, ddq = arm_dynamics(i, A, V, ts, V.plant.kinematics(qq), w, u_law)
    se = sig_pow(measured(i, A, V, qq) - xh1, A, V)
    state_sum = ph.sum() + qq.sum() + w.sum() + xh1.sum() + xh2.sum() + xh3.sum()
    ok = agent_guards(i, A, V, stage, state_sum, Lam)
    if ti.static(stage == RECORD):
        record_agent(i, A, V, slot, ph, sigma, qq, w, xh1, xh2, xh3, ddq - u, s, rho, u, tau)
    elif ok == 1:
        d1, d2, d3 = observer_rates(A, xh2, xh3, se, u)
        rk_update(A.phi, i, sigma, stage, dt)
        rk_update(A.q, i, w, stage, dt)
        rk_update(A.dq, i, ddq, stage, dt)
        rk_update(A.xh1, i, d1, stage, dt)
        rk_update(A.xh2, i, d2, stage, dt)
        rk_update(A.xh3, i, d3, stage, dt)
