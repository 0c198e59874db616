"""The observer's measured position [D13] (docs/model.md §9): numpy form.

At every sensor instant t_k = k T_s the sensor reads y_i = Q(q_i(t_k) + n_{i,k}) and holds it
until t_{k+1}: n Gaussian per joint with standard deviation ``sensing.noise`` (stream
"noise", ids (agent, joint), instant k of the counter-based generator `rng`), Q rounding to
the nearest multiple of ``sensing.quantum`` (halves upward: ``q⌊y/q + ½⌋``). The engine's
form is `sensing_ti`.

Shapes: q, y [n, m] (rad).
"""

from __future__ import annotations

import numpy as np

from . import rng
from .params import SensingParams


def measure(q: np.ndarray, index: int, sensing: SensingParams) -> np.ndarray:
    """y [n, m] (the plants' unit of q) read at sensor instant ``index`` from q [n, m]."""
    n, m = q.shape
    y = np.array(q, dtype=np.float64)
    if sensing.noise > 0:
        z = rng.normal(sensing.key, rng.STREAMS["noise"], np.arange(n)[:, None],
                       np.arange(m)[None, :], index)
        y = y + sensing.noise * z
    if sensing.quantum > 0:
        y = sensing.quantum * np.floor(y / sensing.quantum + 0.5)
    return y
