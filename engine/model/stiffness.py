"""The closed loop's fastest linear rates, known before a run (docs/model.md §7).

They bound the step of a fixed-step explicit integrator: RK4 is stable on the negative
real axis for |λ dt| ≤ 2.785.

The generator's rate is that of its edge dynamics linearised at Λ = 0, ϖ̇ = −J ϖ with
J = 2 R Rᵀ C [l, l] and C = diag(c_e). J's spectrum is real and ≥ 0, and its nonzero part
is that of 2 Rᵀ C R = 2 Σ_e c_e (b_e b_eᵀ) ⊗ (d_e d_eᵀ) ≼ 2 L_w ⊗ I₂, with d_e = φ_i − φ_j
(‖d_e‖ = Δ_e at Λ = 0), b_e = e_i − e_j and L_w the graph Laplacian of the weights
w_e = c_e Δ_e². So λ_max(J) ≤ 2 λ_max(L_w), which is at most the Gershgorin bound of J's
rows and 1.27–2.5× below it on the built-in families (a row sum counts every neighbour at
full weight; the Laplacian's top eigenvector cannot align with all of them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.linalg import eigvalsh_tridiagonal

from .params import ControllerParams, EdgeArrays, GeneratorParams, ObserverGains

#: RK4's stability interval on the negative real axis: |λ dt| ≤ 2.785.
RK4_REAL_STABILITY = 2.785


@dataclass(frozen=True)
class Stiffness:
    """Estimated fastest linear rates (1/s) of the closed loop."""

    tracking: float  #: k / ϱ_∞² of the tracking funnel
    #: bound of the edge-error dynamics at ϱ_ij = ϱ_∞: the smaller of `generator_gershgorin`
    #: and 2 λ_max(L_w) (module docstring)
    generator: float
    observer: float  #: largest |root| of s³ + α1 s² + α2 s + α3
    generator_gershgorin: float  #: the rows' Gershgorin bound, for reports

    @property
    def fastest(self) -> tuple[str, float]:
        """Name and value of the largest rate."""
        rates = {
            "tracking funnel k/rho_inf^2": self.tracking,
            "generator funnel": self.generator,
            "observer gains": self.observer,
        }
        name = max(rates, key=rates.__getitem__)
        return name, rates[name]

    @property
    def rk4_dt_max(self) -> float:
        """Largest RK4 step inside the stability interval of the fastest rate (s)."""
        return RK4_REAL_STABILITY / self.fastest[1]


def estimate_stiffness(n: int, e: EdgeArrays, gen: GeneratorParams, obs: ObserverGains,
                       ctl: ControllerParams) -> Stiffness:
    """The three rates of docs/model.md §7 for n agents with these parameters."""
    tracking = ctl.k / ctl.performance.rho_inf**2
    # Linearised edge dynamics at Λ = 0: the law's slope c_e (d(k p ξ)/dϖ = k (1/h̲ + 1/h̄)²
    # / (2 ϱ²) for the paper's), and the Gershgorin row sum of ϖ̇ = −J ϖ is bounded by
    # 2 Δ_e (S_i + S_j), S_v = Σ_{f∋v} Δ_f c_f.
    c = gen.law.slope(e, gen.performance)
    i, j = e.ends[:, 0], e.ends[:, 1]
    s_v = np.zeros(n)
    np.add.at(s_v, i, e.delta * c)
    np.add.at(s_v, j, e.delta * c)
    gershgorin = float(np.max(2.0 * e.delta * (s_v[i] + s_v[j])))
    laplacian = 2.0 * laplacian_lambda_max(n, e.ends, c * e.delta**2)
    observer = float(np.max(np.abs(np.roots([1.0, *obs.alpha]))))
    return Stiffness(tracking, min(gershgorin, laplacian), observer, gershgorin)


#: Up to this many agents λ_max(L_w) is computed exactly (dense eigenvalues).
DENSE_BELOW = 400
#: Lanczos steps above it. From a random start, the largest Ritz value θ after k steps lies
#: within a fraction ε of λ_max (λ_min = 0) except with probability
#: 1.648 √n exp(−(2k − 1) √ε) (Kuczyński & Woźniakowski 1992): for k = 100 and ε = 1%,
#: below 4·10⁻⁶ at n = 10⁶.
LANCZOS_STEPS = 100
#: θ is raised by this factor (the ε above), so that it bounds λ_max from above.
LANCZOS_MARGIN = 1.01


def laplacian_lambda_max(n: int, ends: np.ndarray, w: np.ndarray) -> float:
    """Largest eigenvalue of the weighted graph Laplacian L_w [n, n] of edges ``ends`` [l, 2]
    (0-based agent ids) with weights ``w`` [l] ≥ 0: exact below `DENSE_BELOW` agents, else
    `LANCZOS_STEPS` Lanczos steps from a seeded Gaussian start, times `LANCZOS_MARGIN`.

    A function of its arguments alone, bit for bit: the start is numpy's PCG64 with seed 0,
    the products are scipy's serial CSR loop, the inner products numpy's pairwise sums and
    the tridiagonal eigenvalue LAPACK's bisection (no threaded BLAS), so a resumed run
    rebuilds the same schedule."""
    i, j = ends[:, 0], ends[:, 1]
    adj = sp.coo_matrix((np.r_[w, w], (np.r_[i, j], np.r_[j, i])), shape=(n, n)).tocsr()
    lap = (sp.diags(np.asarray(adj.sum(axis=1)).ravel()) - adj).tocsr()
    if n < DENSE_BELOW:
        return float(np.linalg.eigvalsh(lap.toarray())[-1])
    v = np.random.default_rng(0).standard_normal(n)
    v /= np.sqrt(np.add.reduce(v * v))
    v_prev = np.zeros(n)
    alpha, beta = [], [0.0]
    for _ in range(min(LANCZOS_STEPS, n)):
        u = lap @ v - beta[-1] * v_prev
        alpha.append(float(np.add.reduce(u * v)))
        u -= alpha[-1] * v
        b = float(np.sqrt(np.add.reduce(u * u)))
        if b <= 1e-12 * abs(alpha[-1]):  # an invariant subspace: its Ritz values are exact
            break
        beta.append(b)
        v_prev, v = v, u / b
    k = len(alpha)
    theta = eigvalsh_tridiagonal(np.array(alpha), np.array(beta[1:k]), select="i",
                                 select_range=(k - 1, k - 1))[0]
    return float(theta) * LANCZOS_MARGIN
