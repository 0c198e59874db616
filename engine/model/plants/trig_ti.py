"""Taichi helpers the plants' Taichi forms share: sin and cos near a known angle.

Within a step of Module II the joints move by |q̇| h ≪ 1 rad, so a plant's later RK4
stages take sin and cos of q from those of the step's start by the addition formulas and
short Taylor series, without library calls (docs/engine.md).
"""

import taichi as ti

#: |δ| up to which `sin_cos_small` is used (its truncation error is below 10⁻²⁰ there);
#: beyond it, the library's sin and cos.
NEAR_ANGLE = 0.125


@ti.func
def sin_cos_small(d):
    """(sin δ, cos δ) by their Taylor series (Horner, to δ¹¹ and δ¹²), for |δ| ≤ `NEAR_ANGLE`."""
    x2 = d * d
    sd = d * (1.0 - x2 / 6.0 * (1.0 - x2 / 20.0 * (1.0 - x2 / 42.0 * (
        1.0 - x2 / 72.0 * (1.0 - x2 / 110.0)))))
    cd = 1.0 - x2 / 2.0 * (1.0 - x2 / 12.0 * (1.0 - x2 / 30.0 * (1.0 - x2 / 56.0 * (
        1.0 - x2 / 90.0 * (1.0 - x2 / 132.0)))))
    return sd, cd
