"""The longest control period a scenario's gains survive (docs/model.md §3.4).

`longest_period` searches ``controller.sample_period`` on a grid of ``resolution`` seconds:
it doubles the period until a run leaves a funnel (or another guard stops it), then
bisects between the last period that kept every funnel over the horizon and the first that
did not. Keeping the funnel need not be monotone in the period; the result is the
bisection's bracket, both ends measured, and says so.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from ..errors import Failure

#: The search's first period, in grid steps.
FIRST_STEPS = 4


@dataclass(frozen=True)
class PeriodSearch:
    """The bracket: ``holds`` (s) kept every funnel to the horizon, ``fails`` (s) did not."""

    resolution: float  #: the grid of periods (s)
    holds: float  #: longest period found that keeps every funnel (0: none on the grid)
    fails: float  #: shortest period found that does not
    failure: Failure | None  #: how the run at ``fails`` stopped
    runs: int  #: engine runs the search took

    def describe(self) -> str:
        """One sentence: the bracket and the failure at its upper end."""
        how = f"; at {self.fails * 1e3:.4g} ms: {self.failure.describe()}" if self.failure else ""
        if self.holds <= 0:
            return (f"no period on the {self.resolution * 1e3:g} ms grid keeps the funnels "
                    f"(the first, {self.fails * 1e3:.4g} ms, does not){how}")
        return (f"{self.holds * 1e3:.4g} ms keeps every funnel to the horizon, "
                f"{self.fails * 1e3:.4g} ms does not{how}")


def longest_period(run: Callable[[float], Failure | None], resolution: float,
                   max_period: float) -> PeriodSearch:
    """Bracket the longest period on the grid k · ``resolution`` (k ≥ 1, up to
    ``max_period``); ``run(period)`` returns how the run stopped (None: it completed)."""
    runs = 0

    def stops(k: int) -> Failure | None:
        nonlocal runs
        runs += 1
        return run(k * resolution)

    limit = max(1, int(max_period / resolution + 1e-9))
    lo, hi = 0, FIRST_STEPS
    failure = stops(hi)
    while failure is None and hi < limit:  # double until the funnel is left
        lo, hi = hi, min(2 * hi, limit)
        failure = stops(hi)
    if failure is None:
        return PeriodSearch(resolution, hi * resolution, float("inf"), None, runs)
    if lo == 0 and hi > 1:  # the first try failed: look below it
        k = hi
        while k > 1:
            k //= 2
            f = stops(k)
            if f is None:
                lo = k
                break
            hi, failure = k, f
    while hi - lo > 1 and lo > 0:  # bisect between a period that holds and one that fails
        mid = (lo + hi) // 2
        f = stops(mid)
        if f is None:
            lo = mid
        else:
            hi, failure = mid, f
    return PeriodSearch(resolution, lo * resolution, hi * resolution, failure, runs)
