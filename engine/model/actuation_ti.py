"""The actuators' Taichi forms (the engine's), beside the numpy form `arm.actuate` [D14].

``apply`` takes the commanded torque (an m-vector) and returns the applied one;
``corrects_input`` says whether the observer is then told M̂⁻¹(τ − feedforward) instead of
the commanded u (``observer.input = "applied"``), which the engine computes with the plant's
own solve.
"""

import taichi as ti


@ti.data_oriented
class IdealActuatorForm:
    """The paper's actuators: τ as commanded."""

    corrects_input = False

    @ti.func
    def apply(self, tau, tau_max):
        return tau


@ti.data_oriented
class SaturatedActuatorForm:
    """τ clipped to ±tau_max per joint; the observer told the applied input."""

    corrects_input = True

    @ti.func
    def apply(self, tau, tau_max):
        return ti.math.clamp(tau, -tau_max, tau_max)


@ti.data_oriented
class SaturatedCommandedActuatorForm(SaturatedActuatorForm):
    """τ clipped; the observer told the commanded u (the paper's form, for comparison)."""

    corrects_input = False
