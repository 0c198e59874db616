"""The rigidity certificate of a formation (docs/model.md §1).

A framework with ``l = 2n − 3`` edges whose rigidity matrix ``R(φ*)`` has full row rank
``2n − 3`` is minimally and infinitesimally rigid (its rows are independent, so every
subset of ``k`` vertices spans at most ``2k − 3`` edges: the Laman count follows). The
certificate reports the smallest eigenvalue of ``R Rᵀ`` as the measure of how well
conditioned the formation is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .pebble import LamanResult, pebble_game
from .rigidity import smallest_eigenvalue_rrt


@dataclass(frozen=True)
class Certificate:
    """Result of certifying a framework (docs/model.md §1). Times in seconds."""

    n: int
    l: int
    edge_count_ok: bool  #: l == 2n − 3
    max_degree: int
    laman: LamanResult | None  #: pebble game (None: not run, n above the limit)
    laman_s: float
    construction_aspect: float | None  #: Henneberg certificate: min triangle aspect (> 0)
    min_eig_rrt: float | None  #: smallest eigenvalue of R Rᵀ at φ* (None: not computed)
    norm_rrt: float | None  #: ‖R Rᵀ‖_1, the scale of that eigenvalue
    eig_s: float
    infinitesimally_rigid: bool | None

    def summary(self) -> str:
        """One line for the CLI."""
        eig = "not computed" if self.min_eig_rrt is None else f"{self.min_eig_rrt:.4g}"
        laman = ("not run" if self.laman is None
                 else ("holds" if self.laman.minimally_rigid else "FAILS"))
        parts = [f"n = {self.n}, l = {self.l} (2n-3 = {2 * self.n - 3})",
                 f"max degree {self.max_degree}", f"Laman (pebble game) {laman}"]
        if self.construction_aspect is not None:
            parts.append(f"Henneberg min aspect {self.construction_aspect:.3g}")
        parts.append(f"min eig(R R^T) = {eig}")
        parts.append(f"infinitesimally rigid = {self.infinitesimally_rigid}")
        return ", ".join(parts)


#: For explicit graphs, R Rᵀ counts as positive definite when λ_min > RANK_TOL · ‖R Rᵀ‖_1
#: (relative: a 3000-vertex strip is rigid with λ_min ≈ 2e-11).
RANK_TOL = 1e-13


def certify(pos: np.ndarray | None, edges: np.ndarray, n: int, full: bool = True,
            construction_aspect: float | None = None) -> Certificate:
    """Certify (edges, pos): edge count, degree, Laman count and infinitesimal rigidity.

    ``full`` runs the pebble game and the eigenvalue. With ``construction_aspect``, the
    min triangle aspect of a Henneberg construction (a family graph), infinitesimal
    rigidity is certified in O(n) by its non-collinear vertex additions, and the
    eigenvalue, if computed, measures conditioning only: it falls like n⁻⁴ for a strip
    and reaches the float64 floor near n = 10⁵.
    """
    import time

    l = edges.shape[0]
    degree = int(np.bincount(edges.ravel(), minlength=n).max()) if l else 0
    laman, laman_s = None, 0.0
    eig = norm = None
    eig_s = 0.0
    if full:
        t0 = time.perf_counter()
        laman = pebble_game(n, edges)
        laman_s = time.perf_counter() - t0
        if pos is not None:
            t0 = time.perf_counter()
            eig, norm = smallest_eigenvalue_rrt(pos, edges)
            eig_s = time.perf_counter() - t0
    aspect = construction_aspect
    if aspect is not None:
        rigid: bool | None = bool(aspect > 0)
    elif eig is not None:
        rigid = bool(eig > RANK_TOL * norm)
    else:
        rigid = None
    return Certificate(n, l, l == 2 * n - 3, degree, laman, laman_s, aspect, eig, norm, eig_s,
                       rigid)
