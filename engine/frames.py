"""A `Frame` is one recorded sample of a run; both executors yield them on the sample grid.

Every array is plain numpy in float64 (an f32 engine's frames are widened on copy). This
module is the interface between the executors and everything downstream (metrics,
writer, comparisons): none of those knows which executor produced a frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .problem import Problem
from .state import HELD_NAMES, STATE_NAMES

__all__ = ["HELD_NAMES", "STATE_NAMES", "Frame"]


@dataclass(frozen=True)
class Frame:
    """State and derived signals at one sample. n agents, l edges."""

    step: int  #: step index (t = step · dt)
    time: float  #: simulated time (s)
    phi: np.ndarray  #: [n, d] virtual positions φ (m)
    sigma: np.ndarray  #: [n, d] virtual velocities ς (m/s)
    q: np.ndarray  #: [n, m] joint angles (rad)
    dq: np.ndarray  #: [n, m] joint rates (rad/s)
    xhat: np.ndarray  #: [n, 3, m] observer state x̂_1, x̂_2, x̂_3
    x3: np.ndarray  #: [n, m] true total disturbance x_3 = q̈ − u (rad/s²)
    s: np.ndarray  #: [n, m] tracking surface s
    rho: np.ndarray  #: [n, m] tracking funnel ϱ_i(t)
    u: np.ndarray  #: [n, m] virtual control u (rad/s²)
    tau: np.ndarray  #: [n, m] joint torque τ (N·m)
    edge_dist: np.ndarray  #: [l] ‖φ_i − φ_j‖ (m)
    edge_varpi: np.ndarray  #: [l] squared distance error ϖ_ij (m²)
    rho_gen: float  #: generator funnel ϱ_ij(t) (all edges)
    #: [l, 2] ϖ of each edge's two own views (its first endpoint's, its second's) under
    #: sampled links [D12] (m²); None for exact links (both are ``edge_varpi``)
    edge_views: np.ndarray | None = None
    #: [n, 2] the messages to each agent lost and cut by range so far [D12]; None for exact
    #: links
    messages: np.ndarray | None = None

    def edge_bounds(self, prob: Problem) -> tuple[np.ndarray, np.ndarray]:
        """Funnel bounds of ϖ at this instant: (−h̲ ϱ_ij, h̄ ϱ_ij), each [l] (m²)."""
        return -prob.edges.h_lo * self.rho_gen, prob.edges.h_hi * self.rho_gen

    def observer_error(self) -> np.ndarray:
        """[n, 3, m] x̂_k − x_k with x = (q, q̇, x_3)."""
        truth = np.stack([self.q, self.dq, self.x3], axis=1)
        return self.xhat - truth

