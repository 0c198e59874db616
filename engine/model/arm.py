"""Module II's actuation, disturbance and plant acceleration, for any `Plant`
(docs/model.md §3.1, §8): the numpy form the reference executor integrates.

Shapes: n agents, m joints; q, q̇, u, τ, d [n, m]. Units: rad, rad/s, rad/s², N·m.
"""

from __future__ import annotations

import numpy as np

from .params import ActuationParams, ArmParams, Disturbance
from .plants import disturbance_phases


def feedforward_torque(q: np.ndarray, dq: np.ndarray, arms: ArmParams,
                       feedforward: str) -> np.ndarray:
    """What τ adds to M̂ u [n, m] (N·m): 0 ("none"), Ĝ(q) ("gravity") or Ĉ(q, q̇) q̇ + Ĝ(q)
    ("model"), with the controller's nominal θ̂ (``controller.feedforward``)."""
    plant, nominal = arms.plant, arms.theta_hat
    ff = np.zeros_like(q)
    if feedforward in ("gravity", "model"):
        ff = ff + plant.gravity(q, nominal, arms.g)
    if feedforward == "model":
        ff = ff + plant.coriolis(q, dq, nominal)
    return ff


def applied_torque(q: np.ndarray, dq: np.ndarray, u: np.ndarray, arms: ArmParams,
                   feedforward: str) -> np.ndarray:
    """τ [n, m] (N·m) commanded: M̂(q) u [D4] plus `feedforward_torque`."""
    tau = arms.plant.inertia_times(q, arms.theta_hat, u)
    if feedforward == "none":
        return tau
    return tau + feedforward_torque(q, dq, arms, feedforward)


def actuate(q: np.ndarray, dq: np.ndarray, u: np.ndarray, arms: ArmParams, feedforward: str,
            act: ActuationParams) -> tuple[np.ndarray, np.ndarray]:
    """(the input the observer is told [n, m] (rad/s²), the applied τ [n, m] (N·m)) [D14]:
    without saturation (u, `applied_torque`); with it τ clipped to ±tau_max per joint and,
    under ``observer.input = "applied"``, M̂⁻¹(τ − feedforward) in place of u."""
    tau = applied_torque(q, dq, u, arms, feedforward)
    if not act.saturated:
        return u, tau
    tau = np.clip(tau, -act.tau_max, act.tau_max)
    if act.observer_input == "commanded":
        return u, tau
    ff = feedforward_torque(q, dq, arms, feedforward)
    return arms.plant.solve(q, arms.theta_hat, tau - ff), tau


def disturbance(t: float, d: Disturbance, n: int, m: int) -> np.ndarray:
    """d_i(t) [n, m] (N·m): joint k gets A sin(ωt + ψ_i + kπ/2) (for m = 2: A[sin, cos] of
    ωt + ψ_i), a step A for t ≥ t_s on every joint, or 0 [D5, §8]."""
    if d.model == "sine":
        arg = d.omega * t + d.psi
        waves = (np.sin(arg), np.cos(arg))
        out = np.empty((n, m))
        for k, code in enumerate(disturbance_phases(m)):
            out[:, k] = waves[code % 2] if code < 2 else -waves[code % 2]
        return d.amplitude * out
    if d.model == "step" and t >= d.step_time:
        return np.full((n, m), d.amplitude)
    return np.zeros((n, m))


def acceleration(t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray,
                 arms: ArmParams) -> np.ndarray:
    """q̈ = M⁻¹(τ + d − C q̇ − G) [n, m] (rad/s²) of the true plant θ."""
    plant, theta = arms.plant, arms.theta
    n, m = q.shape
    rhs = tau + disturbance(t, arms.disturbance, n, m) - plant.coriolis(q, dq, theta)
    return plant.solve(q, theta, rhs - plant.gravity(q, theta, arms.g))
