"""Module I laws' Taichi forms (the engine's), beside their numpy forms in `laws`.

``edge_force`` takes an edge's vector d = φ_i − φ_j, its ϖ and Λ = ϖ/ϱ_ij, the two
reciprocals 1/(Λ + h̲) and 1/(h̄ − Λ), 1/ϱ_ij and the edge's constants
``par`` = (Δ², h̲, h̄, k, h̄/h̲). It returns the force w (φ_i − φ_j) and 1 where the
edge is inside the funnel the law keeps (0 outside, or for a non-finite Λ); the engine
sets its guard from that.
"""

import taichi as ti


@ti.data_oriented
class PrescribedPerformanceForm:
    """w = k p ξ, ξ = ½ ln[(h̄/h̲)(Λ + h̲)/(h̄ − Λ)], p = (1/(Λ + h̲) + 1/(h̄ − Λ))/ϱ;
    inside when −h̲ < Λ < h̄."""

    @ti.func
    def edge_force(self, d, varpi, lam, a_lo, b_hi, inv_rho_g, par):
        xi = 0.5 * ti.log(par[4] * (lam + par[1]) * b_hi)
        p = (a_lo + b_hi) * inv_rho_g
        inside = 1
        if ti.math.isnan(lam) or not (lam > -par[1] and lam < par[2]):
            inside = 0
        return (par[3] * p * xi) * d, inside


@ti.data_oriented
class GradientForm:
    """w = k ϖ; no funnel, so always inside."""

    @ti.func
    def edge_force(self, d, varpi, lam, a_lo, b_hi, inv_rho_g, par):
        return (par[3] * varpi) * d, 1
