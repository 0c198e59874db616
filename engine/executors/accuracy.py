"""The engine's stated accuracy, ``run.engine_rtol``: step caps from measured error models
(docs/model.md §7.4).

The step policy of `engine.executors.schedule` keeps every step inside the explicit parts'
stability bounds; what it takes *below* them is an accuracy choice, the caps
``run.dt_max`` (Module II's step) and ``run.generator_dt_max`` (Module I's). With
``run.engine_rtol = r > 0`` those caps come from the tolerance instead: the largest
error over every sample, relative to each quantity's largest magnitude over the run,

    e = max over φ, q, x̂ of  max_t |y(t) − y_exact(t)| / max_t |y_exact(t)|,

is modelled as the sum of one term per module, each a power of its step,

    e ≈ c_II · h_II^p_II + c_I · h_I^p_I,

and each term is given half of r. The constants were measured on the paper's case over
20 s against the reference (scipy DOP853, rtol 1e-10) with the other module's step small
(results/scaling/accuracy_calibration.md, made by ``python -m scaling.accuracy
--calibrate``; the outcome at each tolerance is results/scaling/accuracy.md), taking
the largest c over the points on each power law, so the model errs on the side of smaller
steps. Module I's term is x̂'s error through ς, which feeds the stiff tracking loop: it
grows as h_I^5 there, not as RK4's h^4 (measured from 7e-4 to 2e-3 s).

What it cannot promise, measured: the engine and the reference agree no closer than
about 1.5e-8 relative in x̂ (1.9e-7 absolute at t = 0.66 s, for every Module II step up to
1.5e-4 s; the observer's sig^3/4 is not Lipschitz at ε = 0, so neither executor's error
falls as a power of its step there), so a tolerance below about 2e-8 costs steps without
buying accuracy; and the constants are those of the paper's gains and funnels: a scenario
with other time scales gets the same caps in seconds, its accuracy is to be checked
(``ppc-swarm validate``).
"""

from __future__ import annotations

from dataclasses import dataclass

from .schemes import Scheme


@dataclass(frozen=True)
class ErrorModel:
    """One module's share of the error: ``constant · h^order`` (h in s, the error relative,
    as in the module docstring)."""

    order: int
    constant: float

    def step_for(self, tol: float) -> float:
        """The largest step (s) whose modelled error is ``tol``."""
        return (tol / self.constant) ** (1.0 / self.order)


#: The relative error below which the engine and the reference do not agree, measured (x̂
#: at t = 0.66 s; see the module docstring): a tolerance under it is not promised.
FLOOR = 2e-8

#: Module II's error model per scheme of its step (the tableau's name; the whole-loop RK4 is
#: RK4). Measured points (relative error in x̂, Module I's step small or shared):
#: RK4 2e-4 → 3.2e-8, 2.5e-4 → 5.6e-8, 3e-4 → 1.2e-7 (c = 2.0e7 … 1.4e7);
#: ARS(4,4,3) 5e-4 → 2.6e-7, 1e-3 → 1.1e-6, 2e-3 → 4.9e-6 (c = 2.0e3 … 6.1e2);
#: ARS(2,2,2) 5e-4 → 1.1e-6, 1e-3 → 4.5e-6, 2e-3 → 1.6e-5 (c = 4.5 … 3.9).
MODULE_II: dict[str, ErrorModel] = {
    "rk4": ErrorModel(4, 2.0e7),
    "ars443": ErrorModel(3, 2.1e3),
    "ars222": ErrorModel(2, 4.5),
}
#: The error model of each Module II tableau (`schemes.Tableau.name`): RK4 on Module I's
#: stages or on substeps of its step is RK4.
ARM_MODEL = {"rk4": "rk4", "rk4-substeps": "rk4", "ars443": "ars443", "ars222": "ars222"}
#: Module I's (RK4) error model, x̂'s error through ς with Module II at 1e-4 s: 1e-3 → 9.2e-8,
#: 1.1e-3 → 1.7e-7, 1.4e-3 → 6.7e-7, 1.7e-3 … 2e-3 → 3.6e-6 (c = 9.2e7 … 1.25e8).
MODULE_I = ErrorModel(5, 1.25e8)


def describe(scheme: Scheme, rtol: float) -> str:
    """One line for a run's header: the tolerance, the caps it gives, and whether it lies
    under `FLOOR`."""
    arm, gen = accuracy_caps(scheme, rtol)
    note = (f"; under the measured floor {FLOOR:g}, not promised (docs/model.md §7.4)"
            if rtol < FLOOR else "")
    return (f"engine_rtol {rtol:g}: steps of Module II at most {arm:.3g} s, of Module I at "
            f"most {gen:.3g} s, inside the stability bounds{note}")


def accuracy_caps(scheme: Scheme, rtol: float) -> tuple[float, float]:
    """(Module II's, Module I's) largest step (s) under ``run.engine_rtol = rtol``: each
    module's model at half the tolerance. A scheme with one step for both takes the
    smaller of the two as its step's cap (`schedule.stiffness_counts`)."""
    arm = MODULE_II[ARM_MODEL[scheme.tableau.name if scheme.tableau else "rk4"]]
    return arm.step_for(rtol / 2), MODULE_I.step_for(rtol / 2)
