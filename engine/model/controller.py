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


def tracking_law(t: float, phi: np.ndarray, sigma: np.ndarray, xhat: np.ndarray,
                 ctl: ControllerParams) -> Tracking:
    """s, ϱ and u from the reference z = φ, ż = ς and the estimate x̂ [n, 3, 2].

    e1 = x̂_1 − z, e2 = x̂_2 − ż [D7]; Λ = s/ϱ; u = −(k/ϱ) r ξ − x̂_3 with
    ξ = ½ ln((1 + Λ)/(1 − Λ)) and r = 1/((1 + Λ)(1 − Λ)). NaN outside the funnel.
    """
    s = (xhat[:, 1] - sigma) + ctl.lam * (xhat[:, 0] - phi)
    rho = performance(t, ctl.performance, ctl.rho0)
    Lam = s / rho
    xi = 0.5 * np.log((1.0 + Lam) / (1.0 - Lam))
    r = 1.0 / ((1.0 + Lam) * (1.0 - Lam))
    return Tracking(s, rho, -(ctl.k / rho) * r * xi - xhat[:, 2])
