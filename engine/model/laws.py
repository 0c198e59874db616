"""Module I laws as objects, registered by name (``generator.law``, docs/model.md §2).

A law is what the generator applies on each edge: the force ``w_e (φ_i − φ_j)`` whose
weight w_e it computes from the edge's signals, the slope dw/dϖ that bounds an explicit
step (`engine.model.stiffness`), how that rate scales with ϱ_ij(t), whether it keeps (and
so guards) the generator funnel, and what the claims table says about it. Its Taichi form
(the engine's) is named by ``taichi_form`` and loaded only by the engine. A new law is one
subclass here, its Taichi form in `laws_ti`, and one line in `LAWS`.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..errors import ScenarioError
from .params import EdgeArrays, Performance
from .performance import performance


class Law:
    """A Module I law: ς_i = v_i − Σ_j w_ij (φ_i − φ_j)."""

    name: ClassVar[str]
    taichi_form: ClassVar[str]
    #: whether the law keeps the generator funnel, so that a run guards it (and a crossing
    #: stops the run)
    funnel: ClassVar[bool]
    #: what the claims table adds to claim 5.1 for this law
    claim_note: ClassVar[str] = ""

    def edge_weight(self, varpi: np.ndarray, xi: np.ndarray, p: np.ndarray,
                    e: EdgeArrays) -> np.ndarray:
        """w_e [l] from ϖ, ξ and p of every edge (`generator.EdgeSignals`)."""
        raise NotImplementedError

    def slope(self, e: EdgeArrays, perf: Performance) -> np.ndarray:
        """c_e = dw_e ϖ_e / dϖ_e [l] at Λ = 0 and ϱ_ij = ϱ_∞: the edge's linear rate."""
        raise NotImplementedError

    def rate_factor(self, t: float | np.ndarray, perf: Performance) -> float | np.ndarray:
        """How the linear rate at time(s) t compares with its value at ϱ_∞ (≤ 1)."""
        return np.ones_like(np.asarray(t, dtype=float))


class PrescribedPerformance(Law):
    """The paper's law: w = k p ξ through the log transform (docs/model.md §2)."""

    name: ClassVar[str] = "ppc"
    taichi_form: ClassVar[str] = "engine.model.laws_ti:PrescribedPerformanceForm"
    funnel: ClassVar[bool] = True

    def edge_weight(self, varpi, xi, p, e):
        return e.k * p * xi

    def slope(self, e, perf):
        # d(k p ξ)/dϖ at Λ = 0: k (1/h̲ + 1/h̄)² / (2 ϱ²)
        return e.k * (1.0 / e.h_lo + 1.0 / e.h_hi) ** 2 / (2.0 * perf.rho_inf**2)

    def rate_factor(self, t, perf):
        # the slope scales as 1/ϱ_ij(t)²
        return (perf.rho_inf / performance(np.asarray(t, dtype=float), perf, 1.0)) ** 2


class Gradient(Law):
    """The comparison law without the log transform: w = k ϖ (no funnel)."""

    name: ClassVar[str] = "gradient"
    taichi_form: ClassVar[str] = "engine.model.laws_ti:GradientForm"
    funnel: ClassVar[bool] = False
    claim_note: ClassVar[str] = " — gradient law: no funnel enforced"

    def edge_weight(self, varpi, xi, p, e):
        return e.k * varpi

    def slope(self, e, perf):
        # d(k ϖ)/dϖ = k
        return np.asarray(e.k, dtype=float) * np.ones_like(e.delta)


#: ``generator.law`` → its law.
LAWS: dict[str, Law] = {law.name: law for law in (PrescribedPerformance(), Gradient())}


def law_of(name: str) -> Law:
    """The law registered as ``name``; `ScenarioError` for an unknown name."""
    if name not in LAWS:
        raise ScenarioError("generator.law", name, f"expected one of {', '.join(LAWS)}")
    return LAWS[name]
