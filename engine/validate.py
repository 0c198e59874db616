"""Engine against reference: per-quantity differences on the common sample grid.

For each recorded quantity y: the max absolute difference over every sample, agent and
component, and the scipy-style scaled error ‖(y_ti − y_ref)/(atol + rtol |y_ref|)‖/√N
(root mean square over all N values; < 1 means agreement to the stated tolerance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .frames import Frame

#: Quantities compared, and whether they are held to the absolute tolerance.
QUANTITIES: tuple[tuple[str, bool], ...] = (
    ("phi", True), ("q", True), ("xhat", True), ("dq", False), ("sigma", False),
    ("s", False), ("u", False), ("tau", False), ("x3", False), ("edge_dist", True),
)


@dataclass(frozen=True)
class Difference:
    """Difference of one quantity between two runs."""

    name: str
    max_abs: float
    scaled: float  #: RMS of |Δ| / (atol + rtol |y_ref|)
    held: bool  #: whether ``max_abs`` must be ≤ the absolute tolerance
    samples: int

    def passes(self, abs_tol: float) -> bool:
        """Held quantities: max_abs ≤ abs_tol; every quantity: scaled ≤ 1."""
        ok = bool(np.isfinite(self.scaled) and self.scaled <= 1.0)
        return ok and (not self.held or self.max_abs <= abs_tol)


def compare(ref: list[Frame], other: list[Frame], rtol: float = 1e-6,
            atol: float = 1e-6) -> list[Difference]:
    """Differences per quantity over the samples both runs share (matched by step)."""
    by_step = {f.step: f for f in other}
    pairs = [(a, by_step[a.step]) for a in ref if a.step in by_step]
    out = []
    for name, held in QUANTITIES:
        if not pairs:
            out.append(Difference(name, np.nan, np.nan, held, 0))
            continue
        y_ref = np.stack([np.asarray(getattr(a, name)) for a, _ in pairs])
        y = np.stack([np.asarray(getattr(b, name)) for _, b in pairs])
        diff = np.abs(y - y_ref)
        scaled = float(np.sqrt(np.mean((diff / (atol + rtol * np.abs(y_ref))) ** 2)))
        out.append(Difference(name, float(diff.max()), scaled, held, len(pairs)))
    return out
