"""The prescribed-performance tracking controller, per joint (docs/model.md §3.3, eq. 29–30)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import ControllerParams
from .performance import performance


@dataclass(frozen=True)
class Tracking:
    """The tracking law at one instant, each [n, m]."""

    s: np.ndarray  #: surface s = e2 + λ e1 (rad/s)
    rho: np.ndarray  #: funnel ϱ_i(t) per joint (rad/s)
    u: np.ndarray  #: virtual control u (rad/s²)


def surface(z: np.ndarray, dz: np.ndarray, x1: np.ndarray, x2: np.ndarray, lam: float
            ) -> np.ndarray:
    """The sliding surface s = e2 + λ e1 = (x_2 − ż) + λ (x_1 − z) [n, m] (rad/s) of the
    reference z = φ, ż = ς and a state x_1, x_2 [n, m]: the estimate x̂_1, x̂_2 in the
    paper's errors [D7], or the true q, q̇ in the true surface (docs/model.md §5.1)."""
    return (x2 - dz) + lam * (x1 - z)


def tracking_margin(s: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """Relative tracking-funnel margin 1 − |s|/ϱ per joint, of any shape: 1 at the funnel's
    centre, 0 on its boundary, < 0 outside (docs/model.md §5.1)."""
    return 1.0 - np.abs(s) / rho


def tracking_law(t: float, phi: np.ndarray, sigma: np.ndarray, xhat: np.ndarray,
                 ctl: ControllerParams) -> Tracking:
    """s, ϱ and u from the reference z = φ, ż = ς and the estimate x̂ [n, 3, 2].

    e1 = x̂_1 − z, e2 = x̂_2 − ż [D7]; Λ = s/ϱ; u = −(k/ϱ) r ξ − x̂_3 with
    ξ = ½ ln((1 + Λ)/(1 − Λ)) and r = 1/((1 + Λ)(1 − Λ)). NaN outside the funnel.
    """
    s = surface(phi, sigma, xhat[:, 0], xhat[:, 1], ctl.lam)
    rho = performance(t, ctl.performance, ctl.rho0)
    Lam = s / rho
    xi = 0.5 * np.log((1.0 + Lam) / (1.0 - Lam))
    r = 1.0 / ((1.0 + Lam) * (1.0 - Lam))
    return Tracking(s, rho, -(ctl.k / rho) * r * xi - xhat[:, 2])
