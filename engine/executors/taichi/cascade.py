"""@ti.func blocks of the cascade integrator's Module II (docs/model.md §7.2).

Module II is n independent 10-state systems (q, q̇, x̂ per joint pair) driven by the
generator through φ_i(t) and ς_i(t). The cascade integrates it per agent with the whole
step in registers (the state read once and written once), by one of:
- classical RK4 on substeps of Module I's own step (`module2_rk4_substeps`, the default):
  φ and ς at every stage from the cubic Hermite interpolant of Module I's step (`hermite`),
  the time scalars from a table filled once per step of Module I, the joints' sin and cos
  once per substep (the plant's `kinematics_near` at the later stages);
- classical RK4 on Module I's own stages (`module2_rk4`, one shared step): the arithmetic
  of the whole-loop RK4, without its stage buffers;
- an L-stable, globally stiffly accurate IMEX Runge–Kutta pair of Ascher, Ruuth & Spiteri
  (1997), ARS(4,4,3) (order 3) or ARS(2,2,2) (order 2) (`module2_imex`), with one term
  implicit: the tracking funnel's g(s) = −(k/ϱ) r(Λ) ξ(Λ), Λ = s/ϱ. It enters x̂̇_2 with
  unit gain and q̈ through M⁻¹M̂, and ∂s/∂x̂_2 = 1, so each implicit stage is one monotone
  scalar equation per joint (`funnel_solve`) whose root lies inside (−ϱ, ϱ) for any step:
  the discrete scheme does not cross the funnel within a step, as the continuous system
  does not; a jump of ς at the step's start (an arrival [D12]) can still put its start state
  outside, which the step checks (docs/model.md §7.2). Everything else
  (plant, observer) is explicit. φ and ς at the inner stage times come from the cubic
  Hermite interpolant of the generator's step (`hermite`), whose ends are Module I's own
  values.

As in `blocks`, ``A`` is the argpack of `layout.EngineArrays`, ``V`` the run's compile-time
`variant.Variant` (the plant's equations are ``V.plant``'s) and names come from `params`.
"""

import taichi as ti

from ..schemes import RK4_SUBSTEPS
from .blocks import (
    agent_guards,
    arm_dynamics,
    bias_torque,
    feedforward_torque,
    measured,
    nominal_inertia,
    observer_rates,
    param_row,
    sig_pow,
    surface,
    tracking_law,
)
from .params import REAL, STATUS, TIME

#: Row of the substep time-scalar table (``tsub``, two rows per substep) of each RK4 stage.
_TSUB_ROW = (0, 1, 1, 2)

#: Newton iterations of `funnel_solve` at most (it converges in 2–5 from its start).
NEWTON_MAX = 60


@ti.func
def atanh(x):
    """artanh x = ½ ln((1 + x)/(1 − x)) for |x| < 1."""
    return 0.5 * ti.log((1.0 + x) / (1.0 - x))


@ti.func
def funnel_residual(x, beta, a):
    """F(x) = x + β artanh(x)/(1 − x²) − a, increasing and convex on [0, 1)."""
    return x + beta * atanh(x) / (1.0 - x * x) - a


@ti.func
def funnel_solve(lam_star, beta, tol):
    """The Λ in (−1, 1) with Λ + β artanh(Λ)/(1 − Λ²) = Λ*, β = γ h k/ϱ² ≥ 0.

    This is s = s* + γh g(s) divided by ϱ. The left side is odd and increasing from −∞ to
    ∞ on (−1, 1), so the root is unique, has the sign of Λ* and |Λ| < min(|Λ*|, 1): the
    solve never leaves the funnel, whatever Λ* (the explicit predictor may lie outside).
    For a = |Λ*| the start x0 = a/(1 + β) lies at or right of the root (artanh(x)/(1 − x²)
    ≥ x); when x0 ≥ 1, halving the gap to 1 from ½ finds a point right of it. Newton from the right
    of the root of an increasing convex function decreases monotonically to it, so every
    iterate stays in [root, x0] ⊂ [0, 1). Stops when a step falls below ``tol`` × x.
    """
    a = ti.abs(lam_star)
    x = a / (1.0 + beta)
    if not (x < 1.0):  # the predictor is far outside: halve the gap to 1 until right of it
        x = 0.5
        for _ in range(NEWTON_MAX):
            if funnel_residual(x, beta, a) >= 0.0:
                break
            x = 0.5 * (x + 1.0)
    for _ in range(NEWTON_MAX):
        at = atanh(x)
        om = 1.0 / (1.0 - x * x)
        f = x + beta * at * om - a  # funnel_residual, sharing artanh with the slope
        if not (f > 0.0):
            break
        df = 1.0 + beta * (1.0 + 2.0 * x * at) * om * om
        step = f / df
        x -= step
        if step <= tol * x:
            break
    return ti.math.sign(lam_star) * x


@ti.func
def funnel_term(s_star, rho, gh, A: ti.template(), V: ti.template()):
    """Per joint: the implicit stage's g = −(k/ϱ) r ξ at the root of s = s* + γh g(s), and its
    Λ = s/ϱ (m-vectors; ``gh`` = γh)."""
    k = A.reals[REAL.k]
    tol = A.reals[REAL.newton_tol]
    g = ti.Vector([0.0] * V.m)
    lam = ti.Vector([0.0] * V.m)
    for j in ti.static(range(V.m)):
        beta = gh * k / (rho[j] * rho[j])
        x = funnel_solve(s_star[j] / rho[j], beta, tol)
        lam[j] = x
        g[j] = -(k / rho[j]) * atanh(x) / (1.0 - x * x)
    return g, lam


@ti.func
def arm_matrices(i, A: ti.template(), V: ti.template(), kin):
    """M(q) and M̂(q) of agent i [D3, D4] in the plant's form (``kin``: its kinematics of q);
    M̂ is M where θ̂ = θ for every agent (`Variant.exact_nominal`)."""
    mt = V.plant.inertia(param_row(A.theta, i, V), kin)
    return mt, nominal_inertia(i, A, V, kin, mt)


@ti.func
def explicit_rates(i, A: ti.template(), V: ti.template(), ts, mt, mn, kin, qq, w, xh1, xh2,
                   xh3):
    """The explicit part of Module II's rates: (q̇, q̈ without the funnel term, x̂̇_1..3).

    q̈_E = M⁻¹(−M̂ x̂_3 + f + d − C q̇ − G) with f the feedforward, x̂̇_1 = x̂_2 + α1 sig^a ε,
    x̂̇_2 = α2 sig^a ε (its x̂_3 + u cancels to the implicit g), x̂̇_3 = α3 sig^a ε, with
    ε = q − x̂_1 (``mt``, ``mn``: M and M̂; ``kin``: the plant's kinematics of q).
    """
    ddq = V.plant.solve(mt, bias_torque(i, A, V, ts, kin, w) + feedforward_torque(i, A, V, kin, w)
                        - V.plant.times(mn, xh3))
    se = sig_pow(measured(i, A, V, qq) - xh1, A, V)
    p = ti.static(A.reals)
    return w, ddq, xh2 + p[REAL.alpha1] * se, p[REAL.alpha2] * se, p[REAL.alpha3] * se


@ti.func
def hermite(theta, h, ph0, sg0, slope, sg1):
    """φ and ς = φ̇ at t0 + θh from the cubic Hermite interpolant of the generator's step:
    φ(t0) = ph0, φ̇(t0) = sg0, φ(t1) − φ(t0) = h · slope, φ̇(t1) = sg1."""
    t2 = theta * theta
    t3 = t2 * theta
    ph = ph0 + h * ((3.0 * t2 - 2.0 * t3) * slope + (t3 - 2.0 * t2 + theta) * sg0
                    + (t3 - t2) * sg1)
    sg = (6.0 * (theta - t2)) * slope + (3.0 * t2 - 4.0 * theta + 1.0) * sg0 \
        + (3.0 * t2 - 2.0 * theta) * sg1
    return ph, sg


@ti.func
def tracking_rho(i, A: ti.template(), ts):
    """ϱ_i(t) per joint from E_track(t) of the time scalars."""
    t_inf = A.reals[REAL.t_rho_inf]
    return (A.rho0[i] - t_inf) * ts[TIME.e_track] + t_inf


@ti.func
def store_state(i, A: ti.template(), y):
    """Write agent i's Module II state y = (q, q̇, x̂_1, x̂_2, x̂_3) into buffer 0."""
    A.q[0, i] = y[0]
    A.dq[0, i] = y[1]
    A.xh1[0, i] = y[2]
    A.xh2[0, i] = y[3]
    A.xh3[0, i] = y[4]


@ti.func
def arm_rates(i, A: ti.template(), V: ti.template(), ts, ph, sg, kin, z):
    """Agent i's Module II rates at one RK4 stage of state z = (q, q̇, x̂_1, x̂_2, x̂_3), with
    the generator's φ, ς = ``ph``, ``sg``, the time scalars ``ts`` and ``kin`` = the plant's
    kinematics of q: (q̈, x̂̇_1, x̂̇_2, x̂̇_3, Λ of the tracking funnel, the state's sum for
    the finiteness guard)."""
    _, _, lam, u_law = tracking_law(i, A, ts, ph, sg, z[2], z[3], z[4])
    u, _, ddq = arm_dynamics(i, A, V, ts, kin, z[1], u_law)
    d1, d2, d3 = observer_rates(A, z[3], z[4], sig_pow(measured(i, A, V, z[0]) - z[2], A, V), u)
    total = z[0].sum() + z[1].sum() + z[2].sum() + z[3].sum() + z[4].sum()
    return ddq, d1, d2, d3, lam, total


@ti.func
def rk4_update(m: ti.template(), h, y0: ti.template(), z: ti.template(), acc: ti.template(),
               rate: ti.template()):
    """Classical RK4's bookkeeping after stage m (0..3) of a step of h, on the Python lists
    of 2-vectors (filled at compile time): the accumulator k1 + 2 k2 + 2 k3 in ``acc`` and
    the next stage input (after stage 3: the new state) in ``z``, from the step's start
    ``y0``."""
    for c in ti.static(range(5)):
        if ti.static(m == 0):
            acc[c] = rate[c]
            z[c] = y0[c] + (0.5 * h) * rate[c]
        elif ti.static(m == 1):
            acc[c] = acc[c] + 2.0 * rate[c]
            z[c] = y0[c] + (0.5 * h) * rate[c]
        elif ti.static(m == 2):
            acc[c] = acc[c] + 2.0 * rate[c]
            z[c] = y0[c] + h * rate[c]
        else:
            z[c] = y0[c] + (h / 6.0) * (acc[c] + rate[c])


@ti.func
def module2_rk4(i, A: ti.template(), V: ti.template(), ts0, tsm, ts1, h, ph0, k1, k2, k3, k4):
    """One classical RK4 step of agent i's Module II from t0 to t1 = t0 + h, in registers.

    Its stage inputs are Module I's own: φ0 + (h/2) k1, φ0 + (h/2) k2, φ0 + h k3 with the
    generator's slopes k1..k4 as ς, so the step performs the arithmetic of the whole-loop
    RK4 (`step.rk4_step`) in the same order, without stage buffers in memory. Each stage
    checks the tracking funnel (and stage 0 finiteness); an agent failing a guard is not
    updated.
    """
    y0 = [A.q[0, i], A.dq[0, i], A.xh1[0, i], A.xh2[0, i], A.xh3[0, i]]
    z = [y0[0], y0[1], y0[2], y0[3], y0[4]]
    acc = [y0[0], y0[1], y0[2], y0[3], y0[4]]
    ph = [ph0, ph0 + (0.5 * h) * k1, ph0 + (0.5 * h) * k2, ph0 + h * k3]
    sg = [k1, k2, k3, k4]
    ts = [ts0, tsm, tsm, ts1]
    base = V.plant.kinematics(y0[0])
    ok = 1
    for m in ti.static(range(4)):
        if ok == 1:
            tr = base
            if ti.static(m > 0):
                tr = V.plant.kinematics_near(base, y0[0], z[0])
            ddq, d1, d2, d3, lam, total = arm_rates(i, A, V, ts[m], ph[m], sg[m], tr, z)
            ok = agent_guards(i, A, V, m, total, lam)
            if ok == 0:
                ti.atomic_min(A.status[STATUS.arm_stage], m)
            rk4_update(m, h, y0, z, acc, [z[1], ddq, d1, d2, d3])
    if ok == 1:
        store_state(i, A, z)


@ti.func
def module2_rk4_substeps(i, A: ti.template(), V: ti.template(), sub, h, ph0, sg0, slope, sg1):
    """``sub`` classical RK4 steps of agent i's Module II over Module I's step of h, in registers.

    The stage inputs φ, ς come from the cubic Hermite interpolant of Module I's step
    (`hermite`: φ(t0) = ph0, ς(t0) = sg0, mean slope, ς(t1) = sg1) and the time scalars from
    the table ``tsub`` (row 2 s at substep s's start, 2 s + 1 at its midpoint). The state is
    read once and written once per step of Module I, and the plant's kinematics cost their
    library calls once per substep (its ``kinematics_near`` at the later stages). Each stage
    checks the tracking funnel (the first also finiteness); at a failure the earliest
    failing substep × 4 + stage goes to ``status.arm_stage`` and the agent is not updated.
    """
    q = A.q[0, i]
    w = A.dq[0, i]
    x1 = A.xh1[0, i]
    x2 = A.xh2[0, i]
    x3 = A.xh3[0, i]
    inv_sub = 1.0 / sub
    hs = h * inv_sub
    ok = 1
    for s in range(sub):
        if ok == 1:
            y0 = [q, w, x1, x2, x3]
            z = [q, w, x1, x2, x3]
            acc = [q, w, x1, x2, x3]
            base = V.plant.kinematics(q)
            for m in ti.static(range(4)):
                tr = base
                if ti.static(m > 0):
                    tr = V.plant.kinematics_near(base, y0[0], z[0])
                ph, sg = hermite((s + RK4_SUBSTEPS.c[m]) * inv_sub, h, ph0, sg0, slope, sg1)
                ts = A.tsub[2 * s + _TSUB_ROW[m]]
                ddq, d1, d2, d3, lam, total = arm_rates(i, A, V, ts, ph, sg, tr, z)
                if ok == 1:
                    if agent_guards(i, A, V, m, total, lam) == 0:
                        ti.atomic_min(A.status[STATUS.arm_stage], 4 * s + m)
                        ok = 0
                rk4_update(m, hs, y0, z, acc, [z[1], ddq, d1, d2, d3])
            if ok == 1:  # materialise the new state before overwriting the old
                nq, nw, n1, n2, n3 = z[0], z[1], z[2], z[3], z[4]
                q, w, x1, x2, x3 = nq, nw, n1, n2, n3
    if ok == 1:
        store_state(i, A, [q, w, x1, x2, x3])


@ti.func
def module2_imex(i, A: ti.template(), V: ti.template(), tab: ti.template(), ts, h, ph0, sg0,
                 slope, ph1, sg1):
    """One IMEX step (tableau ``tab``) of agent i's Module II from t0 to t1 = t0 + h.

    ``ts[m]`` are the time scalars at t0 + c_m h. Stage 0 is explicit; every later stage is
    an explicit predictor followed by the implicit funnel term (`funnel_term`). The
    tableaus are stiffly accurate: the new state is the last stage, whose Λ is the root of
    `funnel_solve`, so |Λ(t1)| < 1. The state it starts from is checked too: where what is
    latched jumps at t0 (ς from newly arrived views [D12]), Λ(t0) may lie outside the funnel,
    which the continuous system cannot leave and then has left, while the implicit stages
    would pull it back in. Writes the new state unless the start is outside the funnel
    (``status.arm_stage`` 0, at t0) or the new state is non-finite or (by rounding) outside
    it (stage 1, at t1): then sets the flag and culprit in ``status`` instead (`agent_guards`).
    All stages stay in registers: the state is read once and written once.
    """
    y = [A.q[0, i], A.dq[0, i], A.xh1[0, i], A.xh2[0, i], A.xh3[0, i]]
    lam0 = surface(A, ph0, sg0, y[2], y[3]) / tracking_rho(i, A, ts[0])
    start_ok = agent_guards(i, A, V, 1, 0.0, lam0)  # (stage 1: Λ only, no finiteness)
    if start_ok == 0:
        ti.atomic_min(A.status[STATUS.arm_stage], 0)
    base = V.plant.kinematics(y[0])
    mt, mn = arm_matrices(i, A, V, base)
    # per stage: explicit rates (5 m-vectors) and implicit term (M⁻¹M̂ g, g); Python lists
    # filled at compile time (the loops over stages are static)
    ex = [y] * tab.stages
    im = [(y[0], y[0])] * tab.stages
    r0 = explicit_rates(i, A, V, ts[0], mt, mn, base, y[0], y[1], y[2], y[3], y[4])
    for c in ti.static(range(5)):
        ex[0][c] = r0[c]
    last = [y[0]] * 6  # the last stage: its state, then its Λ
    for m in ti.static(range(1, tab.stages)):
        z = [y[0], y[1], y[2], y[3], y[4]]
        for j in ti.static(range(m)):
            if ti.static(tab.a_e[m][j] != 0.0):
                for c in ti.static(range(5)):
                    z[c] = z[c] + (h * tab.a_e[m][j]) * ex[j][c]
            if ti.static(j >= 1 and tab.a_i[m][j] != 0.0):
                z[1] = z[1] + (h * tab.a_i[m][j]) * im[j][0]
                z[3] = z[3] + (h * tab.a_i[m][j]) * im[j][1]
        ph = ph1
        sg = sg1
        if ti.static(tab.c[m] < 1.0):
            ph, sg = hermite(tab.c[m], h, ph0, sg0, slope, sg1)
        gh = h * tab.a_i[m][m]
        g, lam = funnel_term(surface(A, ph, sg, z[2], z[3]), tracking_rho(i, A, ts[m]), gh, A, V)
        tr = V.plant.kinematics_near(base, y[0], z[0])
        mt, mn = arm_matrices(i, A, V, tr)
        bg = V.plant.solve(mt, V.plant.times(mn, g))  # M⁻¹ M̂ g at this stage's q
        z[1] = z[1] + gh * bg
        z[3] = z[3] + gh * g
        im[m][0] = bg
        im[m][1] = g
        if ti.static(m < tab.stages - 1):
            r = explicit_rates(i, A, V, ts[m], mt, mn, tr, z[0], z[1], z[2], z[3], z[4])
            for c in ti.static(range(5)):
                ex[m][c] = r[c]
        else:
            for c in ti.static(range(5)):
                last[c] = z[c]
            last[5] = lam
    total = last[0].sum() + last[1].sum() + last[2].sum() + last[3].sum() + last[4].sum()
    if start_ok == 1:
        if agent_guards(i, A, V, 0, total, last[5]) == 0:
            ti.atomic_min(A.status[STATUS.arm_stage], 1)
        else:
            store_state(i, A, last)
