"""Performance functions and the signed power (docs/model.md §2, §3.2, §3.3)."""

from __future__ import annotations

import numpy as np

from .params import Performance


def performance(t: float | np.ndarray, perf: Performance,
                rho0: np.ndarray | float) -> np.ndarray | float:
    """ϱ(t) = (ϱ_0 − ϱ_∞) E(t) + ϱ_∞, E(t) = e^{−l t} or (1 − t/T_f)^κ before T_f.

    ``rho0`` is ϱ_0: a scalar (1 for the generator) or an array (ϱ_i0 [n, m] for tracking);
    t a time or an array of times (s). The result broadcasts their shapes.
    """
    if perf.form == "exponential":
        factor = np.exp(-perf.decay * t)
    elif np.ndim(t) == 0:
        factor = (1.0 - t / perf.t_f) ** perf.kappa if t < perf.t_f else 0.0
    else:
        factor = np.where(t < perf.t_f, np.clip(1.0 - t / perf.t_f, 0.0, None) ** perf.kappa,
                          0.0)
    return (rho0 - perf.rho_inf) * factor + perf.rho_inf


def sig_pow(x: np.ndarray, a: float) -> np.ndarray:
    """sig^a(x) = |x|^a sign(x), element-wise (the FTESO's correction, docs/model.md §3.2)."""
    return np.abs(x) ** a * np.sign(x)
