"""The engine's integration schemes as objects, registered by name (docs/model.md §7).

A `Scheme` is everything the schedule, the kernels and the executor need to know about how
one step advances the closed loop: whether it is one RK4 of the whole loop or the cascade,
Module II's tableau in the cascade (RK4 on Module I's stages or on substeps of its own
step, or an IMEX pair of Ascher, Ruuth & Spiteri 1997), at which fractions of the step its
loops and stages are evaluated (for failure times), and the stability bound of its
explicit part. The kernels take the scheme as a compile-time argument; `scheme_of` is the
only place that maps the run settings to a scheme. A new scheme is one `Scheme` (with its
`Tableau`) and one line in `SCHEMES`, plus its kernel where the Taichi cascade has none.

Pure Python: the schedule uses it without Taichi.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..model.stiffness import RK4_REAL_STABILITY


@dataclass(frozen=True)
class Tableau:
    """A globally stiffly accurate IMEX Runge–Kutta pair (the new state is the last stage).

    ``a_e``, ``a_i`` [stages][stages] (explicit strictly lower, implicit lower with the
    SDIRK diagonal; row 0 and column 0 of ``a_i`` are zero), ``c`` [stages] (c_last = 1).
    """

    name: str
    order: int
    c: tuple[float, ...]
    a_e: tuple[tuple[float, ...], ...]
    a_i: tuple[tuple[float, ...], ...]

    implicit: bool = True  #: False: an explicit RK4 stand-in (Module II by RK4)
    #: True: Module II reads φ, ς from the interpolant of Module I's step, after it; False:
    #: from Module I's own stages, inside its last stage (`RK4_STAGES`)
    interpolated: bool = True

    @property
    def stages(self) -> int:
        return len(self.c)


#: Module II by classical RK4 on Module I's own stages (not an IMEX pair: `module2_rk4`).
RK4_STAGES = Tableau("rk4", 4, (0.0, 0.5, 0.5, 1.0), (), (), implicit=False,
                     interpolated=False)
#: Module II by classical RK4 on substeps of Module I's step, φ and ς from its interpolant
#: (`module2_rk4_substeps`).
RK4_SUBSTEPS = Tableau("rk4-substeps", 4, (0.0, 0.5, 0.5, 1.0), (), (), implicit=False)


_G2 = 1.0 - 1.0 / math.sqrt(2.0)
_D2 = 1.0 - 1.0 / (2.0 * _G2)
#: ARS(2,2,2): second order, γ = 1 − 1/√2, δ = 1 − 1/(2γ) (Ascher, Ruuth & Spiteri 1997, §2.6).
ARS222 = Tableau("ars222", 2, (0.0, _G2, 1.0),
                 ((0.0, 0.0, 0.0), (_G2, 0.0, 0.0), (_D2, 1.0 - _D2, 0.0)),
                 ((0.0, 0.0, 0.0), (0.0, _G2, 0.0), (0.0, 1.0 - _G2, _G2)))
#: ARS(4,4,3): third order, γ = 1/2 (Ascher, Ruuth & Spiteri 1997, §2.8).
ARS443 = Tableau(
    "ars443", 3, (0.0, 0.5, 2.0 / 3.0, 0.5, 1.0),
    ((0.0, 0.0, 0.0, 0.0, 0.0), (0.5, 0.0, 0.0, 0.0, 0.0),
     (11.0 / 18.0, 1.0 / 18.0, 0.0, 0.0, 0.0), (5.0 / 6.0, -5.0 / 6.0, 0.5, 0.0, 0.0),
     (0.25, 1.75, 0.75, -1.75, 0.0)),
    ((0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 0.5, 0.0, 0.0, 0.0),
     (0.0, 1.0 / 6.0, 0.5, 0.0, 0.0), (0.0, -0.5, 0.5, 0.5, 0.0),
     (0.0, 1.5, -1.5, 0.5, 0.5)))
TABLEAUS = {t.name: t for t in (ARS222, ARS443)}

#: The explicit tableau of ARS(2,2,2) has R(z) = 1 + z + z²/2: stable for |λ h| ≤ 2.
ERK2_REAL_STABILITY = 2.0
#: RK4's four stages, at these fractions of its step.
RK4_FRACTIONS = (0.0, 0.5, 0.5, 1.0)


@dataclass(frozen=True, eq=False)
class Scheme:
    """One integration scheme of the engine."""

    name: str  #: the registry name
    #: one classical RK4 step of the whole closed loop (no cascade, no tableau)
    whole_loop: bool
    tableau: Tableau | None  #: Module II's in the cascade
    #: Module II on substeps of Module I's own step (``run.generator_step = "own"``)
    substeps: bool
    #: fractions of the step at which each of its loops is evaluated: RK4's four stages; the
    #: cascade's five loops (RK4 stages of Module I, then the evaluation at t + h)
    loop_fractions: tuple[float, ...]
    #: fractions at which Module II's guards check its stages: RK4's; an IMEX step checks the
    #: state it starts from, at t, and its new state, at t + h
    arm_fractions: tuple[float, ...]
    #: |λ h| on the negative real axis inside which Module II's explicit part is stable
    arm_stability: float

    @property
    def implicit(self) -> bool:
        """Whether the tracking funnel's term is implicit (an IMEX Module II): then only the
        observer's rate bounds Module II's explicit part."""
        return self.tableau is not None and self.tableau.implicit


_CASCADE_LOOPS = (0.0, 0.5, 0.5, 1.0, 1.0)
#: An IMEX step's checks (`module2_imex`): its start state, then its new state.
_IMEX_CHECKS = (0.0, 1.0)
#: registry name → scheme.
SCHEMES: dict[str, Scheme] = {s.name: s for s in (
    Scheme("rk4", True, None, False, RK4_FRACTIONS, RK4_FRACTIONS, RK4_REAL_STABILITY),
    Scheme("cascade:rk4", False, RK4_STAGES, False, _CASCADE_LOOPS, RK4_FRACTIONS,
           RK4_REAL_STABILITY),
    Scheme("cascade:rk4-substeps", False, RK4_SUBSTEPS, True, _CASCADE_LOOPS, RK4_FRACTIONS,
           RK4_REAL_STABILITY),
    Scheme("cascade:ars222", False, ARS222, False, _CASCADE_LOOPS, _IMEX_CHECKS,
           ERK2_REAL_STABILITY),
    Scheme("cascade:ars443", False, ARS443, False, _CASCADE_LOOPS, _IMEX_CHECKS,
           ERK2_REAL_STABILITY),
)}


def scheme_of(integrator: str, arm_scheme: str, generator_step: str, sampled: bool) -> Scheme:
    """The scheme of these run settings: the whole-loop RK4 (``run.integrator = "rk4"``),
    or the cascade with Module II by ``run.arm_scheme``; by RK4 on substeps of Module I's own
    step when ``run.generator_step = "own"`` and nothing is ``sampled`` (a digital controller
    or a sampled sensor latches at step ends, so it keeps one step; the IMEX pairs' step is
    not the tracking funnel's, so they gain nothing from substeps)."""
    if integrator == "rk4":
        return SCHEMES["rk4"]
    if arm_scheme == "rk4" and generator_step == "own" and not sampled:
        return SCHEMES["cascade:rk4-substeps"]
    return SCHEMES[f"cascade:{arm_scheme}"]
