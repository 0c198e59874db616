"""The engine's step schedule under sampling instants (docs/model.md §7.3): the sample grid
cut into segments at the instants, every instant the end of a step where the run latches,
and the steps between two instants chosen there alone, so that an instant spacing sharing
no divisor with the sample interval no longer forces every step down to one tick."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.executors.schedule import build_schedule, segment_grid, stability_bound

from .conftest import paper_problem


@settings(max_examples=300, deadline=None)
@given(gaps=st.lists(st.integers(1, 60), min_size=1, max_size=12),
       start=st.integers(0, 40), period=st.integers(0, 25))
def test_segments_cut_the_sample_grid_at_every_instant(gaps, start, period):
    ticks = np.concatenate([[start], start + np.cumsum(gaps)]).astype(np.int64)
    seg = segment_grid(ticks, period)
    assert seg.first[0] == 0 and seg.first[-1] == len(seg.periods)
    assert np.array_equal(seg.ticks[seg.first], ticks)  # sample times are segment ends
    assert np.all(np.diff(seg.ticks) > 0) and np.all(seg.periods >= 1)
    for g in range(len(seg.periods)):
        a, b, pieces = int(seg.ticks[g]), int(seg.ticks[g + 1]), int(seg.periods[g])
        inside = [t for t in range(a + 1, b + 1) if period and t % period == 0]
        if seg.latch_tick[g] < 0:
            assert inside == [] and pieces == 1
        else:  # pieces of one length, each ending on the next instant: all of them
            assert (b - a) % pieces == 0
            step = (b - a) // pieces
            ends = [a + step * (p + 1) for p in range(pieces)]
            assert ends == inside and seg.latch_tick[g] == ends[0]
            assert pieces == 1 or step == period


def _latched_ticks(sch, every: int) -> list[int]:
    out = []
    for g in range(len(sch.counts)):
        out += [int(sch.latch_tick[g]) + c * every for c in range(len(sch.latches_after(g)))]
    return out


@settings(max_examples=30, deadline=None)
@given(spacing=st.integers(3, 80), sample=st.sampled_from([1e-3, 3.7e-3, 0.01, 0.1]),
       fixed=st.booleans(), history=st.booleans())
def test_every_instant_ends_a_step_and_latches_once(spacing, sample, fixed, history):
    """A digital controller's instants, or the entries of a continuous link's history: each
    ends a step and latches once, and every step lies inside its bounds."""
    key = "comms.delay" if history else "controller.sample_period"
    extra = {key: spacing * 1e-4}
    if fixed:
        extra |= {"run.step_policy": "fixed", "run.dt": 1e-4}
    prob = paper_problem(extra, t_end=0.3, sample_dt=sample)
    sch, every = build_schedule(prob), prob.time.instant_every
    n_ticks = int(prob.time.sample_steps[-1])
    assert _latched_ticks(sch, every) == list(range(every, n_ticks + 1, every))
    for g in range(len(sch.counts)):
        for c, s in enumerate(sch.latches_after(g)):  # the latching step ends on its tick
            end = sch.seg_times[g] + (s + 1) * sch.h[g]
            tick = sch.latch_tick[g] + c * every
            assert abs(end - tick * prob.time.dt) < 1e-12
    assert np.array_equal(sch.seg_times[sch.seg_first], sch.times)
    assert sch.step_at_sample[-1] == sch.counts.sum()
    if fixed:
        assert np.allclose(sch.h, 1e-4)
    else:  # inside the stability bound at both ends, and within the accuracy cap
        bound = stability_bound(prob, sch.seg_times)
        lower = np.minimum(bound[:-1], bound[1:]) * prob.run.step_safety
        assert np.all(sch.h <= np.minimum(lower, prob.run.dt_max) * (1 + 1e-12))


def test_an_instant_spacing_prime_to_the_sample_interval_keeps_the_step():
    """Instants every 0.7 ms in 0.1 s samples (gcd one tick): the steps stay near the
    unsampled run's, not one tick each (the schedule before segments took 10x more)."""
    free = build_schedule(paper_problem(t_end=1.0, sample_dt=0.1))
    held = build_schedule(paper_problem({"controller.sample_period": 7e-4}, t_end=1.0,
                                        sample_dt=0.1))
    ticks = int(held.ticks[-1])
    assert held.counts.sum() < ticks / 2
    # two steps of 0.35 ms per 0.7 ms period: the cap, as the unsampled run's late steps
    assert held.counts.sum() <= 2 * ticks // 7 + 2 * held.intervals
    assert held.counts.sum() >= free.counts.sum()
