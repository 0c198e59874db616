"""A `Problem` as the plain arrays a peer takes (no engine code runs inside a peer).

State layout of every peer: y [n, 12] = (φ, q, q̇, x̂_1, x̂_2, x̂_3), each a 2-vector.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.errors import ScenarioError
from engine.problem import Problem


@dataclass(frozen=True)
class Flat:
    """The arrays and scalars of one problem (shapes: n agents, l edges; SI units)."""

    n: int
    ends: np.ndarray  #: [l, 2] int64
    delta2: np.ndarray  #: [l] Δ² (m²)
    h_lo: np.ndarray  #: [l]
    h_hi: np.ndarray  #: [l]
    k_e: np.ndarray  #: [l] generator gains
    offs: np.ndarray  #: [n + 1] CSR offsets of the incidence
    inc_e: np.ndarray  #: [2 l] incident edge ids
    inc_s: np.ndarray  #: [2 l] +1 first endpoint, −1 second
    theta: np.ndarray  #: [n, 5]
    theta_hat: np.ndarray  #: [n, 5]
    rho0: np.ndarray  #: [n, 2] ϱ_i0
    vw: np.ndarray  #: [n] velocity weights
    psi: np.ndarray  #: [n] disturbance phases
    #: (g_rho_inf, g_decay, t_rho_inf, t_decay, k, lam, a1, a2, a3, a, grav, v_amp, v_freq,
    #:  d_amp, d_omega)
    scalars: np.ndarray


def flatten(prob: Problem) -> Flat:
    """The peer's view of ``prob``; refuses what the peers do not implement."""
    gen, ctl, d = prob.generator, prob.controller, prob.arms.disturbance
    if gen.performance.form != "exponential" or ctl.performance.form != "exponential":
        raise ScenarioError("generator.form", gen.performance.form, "peers: exponential only")
    if gen.law.name != "ppc":
        raise ScenarioError("generator.law", gen.law.name, "peers: the log-transform law only")
    if prob.arms.plant.name != "two_link":
        raise ScenarioError("arms.model", prob.arms.plant.name, "peers: two_link arms only")
    if d.model not in ("sine", "none"):
        raise ScenarioError("disturbance.model", d.model, "peers: sine or none")
    e = prob.edges
    amp = d.amplitude if d.model == "sine" else 0.0
    scalars = np.array([
        gen.performance.rho_inf, gen.performance.decay, ctl.performance.rho_inf,
        ctl.performance.decay, ctl.k, ctl.lam, *prob.observer.alpha, prob.observer.a,
        prob.arms.g, gen.v_amplitude, gen.v_frequency, amp, d.omega])
    return Flat(prob.n, e.ends.astype(np.int64), e.delta**2, e.h_lo, e.h_hi,
                np.asarray(e.k, dtype=float) * np.ones(e.count), e.csr_offsets.astype(np.int64),
                e.csr_edges.astype(np.int64), e.csr_signs.astype(float), prob.arms.theta,
                prob.arms.theta_hat, prob.controller.rho0, gen.v_weight.astype(float),
                np.asarray(d.psi, dtype=float), scalars)


def initial_state(prob: Problem) -> np.ndarray:
    """y(0) [n, 12]."""
    x = prob.initial
    return np.concatenate([x.phi, x.q, x.dq, x.xhat[:, 0], x.xhat[:, 1], x.xhat[:, 2]], axis=1)


def to_reference(y: np.ndarray) -> np.ndarray:
    """A peer state [n, 12] as the reference's packed y (`engine.state.State.flat`)."""
    from engine.state import State

    return State(y[:, 0:2], y[:, 2:4], y[:, 4:6], y[:, 6:12].reshape(-1, 3, 2)).flat()


def from_reference(y_ref: np.ndarray, n: int) -> np.ndarray:
    """The reference's packed y as a peer state [n, 12]."""
    from engine.state import Dims, State

    x = State.from_flat(y_ref, Dims(n, 2, 2))  # the peers are planar two-link arms
    return np.concatenate([x.phi, x.q, x.dq, x.xhat.reshape(n, 6)], axis=1)


def check_peer(rhs, prob: Problem, seed: int = 0, tol: float = 1e-9) -> float:
    """Largest relative difference between ``rhs(t, y)`` [n, 12] and the reference's
    right-hand side at a perturbed state inside both funnels; raises if above ``tol``."""
    from engine import model

    rng = np.random.default_rng(seed)
    y = initial_state(prob)
    y[:, 2:] += rng.normal(0.0, 1e-4, size=y[:, 2:].shape)
    worst = 0.0
    for t in (0.0, 0.01, 0.02):  # early: y(0) is inside both funnels (|Λ| ≤ 0.8, [D9])
        want = from_reference(model.rhs(t, to_reference(y), prob), prob.n)
        if not np.isfinite(want).all():
            raise AssertionError(f"check state outside a funnel at t = {t}")
        got = np.asarray(rhs(t, y))
        err = np.abs(got - want) / (1.0 + np.abs(want))
        worst = max(worst, float(np.max(err)) if np.isfinite(err).all() else np.inf)
    if not worst <= tol:
        raise AssertionError(f"peer right-hand side differs from the reference by {worst:.3g}")
    return worst
