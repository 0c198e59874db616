"""The equations of SPEC.md §2–3 in plain numpy, vectorised over agents and edges.

Outside a funnel the log transforms are NaN; callers that may evaluate there wrap the call
in ``np.errstate`` (the reference executor does, once for the whole solve).

This is the reference executor's right-hand side and nothing else: readable, close to the
SPEC's notation, independent of the Taichi kernels (which must agree with it).

Shapes: ``n`` agents, ``l`` edges. ``phi``, ``q``, ``dq`` are ``[n, 2]``; the observer
state ``xhat`` is ``[n, 3, 2]`` (x̂_1, x̂_2, x̂_3 per joint). Units: positions in m,
joint angles in rad, rates per second, torques in N·m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .problem import Performance, Problem


def _pair(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """[n, 2] array with columns a and b (np.stack is slow for the tiny arrays of n = 4)."""
    out = np.empty((np.shape(a)[0], 2))
    out[:, 0] = a
    out[:, 1] = b
    return out


# ----------------------------------------------------------------- performance functions


def performance(t: float, perf: Performance, rho0: np.ndarray | float) -> np.ndarray | float:
    """ϱ(t) = (ϱ_0 − ϱ_∞) E(t) + ϱ_∞ with E(t) = e^{−l t} or (1 − t/T_f)^κ (SPEC §2, §3.3)."""
    if perf.form == "exponential":
        factor = np.exp(-perf.decay * t)
    else:
        factor = (1.0 - t / perf.t_f) ** perf.kappa if t < perf.t_f else 0.0
    return (rho0 - perf.rho_inf) * factor + perf.rho_inf


def sig(x: np.ndarray, a: float) -> np.ndarray:
    """sig^a(x) = |x|^a sign(x), element-wise."""
    return np.abs(x) ** a * np.sign(x)


# ----------------------------------------------------------------- Module I: generator


@dataclass(frozen=True)
class EdgeSignals:
    """Per-edge quantities of the generator at one instant, each ``[l]`` unless noted."""

    diff: np.ndarray  #: [l, 2] φ_i − φ_j (m)
    dist: np.ndarray  #: ‖φ_i − φ_j‖ (m)
    varpi: np.ndarray  #: ϖ_ij = ‖φ_i − φ_j‖² − Δ_ij² (m²)
    rho: float  #: ϱ_ij(t), the same for every edge (ϱ_ij(0) = 1)
    Lam: np.ndarray  #: Λ_ij = ϖ_ij / ϱ_ij
    xi: np.ndarray  #: ξ_ij, the log-transformed error
    p: np.ndarray  #: p_ij, the transform's gain


def edge_signals(phi: np.ndarray, t: float, prob: Problem) -> EdgeSignals:
    """ϖ, Λ, ξ and p of every edge (SPEC §2)."""
    i, j = prob.edges[:, 0], prob.edges[:, 1]
    diff = phi[i] - phi[j]
    dist2 = (diff * diff).sum(axis=1)
    varpi = dist2 - prob.delta**2
    rho = float(performance(t, prob.gen_perf, 1.0))
    Lam = varpi / rho
    lo, hi = prob.h_lo, prob.h_hi
    xi = 0.5 * np.log(hi * (Lam + lo) / (lo * (hi - Lam)))
    p = (1.0 / rho) * (1.0 / (Lam + lo) + 1.0 / (hi - Lam))
    return EdgeSignals(diff, np.sqrt(dist2), varpi, rho, Lam, xi, p)


def reference_velocity(t: float, prob: Problem) -> np.ndarray:
    """v_i(t) = w_i v0(t), v0 = A [sin ωt, cos ωt]; w from the velocity mode [D2]. [n, 2]."""
    a, w = prob.v_amplitude, prob.v_frequency
    v0 = a * np.array([np.sin(w * t), np.cos(w * t)])
    return prob.v_weight[:, None] * v0[None, :]


def generator_velocity(phi: np.ndarray, t: float, prob: Problem) -> tuple[np.ndarray, EdgeSignals]:
    """ς = −R(φ)^T P K ξ + v: the virtual agents' velocity [n, 2] (SPEC §2).

    With ``generator.law = "gradient"`` the log transform is dropped: ς = v − Rᵀ K ϖ.
    """
    sig_e = edge_signals(phi, t, prob)
    if prob.scenario.generator.law == "gradient":
        force = (prob.k_edge * sig_e.varpi)[:, None] * sig_e.diff
    else:
        force = (prob.k_edge * sig_e.p * sig_e.xi)[:, None] * sig_e.diff  # [l, 2]
    # Σ_{j∈N_i} over the signed incidence matrix B [n, l]: ς = v − B (k p ξ (φ_i − φ_j)).
    sigma = reference_velocity(t, prob) - prob.incidence @ force
    return sigma, sig_e


# ----------------------------------------------------------------- Module II: arms


def inertia(q: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M(q) of the two-link arm as its entries (M11, M12 = M21, M22), each [n] (SPEC §3.1)."""
    c2 = np.cos(q[:, 1])
    m12 = theta[:, 1] + theta[:, 2] * c2
    return theta[:, 0] + theta[:, 1] + 2.0 * theta[:, 2] * c2, m12, theta[:, 1]


def coriolis_times_rate(q: np.ndarray, dq: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """C(q, q̇) q̇ [n, 2], with C = [[−h q̇2, −h (q̇1 + q̇2)], [h q̇1, 0]], h = a3 sin q2."""
    h = theta[:, 2] * np.sin(q[:, 1])
    w1, w2 = dq[:, 0], dq[:, 1]
    return _pair(-h * w2 * w1 - h * (w1 + w2) * w2, h * w1 * w1)


def gravity(q: np.ndarray, theta: np.ndarray, g: float) -> np.ndarray:
    """G(q) [n, 2], with a4 in G1 [D3] (SPEC §3.1)."""
    c12 = np.cos(q[:, 0] + q[:, 1])
    g2 = theta[:, 4] * g * c12
    return _pair(theta[:, 3] * g * np.cos(q[:, 0]) + g2, g2)


def disturbance(t: float, prob: Problem) -> np.ndarray:
    """d_i(t) [n, 2] [D5]: sine A[sin(ωt+ψ_i), cos(ωt+ψ_i)], a step A[1, 1] for t ≥ t_s, or 0."""
    d = prob.dist
    if d.model == "sine":
        arg = d.omega * t + prob.psi
        return d.amplitude * _pair(np.sin(arg), np.cos(arg))
    if d.model == "step" and t >= d.step_time:
        return np.full((prob.n, 2), d.amplitude)
    return np.zeros((prob.n, 2))


def sym_matvec(m: tuple[np.ndarray, np.ndarray, np.ndarray], v: np.ndarray) -> np.ndarray:
    """M v [n, 2] for symmetric 2×2 matrices given as (M11, M12, M22)."""
    m11, m12, m22 = m
    return _pair(m11 * v[:, 0] + m12 * v[:, 1], m12 * v[:, 0] + m22 * v[:, 1])


def sym_solve(m: tuple[np.ndarray, np.ndarray, np.ndarray], b: np.ndarray) -> np.ndarray:
    """M⁻¹ b [n, 2] for symmetric 2×2 matrices given as (M11, M12, M22)."""
    m11, m12, m22 = m
    det = m11 * m22 - m12 * m12
    return _pair(m22 * b[:, 0] - m12 * b[:, 1], m11 * b[:, 1] - m12 * b[:, 0]) / det[
        :, None
    ]


@dataclass(frozen=True)
class ClosedLoop:
    """Everything the closed loop computes at one instant (SPEC §2–3)."""

    sigma: np.ndarray  #: [n, 2] ς = φ̇ = ż (m/s)
    edges: EdgeSignals
    rho: np.ndarray  #: [n, 2] tracking funnel ϱ_i(t) per joint
    s: np.ndarray  #: [n, 2] surface s = e2 + λ e1
    u: np.ndarray  #: [n, 2] virtual control u (rad/s²)
    tau: np.ndarray  #: [n, 2] torque τ = M̂ u (N·m)
    ddq: np.ndarray  #: [n, 2] joint acceleration q̈ (rad/s²)
    x3: np.ndarray  #: [n, 2] true total disturbance x_3 = q̈ − u
    dxhat: np.ndarray  #: [n, 3, 2] observer derivative


def closed_loop(
    t: float, phi: np.ndarray, q: np.ndarray, dq: np.ndarray, xhat: np.ndarray, prob: Problem
) -> ClosedLoop:
    """Evaluate generator, controller, plant and observer at time t (SPEC §2, §3.1–3.3)."""
    sigma, sig_e = generator_velocity(phi, t, prob)
    ctl = prob.controller
    # Tracking controller (SPEC §3.3, [D7]): z = φ, ż = ς.
    e1 = xhat[:, 0] - phi
    e2 = xhat[:, 1] - sigma
    s = e2 + ctl.lam * e1
    rho = performance(t, prob.track_perf, prob.rho0_track)
    Lam = s / rho
    xi = 0.5 * np.log((1.0 + Lam) / (1.0 - Lam))
    r = 1.0 / ((1.0 + Lam) * (1.0 - Lam))
    u = -(ctl.k / rho) * r * xi - xhat[:, 2]
    # Actuation and plant (SPEC §3.1, [D4]).
    tau = sym_matvec(inertia(q, prob.theta_hat), u)
    rhs = tau + disturbance(t, prob) - coriolis_times_rate(q, dq, prob.theta)
    ddq = sym_solve(inertia(q, prob.theta), rhs - gravity(q, prob.theta, prob.g))
    # Observer (SPEC §3.2), ε = x_1 − x̂_1.
    obs = prob.observer
    se = sig(q - xhat[:, 0], obs.a)
    dxhat = np.empty_like(xhat)
    dxhat[:, 0] = xhat[:, 1] + obs.alpha[0] * se
    dxhat[:, 1] = xhat[:, 2] + obs.alpha[1] * se + u
    dxhat[:, 2] = obs.alpha[2] * se
    return ClosedLoop(sigma, sig_e, rho, s, u, tau, ddq, ddq - u, dxhat)


# ----------------------------------------------------------------- state packing


def pack(phi: np.ndarray, q: np.ndarray, dq: np.ndarray, xhat: np.ndarray) -> np.ndarray:
    """Flatten the state into y [12 n]: φ, q, q̇ ([n, 2] each) then x̂ [n, 3, 2]."""
    return np.concatenate([phi.ravel(), q.ravel(), dq.ravel(), xhat.ravel()])


def unpack(y: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of `pack`: views (φ, q, q̇, x̂) into y."""
    k = 2 * n
    return (
        y[:k].reshape(n, 2),
        y[k : 2 * k].reshape(n, 2),
        y[2 * k : 3 * k].reshape(n, 2),
        y[3 * k :].reshape(n, 3, 2),
    )


def rhs(t: float, y: np.ndarray, prob: Problem) -> np.ndarray:
    """dy/dt of the whole closed loop, y as in `pack`."""
    phi, q, dq, xhat = unpack(y, prob.n)
    cl = closed_loop(t, phi, q, dq, xhat, prob)
    return pack(cl.sigma, dq, cl.ddq, cl.dxhat)
