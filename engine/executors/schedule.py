"""The engine's step sequence, fixed before the run from the known stiffness (docs/model.md §7.3).

Both funnels are prescribed functions of time, so the closed loop's fastest linear rates are
known functions of time too:
- tracking, ``k / ϱ_min(t)²`` with ϱ_min(t) the narrowest tracking funnel over all joints;
- generator, the bound of `engine.model.stiffness` (2 λ_max of a weighted graph Laplacian,
  or the Gershgorin bound where smaller) at ϱ_ij(t) instead of ϱ_∞
  (it scales as 1/ϱ_ij(t)²; the gradient law's bound is constant);
- observer, the largest root of s³ + α1 s² + α2 s + α3 (constant).

A step policy turns them into a step h_g per segment [t_g, t_{g+1}]: the sample
intervals, cut at the sampling instants where something is sampled (`segment_grid`; each
instant then ends a step, and the step between two instants is chosen there alone). A
segment gets ``m_g`` equal steps, the smallest number whose step lies inside
``run.step_safety`` × the stability bound of the integrator's explicit parts at both ends
of the segment (the rates grow monotonically as the funnels shrink, so the ends bound the
segment), a multiple of its pieces between instants, and within
the accuracy cap of `step_caps` (``run.dt_max``, or under ``run.engine_rtol`` the caps of
`engine.executors.accuracy`). The integrators' explicit parts are:
- ``rk4``, and the cascade with Module II by RK4: everything, RK4 (|λ h| ≤ 2.785 on the
  negative real axis);
- the cascade with an IMEX Module II: Module I by RK4 (the generator's rate) and the
  non-stiff part of Module II by the explicit tableau (bounded by |λ h| ≤ 2, the observer's
  rate); the tracking funnel's term is implicit and sets no bound.

With ``run.generator_step = "own"`` (the cascade with Module II by RK4, continuous control)
Module I steps on its own bound instead: Module II's steps are grouped ``sub_j`` to one
step of Module I, the most whose sum lies inside ``run.generator_safety`` × Module I's
stability bound and Module I's accuracy cap (at most `MAX_SUBSTEPS`); the stiffness policy
rounds Module II's count up to a multiple of ``sub_j`` (where Module I is the stiffer, both
take its steps, one substep each); the fixed policy takes the largest divisor of its count.

``step_policy = "fixed"`` takes ``run.dt`` in every interval instead. Either way the
sequence is a function of the scenario alone: a run gives the same bits for any thread
count, and a resumed run rebuilds the same steps for the intervals after its checkpoint.
Every segment ends exactly on its sample time or instant.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import ScenarioError
from ..model.performance import performance
from ..model.stiffness import RK4_REAL_STABILITY
from ..problem import Problem
from .accuracy import accuracy_caps
from .schemes import Scheme, scheme_of

#: Global step indices are 32-bit in the kernels.
MAX_STEPS = 2**31 - 1
#: Module II steps per Module I step at most (the kernels' time-scalar table has
#: 2 · MAX_SUBSTEPS + 1 rows).
MAX_SUBSTEPS = 32


@dataclass(frozen=True)
class Rates:
    """The three known rates (1/s) at one instant."""

    tracking: float
    generator: float
    observer: float


def rates_at(prob: Problem, t: float | np.ndarray) -> Rates:
    """The closed loop's fastest linear rates at time(s) t (s): floats, or arrays like t."""
    stiff, ctl, gen = prob.stiffness, prob.controller, prob.generator.performance
    tt = np.asarray(t, dtype=float)
    rho_min = performance(tt, ctl.performance, float(np.min(ctl.rho0)))
    tracking = ctl.k / rho_min**2
    generator = stiff.generator * prob.generator.law.rate_factor(tt, gen)
    observer = stiff.observer * np.ones_like(tt)
    if tt.ndim == 0:
        return Rates(float(tracking), float(generator), float(observer))
    return Rates(tracking, generator, observer)


def scheme(prob: Problem) -> Scheme:
    """The integration scheme of ``prob``'s run settings (`schemes.scheme_of`)."""
    run = prob.run
    return scheme_of(run.integrator, run.arm_scheme, run.generator_step,
                     prob.time.instant_every > 0)


@dataclass(frozen=True)
class StepCaps:
    """The largest steps (s) the step policy takes for accuracy, below the stability bounds:
    ``arm`` Module II's (``run.dt_max``), ``generator`` Module I's under an own generator
    step (``run.generator_dt_max``), ``shared`` the step of a scheme with one step for both
    (``run.dt_max``). Under ``run.engine_rtol`` > 0 all three come from the measured error
    models of `engine.executors.accuracy`, the shared one the smaller of the two."""

    arm: float
    generator: float
    shared: float
    #: (key, value) a step-count refusal names for Module II's or the shared cap, and for
    #: Module I's: the user's cap, or the tolerance that set it
    source: tuple[str, float]
    generator_source: tuple[str, float]


def step_caps(prob: Problem) -> StepCaps:
    """The accuracy caps of ``prob``'s run settings (`StepCaps`)."""
    run = prob.run
    if run.engine_rtol > 0:
        arm, gen = accuracy_caps(scheme(prob), run.engine_rtol)
        tol = ("run.engine_rtol", run.engine_rtol)
        return StepCaps(arm, gen, min(arm, gen), tol, tol)
    return StepCaps(run.dt_max, run.generator_dt_max, run.dt_max, ("run.dt_max", run.dt_max),
                    ("run.generator_dt_max", run.generator_dt_max))


def generator_bound(prob: Problem, t: float | np.ndarray) -> float | np.ndarray:
    """The largest stable RK4 step (s) of Module I alone at time(s) t."""
    return RK4_REAL_STABILITY / rates_at(prob, t).generator


def arm_bound(prob: Problem, t: float | np.ndarray) -> float | np.ndarray:
    """The largest stable step (s) of Module II's explicit part at time(s) t: RK4 on the
    tracking and observer rates, or the IMEX pairs' explicit tableau on the observer's."""
    r, s = rates_at(prob, t), scheme(prob)
    rate = r.observer if s.implicit else np.maximum(r.tracking, r.observer)
    return s.arm_stability / rate


def stability_bound(prob: Problem, t: float | np.ndarray) -> float | np.ndarray:
    """The largest stable step (s) of the explicit parts of ``prob``'s integrator at time(s) t,
    Module I's and Module II's: the bound of one step that serves both, and of a fixed step
    (under an own generator step, Module I's step is at least Module II's)."""
    return np.minimum(generator_bound(prob, t), arm_bound(prob, t))


@dataclass(frozen=True)
class StepSchedule:
    """The steps of one run, segment by segment.

    The sample grid (S intervals, ``times`` and ``ticks`` [S + 1], s and steps of
    `TimeGrid.dt`) is cut into G ≥ S segments at the sampling instants
    (`segment_grid`): sample interval j is segments ``seg_first[j]`` ..
    ``seg_first[j + 1]`` − 1, and segment g has ``counts[g]`` equal steps of ``h[g]`` from
    ``seg_times[g]`` to ``seg_times[g + 1]`` [G + 1] (s). With nothing sampled the segments
    are the sample intervals. ``counts`` [G] int64 and ``h`` [G] (s) are Module I's steps,
    ``sub`` [G] int64 Module II's steps in each (1 unless the scheme has substeps).
    """

    #: fractions of the step at which each loop is evaluated (`Scheme.loop_fractions`)
    loop_fractions: tuple[float, ...]
    #: fractions of the step at which Module II's guards check each of its stages
    #: (`Scheme.arm_fractions`)
    arm_fractions: tuple[float, ...]
    times: np.ndarray
    ticks: np.ndarray
    seg_first: np.ndarray
    seg_times: np.ndarray
    counts: np.ndarray
    h: np.ndarray
    #: at sampling instants (`TimeGrid.instant_every` > 0: a digital controller's, a sampled
    #: sensor's, the links') the run latches after step ``latch_first[g] + m · latch_every[g]``
    #: (m = 0, 1, …) of segment g, the instant at tick ``latch_tick[g] + m ·
    #: instant_every``; −1: no instant in the segment. [G] int64 each
    latch_first: np.ndarray
    latch_every: np.ndarray
    sub: np.ndarray
    latch_tick: np.ndarray

    @property
    def intervals(self) -> int:
        """S, the number of sample intervals."""
        return len(self.ticks) - 1

    def segments_of(self, j: int) -> range:
        """The segments of sample interval j."""
        return range(int(self.seg_first[j]), int(self.seg_first[j + 1]))

    def arm_steps_before(self, step: int) -> int:
        """Module II's steps before global step ``step`` of Module I (at the total: the run's)."""
        first = self.first_step
        g = min(int(np.searchsorted(first, step, side="right")) - 1, len(self.counts) - 1)
        return int(self.arm_first_step[g]) + (int(step) - int(first[g])) * int(self.sub[g])

    def latches_after(self, g: int) -> np.ndarray:
        """The steps of segment g (0-based within it) after which the run latches (the
        m-th of them ends on tick ``latch_tick[g] + m · TimeGrid.instant_every``)."""
        first, every = int(self.latch_first[g]), int(self.latch_every[g])
        if first < 0:
            return np.zeros(0, dtype=np.int64)
        return np.arange(first, int(self.counts[g]), every, dtype=np.int64)

    @cached_property
    def arm_counts(self) -> np.ndarray:
        """[G] int64 Module II's steps in each segment (``counts · sub``)."""
        return self.counts * self.sub

    @cached_property
    def arm_first_step(self) -> np.ndarray:
        """[G + 1] Module II's steps before each segment (the last: the run's)."""
        return np.concatenate([[0], np.cumsum(self.arm_counts)])

    @property
    def arm_h(self) -> np.ndarray:
        """[G] Module II's step (s) in each segment (``h / sub``)."""
        return self.h / self.sub

    @cached_property
    def first_step(self) -> np.ndarray:
        """[G + 1] the global index of each segment's first step (the last: the total)."""
        return np.concatenate([[0], np.cumsum(self.counts)])

    @cached_property
    def step_at_sample(self) -> np.ndarray:
        """[S + 1] the global index of the first step after each sample (the last: the
        total)."""
        return self.first_step[self.seg_first]

    def interval_of_tick(self, tick: int) -> int:
        """Index j of the sample whose tick is ``tick`` (a sample of the grid)."""
        j = int(np.searchsorted(self.ticks, tick))
        if j >= len(self.ticks) or self.ticks[j] != tick:
            raise ValueError(f"tick {tick} is not on the sample grid")
        return j

    def time_of(self, step: int, stage: int, arm_stage: int | None = None) -> float:
        """The time (s) at which loop ``stage`` of global step ``step`` is evaluated, or, for
        a failure inside the cascade's Module II step, its stage ``arm_stage`` (substep
        × stages + stage, `STATUS.arm_stage`)."""
        g = int(np.searchsorted(self.first_step, step, side="right")) - 1
        g = min(max(g, 0), len(self.counts) - 1)
        c = self._fraction(stage, arm_stage, int(self.sub[g]))
        return float(self.seg_times[g] + (step - self.first_step[g] + c) * self.h[g])

    def at_step_start(self, stage: int, arm_stage: int | None = None) -> bool:
        """Whether loop ``stage`` (or Module II's stage ``arm_stage``, as in `time_of`)
        evaluates the state its step starts from: at a sampling instant, the state latched
        there."""
        return self._fraction(stage, arm_stage, 1) == 0.0

    def _fraction(self, stage: int, arm_stage: int | None, sub: int) -> float:
        """The fraction of its step at which loop ``stage`` or Module II's stage
        ``arm_stage`` (over ``sub`` substeps) is evaluated."""
        if arm_stage is None:
            return self.loop_fractions[max(0, stage)]
        per = len(self.arm_fractions)
        return (arm_stage // per + self.arm_fractions[arm_stage % per]) / sub


@dataclass(frozen=True)
class SegmentGrid:
    """The sample grid cut at the sampling instants (`segment_grid`): G segments.

    ``ticks`` [G + 1] their ends (steps of `TimeGrid.dt`), ``first`` [S + 1] the first
    segment of each sample interval (the last: G), ``periods`` [G] int64 the equal pieces
    a segment is made of (several: instants ``period`` ticks apart, each ending one), and
    ``latch_tick`` [G] int64 the tick of the instant ending a segment's first piece (−1:
    no instant in the segment, one piece).
    """

    ticks: np.ndarray
    first: np.ndarray
    periods: np.ndarray
    latch_tick: np.ndarray


def segment_grid(ticks: np.ndarray, period: int) -> SegmentGrid:
    """The sample grid ``ticks`` [S + 1] cut at every multiple of ``period`` ticks (0: none)
    inside a sample interval: each interval [a, b] with an instant becomes up to three
    segments, the head from a to its first instant, the body of whole periods from there
    to its last instant (from a itself where a is an instant), the tail from there to b.
    Every instant then ends a piece of a segment, and each piece's steps can be chosen
    alone (docs/model.md §7.3)."""
    ends, first, periods, latch = [int(ticks[0])], [0], [], []

    def add(b: int, pieces: int, tick: int) -> None:
        ends.append(b)
        periods.append(pieces)
        latch.append(tick)

    for j in range(len(ticks) - 1):
        a, b = int(ticks[j]), int(ticks[j + 1])
        o1 = ((-a) % period or period) if period > 0 else b - a + 1  # to the first instant
        if o1 > b - a:  # no instant in (a, b]
            add(b, 1, -1)
        else:
            last = b - b % period
            if o1 < period:
                add(a + o1, 1, a + o1)
            start = a + o1 if o1 < period else a
            if last > start:
                add(last, (last - start) // period, start + period)
            if last < b:
                add(b, 1, -1)
        first.append(len(periods))
    as_int = {"dtype": np.int64}
    return SegmentGrid(np.array(ends, **as_int), np.array(first, **as_int),
                       np.array(periods, **as_int), np.array(latch, **as_int))


def stiffness_counts(prob: Problem, times: np.ndarray, periods: np.ndarray) -> np.ndarray:
    """[G] steps of the ``"stiffness"`` policy in each interval of the times [G + 1] (Module
    II's, before grouping under an own generator step): a multiple of ``periods`` [G] (equal
    pieces, each ending on an instant, `segment_grid`)."""
    run, caps = prob.run, step_caps(prob)
    pieces = periods.astype(float)
    span = np.diff(times) / pieces
    substeps = scheme(prob).substeps
    bound = arm_bound(prob, times) if substeps else stability_bound(prob, times)
    cap = caps.arm if substeps else caps.shared
    h_allowed = np.minimum(run.step_safety * np.minimum(bound[:-1], bound[1:]), cap)
    counts = np.maximum(1.0, np.ceil(span / h_allowed - 1e-9)) * pieces
    if not counts.sum() < MAX_STEPS:
        worst = int(np.argmin(h_allowed))
        if h_allowed[worst] >= cap:  # the accuracy cap sets the step (a key the user set)
            raise ScenarioError(*caps.source,
                                f"gives {counts.sum():.3g} steps; at most {MAX_STEPS - 1} "
                                "(32-bit step indices)")
        # else the closed loop's stiffness sets it: name the bound, not a key left default
        raise ScenarioError("the closed loop's stability bound", f"{h_allowed[worst]:.3g} s",
                            f"near t = {float(times[worst]):.3g} s needs {counts.sum():.3g} "
                            f"steps, at most {MAX_STEPS - 1} (32-bit step indices); lower "
                            "the gains that set it (controller.k, observer.scale, "
                            "generator.gain) or shorten run.t_end")
    return counts.astype(np.int64)


def group_substeps(prob: Problem, times: np.ndarray, arm_counts: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(Module I's steps [S], Module II's steps per Module I step [S]) for Module II's
    ``arm_counts`` [S] in the intervals of ``times`` [S + 1]: the most substeps whose sum
    lies inside ``run.generator_safety`` × `generator_bound` at both ends and Module I's
    accuracy cap (`step_caps`), at most `MAX_SUBSTEPS` (``run.generator_substeps``, if set).
    The stiffness policy rounds Module II's count up to a multiple, and where Module I is
    the stiffer raises both counts to its steps (one substep each); the fixed policy keeps
    its step, taking the largest divisor of its count (its step lies inside both bounds,
    `stability_bound`)."""
    run = prob.run
    span = np.diff(times)
    bound = generator_bound(prob, times)
    if run.generator_substeps:
        return _forced_substeps(prob, span, bound, arm_counts, run.generator_substeps)
    caps = step_caps(prob)
    big = np.minimum(run.generator_safety * np.minimum(bound[:-1], bound[1:]), caps.generator)
    most = np.clip(np.floor(big / (span / arm_counts) + 1e-9), 1, MAX_SUBSTEPS).astype(np.int64)
    if run.step_policy == "fixed":
        sub = np.array([max(d for d in range(1, int(s) + 1) if m % d == 0)
                        for m, s in zip(arm_counts, most, strict=True)], dtype=np.int64)
        return arm_counts // sub, sub
    own = np.maximum(1.0, np.ceil(span / big - 1e-9))
    if not own.sum() < MAX_STEPS:
        raise ScenarioError(*caps.generator_source, f"gives {own.sum():.3g} steps; at most "
                            f"{MAX_STEPS - 1} (32-bit step indices)")
    counts = np.maximum(-(-arm_counts // most), np.where(most == 1, own.astype(np.int64), 0))
    return counts, most


def _forced_substeps(prob: Problem, span: np.ndarray, bound: np.ndarray, arm_counts: np.ndarray,
                     sub: int) -> tuple[np.ndarray, np.ndarray]:
    """`group_substeps` with ``run.generator_substeps`` = ``sub`` in every interval: refused
    where it does not divide a fixed count, or where Module I's step would exceed its
    stability bound."""
    if prob.run.step_policy == "fixed" and np.any(arm_counts % sub):
        m = int(arm_counts[np.argmax(arm_counts % sub != 0)])
        raise ScenarioError("run.generator_substeps", sub,
                            f"must divide the {m} fixed steps of a sample interval")
    counts = -(-arm_counts // sub)
    h = span / counts
    worst = int(np.argmax(h / np.minimum(bound[:-1], bound[1:])))
    if h[worst] > min(bound[worst], bound[worst + 1]):
        raise ScenarioError("run.generator_substeps", sub,
                            f"gives Module I steps of {h[worst]:.3g} s, above its stability "
                            f"bound {min(bound[worst], bound[worst + 1]):.3g} s near t = "
                            f"{float(np.cumsum(span)[worst]):.3g} s; use fewer substeps or 0")
    return counts, np.full_like(counts, sub)


def build_schedule(prob: Problem) -> StepSchedule:
    """The step sequence of ``prob`` under its ``run.integrator`` and ``run.step_policy``."""
    run, grid = prob.run, prob.time
    period = grid.instant_every
    seg = segment_grid(grid.sample_steps, period)
    times = grid.sample_steps * grid.dt
    seg_times = seg.ticks * grid.dt
    span = np.diff(seg_times)
    if run.step_policy == "fixed":
        counts = np.diff(seg.ticks).astype(np.int64)
    else:
        counts = stiffness_counts(prob, seg_times, seg.periods)
    latched = seg.latch_tick >= 0
    every = np.where(latched, counts // seg.periods, 1)
    first = np.where(latched, every - 1, -1)
    sub = np.ones_like(counts)
    s = scheme(prob)
    if s.substeps:  # nothing sampled: the segments are the sample intervals
        counts, sub = group_substeps(prob, seg_times, counts)
    # within range: the fixed policy's steps are the grid's ticks (`engine.problem` bounds
    # them), `stiffness_counts` refuses more, and substeps only group steps
    return StepSchedule(s.loop_fractions, s.arm_fractions, times, grid.sample_steps,
                        seg.first, seg_times, counts, span / counts, first, every, sub,
                        seg.latch_tick)
