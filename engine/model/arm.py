"""Module II plants: the two-link arm (docs/model.md §3.1) and its disturbance [D5].

Each agent's 2×2 symmetric inertia is carried as its entries (M11, M12, M22), each [n].
"""

from __future__ import annotations

import numpy as np

from .params import Disturbance

Sym2 = tuple[np.ndarray, np.ndarray, np.ndarray]


def pair(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """[n, 2] array with columns a and b (np.stack is slow for the tiny arrays of n = 4)."""
    out = np.empty((np.shape(a)[0], 2))
    out[:, 0] = a
    out[:, 1] = b
    return out


def inertia(q: np.ndarray, theta: np.ndarray) -> Sym2:
    """M(q) as (M11, M12 = M21, M22), each [n]; q [n, 2] (rad), θ [n, 5]."""
    c2 = np.cos(q[:, 1])
    m12 = theta[:, 1] + theta[:, 2] * c2
    return theta[:, 0] + theta[:, 1] + 2.0 * theta[:, 2] * c2, m12, theta[:, 1]


def coriolis_times_rate(q: np.ndarray, dq: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """C(q, q̇) q̇ [n, 2] (N·m), C = [[−h q̇2, −h (q̇1 + q̇2)], [h q̇1, 0]], h = a3 sin q2."""
    h = theta[:, 2] * np.sin(q[:, 1])
    w1, w2 = dq[:, 0], dq[:, 1]
    return pair(-h * w2 * w1 - h * (w1 + w2) * w2, h * w1 * w1)


def gravity(q: np.ndarray, theta: np.ndarray, g: float) -> np.ndarray:
    """G(q) [n, 2] (N·m), with a4 in G1 [D3]."""
    c12 = np.cos(q[:, 0] + q[:, 1])
    g2 = theta[:, 4] * g * c12
    return pair(theta[:, 3] * g * np.cos(q[:, 0]) + g2, g2)


def applied_torque(q: np.ndarray, dq: np.ndarray, u: np.ndarray, arms, feedforward: str
                   ) -> np.ndarray:
    """τ [n, 2] (N·m): M̂(q) u [D4], plus Ĝ(q) ("gravity") or Ĉ(q, q̇) q̇ + Ĝ(q) ("model"),
    all with the controller's nominal θ̂ (``controller.feedforward``)."""
    tau = sym_matvec(inertia(q, arms.theta_hat), u)
    if feedforward in ("gravity", "model"):
        tau = tau + gravity(q, arms.theta_hat, arms.g)
    if feedforward == "model":
        tau = tau + coriolis_times_rate(q, dq, arms.theta_hat)
    return tau


def disturbance(t: float, d: Disturbance, n: int) -> np.ndarray:
    """d_i(t) [n, 2] (N·m): A[sin(ωt+ψ_i), cos(ωt+ψ_i)], a step A[1, 1] for t ≥ t_s, or 0."""
    if d.model == "sine":
        arg = d.omega * t + d.psi
        return d.amplitude * pair(np.sin(arg), np.cos(arg))
    if d.model == "step" and t >= d.step_time:
        return np.full((n, 2), d.amplitude)
    return np.zeros((n, 2))


def sym_matvec(m: Sym2, v: np.ndarray) -> np.ndarray:
    """M v [n, 2] for symmetric 2×2 matrices given as (M11, M12, M22)."""
    m11, m12, m22 = m
    return pair(m11 * v[:, 0] + m12 * v[:, 1], m12 * v[:, 0] + m22 * v[:, 1])


def sym_solve(m: Sym2, b: np.ndarray) -> np.ndarray:
    """M⁻¹ b [n, 2] for symmetric 2×2 matrices given as (M11, M12, M22)."""
    m11, m12, m22 = m
    det = m11 * m22 - m12 * m12
    return pair(m22 * b[:, 0] - m12 * b[:, 1], m11 * b[:, 1] - m12 * b[:, 0]) / det[:, None]


def acceleration(t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, theta: np.ndarray,
                 g: float, d: Disturbance) -> np.ndarray:
    """q̈ = M⁻¹(τ + d − C q̇ − G) [n, 2] (rad/s²)."""
    rhs = tau + disturbance(t, d, q.shape[0]) - coriolis_times_rate(q, dq, theta)
    return sym_solve(inertia(q, theta), rhs - gravity(q, theta, g))
