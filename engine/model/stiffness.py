"""The closed loop's fastest linear rates, known before a run (docs/model.md §7).

They bound the step of a fixed-step explicit integrator: RK4 is stable on the negative
real axis for |λ dt| ≤ 2.785.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import ControllerParams, EdgeArrays, GeneratorParams, ObserverGains

#: RK4's stability interval on the negative real axis: |λ dt| ≤ 2.785.
RK4_REAL_STABILITY = 2.785


@dataclass(frozen=True)
class Stiffness:
    """Estimated fastest linear rates (1/s) of the closed loop."""

    tracking: float  #: k / ϱ_∞² of the tracking funnel
    generator: float  #: Gershgorin bound of the edge-error dynamics at ϱ_ij = ϱ_∞
    observer: float  #: largest |root| of s³ + α1 s² + α2 s + α3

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
    # Linearised edge dynamics at Λ = 0: d(k p ξ)/dϖ = k (1/h̲ + 1/h̄)² / (2 ϱ²), and the
    # Gershgorin row sum of ϖ̇ = −J ϖ is bounded by 2 Δ_e (S_i + S_j), S_v = Σ_{f∋v} Δ_f c_f.
    if gen.gradient:  # d(k ϖ)/dϖ = k
        c = np.asarray(e.k, dtype=float) * np.ones_like(e.delta)
    else:
        c = e.k * (1.0 / e.h_lo + 1.0 / e.h_hi) ** 2 / (2.0 * gen.performance.rho_inf**2)
    i, j = e.ends[:, 0], e.ends[:, 1]
    s_v = np.zeros(n)
    np.add.at(s_v, i, e.delta * c)
    np.add.at(s_v, j, e.delta * c)
    generator = float(np.max(2.0 * e.delta * (s_v[i] + s_v[j])))
    observer = float(np.max(np.abs(np.roots([1.0, *obs.alpha]))))
    return Stiffness(tracking, generator, observer)
