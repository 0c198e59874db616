"""The engine's stated accuracy, ``run.engine_rtol``: step caps from measured error models
(docs/model.md §7.4).

The step policy of `engine.executors.schedule` keeps every step inside the explicit parts'
stability bounds; what it takes *below* them is an accuracy choice, the caps
``run.dt_max`` (Module II's step) and ``run.generator_dt_max`` (Module I's). With
``run.engine_rtol = r > 0`` those caps come from the tolerance instead: the largest
error over every sample, relative to each quantity's largest magnitude over the run,

    e = max over φ, q, x̂ of  max_t |y(t) − y_exact(t)| / max_t |y_exact(t)|,

is modelled as the sum of one term per module, each the larger of a few power laws of
its step,

    e ≈ max_k c_II,k · h_II^p_II,k + max_k c_I,k · h_I^p_I,k,

and each term is given half of r. The constants were measured on the paper's case over
20 s against a truth (the reference by scipy LSODA at rtol 1e-12, atol 1e-14) with the
other module's step small (results/scaling/accuracy_calibration.md, made by ``python -m
scaling.accuracy --calibrate``; the outcome at each tolerance is
results/scaling/accuracy.md), taking the largest c over the points on each power law, so
the model errs on the side of smaller steps. Module I's term is x̂'s error through ς,
which feeds the stiff tracking loop: it grows as h_I^5 there, not as RK4's h^4 (measured
from 7e-4 to 2e-3 s).

Below about 2e-4 s Module II's error falls only as h^2, by RK4 and by ARS(4,4,3) alike
(e/h^2 = 0.62 … 0.86 for RK4 from 5e-5 to 2e-4 s): the observer's sig^a terms are not
Lipschitz where its error crosses zero, so neither scheme keeps its order there. That
second law binds under a tolerance of about 7e-8 (RK4) or 8e-7 (ARS(4,4,3)).

What it cannot promise: a tolerance under `FLOOR`, the tightest one measured against the
truth; and the constants are those of the paper's gains and funnels: a scenario with
other time scales gets the same caps in seconds, its accuracy is to be checked
(``ppc-swarm validate``). The reference at its defaults (DOP853, rtol 1e-10) is itself
1.9e-8 relative from the truth in x̂ (at t = 0.66 s), so it cannot judge the engine under
about 2e-8: the floor this module stated until it was measured against the truth.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..config.schema import RunConfig
from ..problem import Problem
from .schemes import Scheme


@dataclass(frozen=True)
class PowerLaw:
    """``constant · h^order``: a relative error (as in the module docstring) of a step h (s)."""

    order: int
    constant: float

    def error(self, h: float) -> float:
        """The modelled relative error of a step ``h`` (s)."""
        return self.constant * h**self.order

    def step_for(self, tol: float) -> float:
        """The largest step (s) whose modelled error is ``tol``."""
        return (tol / self.constant) ** (1.0 / self.order)


@dataclass(frozen=True)
class ErrorModel:
    """One module's share of the error: the largest of its power laws (each measured on a
    range of steps; where one law's range ends, the other's is the larger)."""

    laws: tuple[PowerLaw, ...]

    def error(self, h: float) -> float:
        """The modelled relative error of a step ``h`` (s)."""
        return max(law.error(h) for law in self.laws)

    def binding(self, h: float) -> PowerLaw:
        """The law that gives the error at ``h`` (the largest there)."""
        return max(self.laws, key=lambda law: law.error(h))

    def step_for(self, tol: float) -> float:
        """The largest step (s) whose modelled error is at most ``tol``: every law's own."""
        return min(law.step_for(tol) for law in self.laws)


#: The tightest tolerance measured against the truth (results/scaling/accuracy.md): a
#: tolerance under it is not promised. The truth, LSODA at rtol 1e-12, is within 3.7e-11
#: of DOP853 at rtol 1e-13 in x̂ (docs/model.md §7.1).
FLOOR = 1e-9

#: The truth the models and `FLOOR` are measured against: the reference far tighter than
#: its defaults (scenario keys). LSODA, not the default DOP853: at rtol 1e-10 DOP853 is
#: itself 1.9e-8 from this in x̂ (at t = 0.66 s), the floor where engine and reference used
#: to stop agreeing; LSODA at rtol 1e-10 is within 1.2e-9 of it, and DOP853 at rtol 1e-13
#: within 3.7e-11 (docs/model.md §7.1).
TRUTH = {"run.method": "LSODA", "run.rtol": 1e-12, "run.atol": 1e-14}
#: The reference at its defaults (`RunConfig`'s method, rtol and atol) against the truth on
#: the paper's case over 20 s: its own largest relative error in x̂ (at t = 0.66 s;
#: docs/model.md §7.1). A stated tolerance under it cannot be judged by that reference.
DEFAULT_REFERENCE_ERROR = 1.9e-8

#: Module II's error model per scheme of its step (the tableau's name; the whole-loop RK4 is
#: RK4). Measured points (relative error in x̂ against the truth, Module I's step small or
#: shared; results/scaling/accuracy_calibration.md):
#: RK4 5e-5 → 1.8e-9, 7e-5 → 4.2e-9, 1e-4 → 7.0e-9, 1.5e-4 → 1.5e-8, 2e-4 → 2.5e-8
#: (e/h^2 = 0.62 … 0.86); 2.5e-4 → 5.6e-8, 3e-4 → 1.2e-7, 3.45e-4 → 3.0e-7 (e/h^4 = 1.4e7
#: … 2.15e7);
#: ARS(4,4,3) 1e-4 → 8.9e-9, 2e-4 → 3.4e-8, 3e-4 → 9.2e-8, 5e-4 → 2.6e-7, 1e-3 → 1.1e-6,
#: 2e-3 → 4.9e-6 (e/h^2 = 0.85 … 1.2), 5e-3 → 1.6e-4 (e/h^3 = 6.1e2 … 1.26e3 from 1e-3;
#: the law keeps its former 2.1e3, on the safe side);
#: ARS(2,2,2) 1e-4 → 5.4e-8 … 2e-3 → 1.6e-5, 5e-3 → 1.7e-4 (e/h^2 = 3.9 … 7.0).
MODULE_II: dict[str, ErrorModel] = {
    "rk4": ErrorModel((PowerLaw(4, 2.2e7), PowerLaw(2, 0.86))),
    "ars443": ErrorModel((PowerLaw(3, 2.1e3), PowerLaw(2, 1.2))),
    "ars222": ErrorModel((PowerLaw(2, 7.0),)),
}
#: The error model of each Module II tableau (`schemes.Tableau.name`): RK4 on Module I's
#: stages or on substeps of its step is RK4.
ARM_MODEL = {"rk4": "rk4", "rk4-substeps": "rk4", "ars443": "ars443", "ars222": "ars222"}
#: Module I's (RK4) error model, x̂'s error through ς with Module II at 1e-4 s: 1e-3 → 9.2e-8,
#: 1.1e-3 → 1.7e-7, 1.4e-3 → 6.7e-7, 1.7e-3 … 2e-3 → 3.6e-6 (c = 9.2e7 … 1.25e8; under
#: 7e-4 s Module II's 7e-9 at 1e-4 s is all there is).
MODULE_I = ErrorModel((PowerLaw(5, 1.25e8),))


def describe(scheme: Scheme, rtol: float) -> str:
    """One line for a run's header: the tolerance, the caps it gives, and whether it lies
    under `FLOOR`."""
    arm, gen = accuracy_caps(scheme, rtol)
    note = (f"; under the measured floor {FLOOR:g}, not promised (docs/model.md §7.4)"
            if rtol < FLOOR else "")
    return (f"engine_rtol {rtol:g}: steps of Module II at most {arm:.3g} s, of Module I at "
            f"most {gen:.3g} s, inside the stability bounds{note}")


def reference_note(run: RunConfig) -> str | None:
    """A line for ``validate`` when the engine's stated tolerance is under what the reference
    of ``run`` can judge (the defaults' `DEFAULT_REFERENCE_ERROR`, or looser ones), with the
    keys that tighten it; None otherwise."""
    default = RunConfig()
    if not 0 < run.engine_rtol < DEFAULT_REFERENCE_ERROR:
        return None
    if run.method != default.method or run.rtol < default.rtol or run.atol < default.atol:
        return None  # a reference of the user's own choosing: not measured here
    keys = " ".join(f"--set {k}='\"{v}\"'" if isinstance(v, str) else f"--set {k}={v:g}"
                    for k, v in TRUTH.items())
    return (f"note: engine_rtol {run.engine_rtol:g} is under the {DEFAULT_REFERENCE_ERROR:g} "
            f"that the reference ({run.method}, rtol {run.rtol:g}) itself errs by on the "
            f"paper's case (docs/model.md §7.1); to judge it, tighten the reference: {keys}")


#: The plants on which the error models hold, measured over 20 s against a truth: the
#: paper's two-link arms, which they were fitted on (the paper's case and the families), and
#: point masses (paper_point_mass at 1e-3, 1e-6, 1e-8: 6.5e-6, 3.6e-7, 2.1e-9 relative in
#: x̂). Not on paper3d's serial arms (docs/model.md §7.4).
MEASURED_PLANTS = ("two_link", "point_mass")


def calibration_note(run: RunConfig, models: tuple[str, ...]) -> str | None:
    """A line for ``run`` and ``validate`` when ``run.engine_rtol`` is set on agents of a
    plant (``models``: `Plant.models`, a mixed swarm's every group) on which the error
    models were not measured to hold, where the tolerance is not promised: on paper3d's
    serial arms the steps it gives end 13–42× over it, or cross the tracking funnel
    (docs/model.md §7.4, results/scaling/plants.md); None otherwise."""
    unmeasured = [name for name in models if name not in MEASURED_PLANTS]
    if not run.engine_rtol > 0 or not unmeasured:
        return None
    return (f"note: engine_rtol {run.engine_rtol:g} is not promised on "
            f"{' and '.join(unmeasured)} agents: its error models were fitted on the paper's "
            "two-link arms and measured on point masses (docs/model.md §7.4), and on "
            "paper3d's serial arms they end 13-42x over the tolerance; measure the run "
            "against the reference (ppc-swarm validate) or cap its steps with run.dt_max and "
            "run.generator_dt_max instead")


#: Module II's largest step (s) at which the executors are measured to agree within 1e-6
#: in φ, q and x̂ with the imperfections of docs/model.md §9 on (results/imperfect/
#: agreement.md): a sampled sensor's innovation jumps at each instant, a link's views at
#: each arrival, and the defaults' steps are the unperturbed loop's.
IMPERFECT_DT_MAX = 1e-4


def imperfections(prob: Problem) -> list[str]:
    """The imperfections of docs/model.md §9 that ``prob`` has on, in words."""
    on = []
    if prob.sensing.sampled:
        on.append("a sampled sensor")
    if prob.links.viewed:
        on.append("continuous delayed links" if prob.links.continuous else "sampled links")
    if prob.actuation.saturated:
        on.append("a torque clip")
    return on


def imperfect_note(prob: Problem) -> str | None:
    """A line for ``validate`` where imperfections are on (`imperfections`) and the
    engine's steps are not those the executors were measured to agree at: Module II's
    step over `IMPERFECT_DT_MAX`, or steps from ``run.engine_rtol``, whose error models
    were fitted without imperfections; None otherwise."""
    on = imperfections(prob)
    if not on:
        return None
    run, what = prob.run, " and ".join(on)
    if run.engine_rtol > 0:
        return (f"note: with {what} on, engine_rtol {run.engine_rtol:g} is not promised: its "
                "error models were fitted without imperfections (docs/model.md §7.4); the "
                f"executors agree within 1e-6 at run.dt_max <= {IMPERFECT_DT_MAX:g} s "
                "(docs/model.md §9)")
    if run.dt_max <= IMPERFECT_DT_MAX:
        return None
    kinks = "; a torque clip's kinks may need less" if prob.actuation.saturated else ""
    return (f"note: with {what} on, the engine's steps (Module II's up to run.dt_max = "
            f"{run.dt_max:g} s) are those of the unperturbed loop; the executors agree within "
            f"1e-6 in phi, q and xhat at run.dt_max <= {IMPERFECT_DT_MAX:g} s (docs/model.md "
            f"§9{kinks}): --set run.dt_max={IMPERFECT_DT_MAX:g}")


def accuracy_caps(scheme: Scheme, rtol: float) -> tuple[float, float]:
    """(Module II's, Module I's) largest step (s) under ``run.engine_rtol = rtol``: each
    module's model at half the tolerance. A scheme with one step for both takes the
    smaller of the two as its step's cap (`schedule.stiffness_counts`)."""
    arm = MODULE_II[ARM_MODEL[scheme.tableau.name if scheme.tableau else "rk4"]]
    return arm.step_for(rtol / 2), MODULE_I.step_for(rtol / 2)
