"""Module I, the prescribed-performance signal generator (docs/model.md §2), in numpy.

Vectorised over the l edges; the per-agent sum over neighbours is the signed incidence
matrix. Outside the funnel the log transform is NaN (callers that may evaluate there wrap
the call in ``np.errstate``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import EdgeArrays, GeneratorParams
from .performance import performance


@dataclass(frozen=True)
class EdgeSignals:
    """Per-edge quantities of the generator at one instant, each [l] unless noted."""

    diff: np.ndarray  #: [l, 2] φ_i − φ_j (m)
    dist: np.ndarray  #: ‖φ_i − φ_j‖ (m)
    varpi: np.ndarray  #: ϖ_ij = ‖φ_i − φ_j‖² − Δ_ij² (m²)
    rho: float  #: ϱ_ij(t), the same for every edge (ϱ_ij(0) = 1)
    Lam: np.ndarray  #: Λ_ij = ϖ_ij / ϱ_ij (m²)
    xi: np.ndarray  #: ξ_ij, the log-transformed error
    p: np.ndarray  #: p_ij, the transform's gain (1/m²)


def edge_signals(phi: np.ndarray, t: float, e: EdgeArrays, gen: GeneratorParams) -> EdgeSignals:
    """ϖ, Λ, ξ and p of every edge at positions ``phi`` [n, d] (m) and time t (s)."""
    return signals_of(phi[e.ends[:, 0]] - phi[e.ends[:, 1]], t, e, gen)


def signals_of(diff: np.ndarray, t: float, e: EdgeArrays, gen: GeneratorParams) -> EdgeSignals:
    """ϖ, Λ, ξ and p of every edge from its difference vector ``diff`` [l, d] (m): the true
    φ_i − φ_j, or an agent's own view φ_i − φ̃_ij [D12]."""
    dist2 = (diff * diff).sum(axis=1)
    varpi = dist2 - e.delta**2
    rho = float(performance(t, gen.performance, 1.0))
    Lam = varpi / rho
    lo, hi = e.h_lo, e.h_hi
    xi = 0.5 * np.log(hi * (Lam + lo) / (lo * (hi - Lam)))
    p = (1.0 / rho) * (1.0 / (Lam + lo) + 1.0 / (hi - Lam))
    return EdgeSignals(diff, np.sqrt(dist2), varpi, rho, Lam, xi, p)


def reference_velocity(t: float, g: GeneratorParams, d: int) -> np.ndarray:
    """v_i(t) = w_i v0(t), v0 = A_v [sin ω_v t, cos ω_v t, 0, …] in R^d; w from the velocity
    mode [D2].

    Returns [n, d] (m/s).
    """
    v0 = np.zeros(d)  # [sin, cos, 0, …] in R^d (docs/model.md §8.1)
    v0[:2] = g.v_amplitude * np.array([np.sin(g.v_frequency * t), np.cos(g.v_frequency * t)])
    return g.v_weight[:, None] * v0[None, :]


def generator_velocity(phi: np.ndarray, t: float, e: EdgeArrays, gen: GeneratorParams,
                       views: np.ndarray | None = None) -> np.ndarray:
    """ς = −R(φ)ᵀ P K ξ + v [n, d] (m/s) (`generator_terms` without the signals it was
    computed from)."""
    return generator_terms(phi, t, e, gen, views)[0]


def generator_terms(phi: np.ndarray, t: float, e: EdgeArrays, gen: GeneratorParams,
                    views: np.ndarray | None = None
                    ) -> tuple[np.ndarray, EdgeSignals | None,
                               tuple[EdgeSignals, EdgeSignals] | None]:
    """ς [n, d] (m/s) and the signals it was computed from: the true edges' (exact links),
    or each edge's two own views (under ``views``); the other one is None.

    The weight is the law's (``generator.law``, `engine.model.laws`): k p ξ for the
    paper's; k ϖ for the comparison law, ς = v − Rᵀ K ϖ. With ``views`` = φ̃ [2l, d], what
    each agent holds of its neighbours [D12], agent i's edge term uses its own view
    φ_i − φ̃_ij instead (`own_views`); the true edges' signals, which no agent acts on there,
    are `edge_signals` where something reads them.
    """
    v = reference_velocity(t, gen, phi.shape[1])
    if views is None:
        sig_e = edge_signals(phi, t, e, gen)
        weight = gen.law.edge_weight(sig_e.varpi, sig_e.xi, sig_e.p, e)
        force = weight[:, None] * sig_e.diff  # [l, d]
        # Σ_{j∈N_i} over the signed incidence matrix B [n, l]: ς = v − B (k p ξ (φ_i − φ_j)).
        return v - e.incidence @ force, sig_e, None
    sigma = v.copy()
    own = own_views(phi, t, e, gen, views)
    for end, view in enumerate(own):
        force = gen.law.edge_weight(view.varpi, view.xi, view.p, e)[:, None] * view.diff
        np.subtract.at(sigma, e.ends[:, end], force)
    return sigma, None, own


def own_views(phi: np.ndarray, t: float, e: EdgeArrays, gen: GeneratorParams,
              views: np.ndarray) -> tuple[EdgeSignals, EdgeSignals]:
    """Each edge's two own views [D12]: (its first endpoint i's, from φ_i − φ̃_ij; its
    second j's, from φ_j − φ̃_ji), with φ̃ = ``views`` [2l, d] (directed edge 2e: i's view of
    j, 2e + 1: j's of i)."""
    return (signals_of(phi[e.ends[:, 0]] - views[0::2], t, e, gen),
            signals_of(phi[e.ends[:, 1]] - views[1::2], t, e, gen))


def generator_margin(Lam: np.ndarray, e: EdgeArrays) -> np.ndarray:
    """Relative funnel margin per edge, min((Λ + h̲)/h̲, (h̄ − Λ)/h̄) [l]: 1 at the funnel's
    centre, 0 on its boundary, < 0 outside, NaN for a non-finite Λ (docs/model.md §5.1)."""
    return np.minimum((Lam + e.h_lo) / e.h_lo, (e.h_hi - Lam) / e.h_hi)
