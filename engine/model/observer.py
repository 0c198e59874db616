"""The finite-time extended state observer, per joint (docs/model.md §3.2, paper eq. 27)."""

from __future__ import annotations

import numpy as np

from .params import ObserverGains
from .performance import sig_pow


def observer_derivative(q: np.ndarray, xhat: np.ndarray, u: np.ndarray,
                        gains: ObserverGains) -> np.ndarray:
    """dx̂/dt [n, 3, m] from the measured q [n, m], the estimate x̂ [n, 3, m] and u [n, m].

    With ε = q − x̂_1: x̂̇_1 = x̂_2 + α1 sig^a(ε), x̂̇_2 = x̂_3 + α2 sig^a(ε) + u,
    x̂̇_3 = α3 sig^a(ε); a = (β + 1)/2 (a = 1: the linear ESO).
    """
    se = sig_pow(q - xhat[:, 0], gains.a)
    a1, a2, a3 = gains.alpha
    out = np.empty_like(xhat)
    out[:, 0] = xhat[:, 1] + a1 * se
    out[:, 1] = xhat[:, 2] + a2 * se + u
    out[:, 2] = a3 * se
    return out
