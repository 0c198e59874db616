"""Progress of a run on stderr: simulated time, rate, ETA and the worst funnel margins.

`RunProgress` wraps a tqdm bar over the simulated horizon; `TaskProgress` one over a count
of tasks (animation frames, the runs of a report, sweep variants, the stages of a graph
check). The runner calls `advance`
with the time reached and the per-sample summaries of the frames just accounted for;
the bar shows the simulated time, the steps per second of wall time, the ETA and the
smallest generator and tracking margins so far. `enabled` decides whether a command
shows one: only when stderr is a terminal and ``--quiet`` was not given, so logs and
pipes get the final summary alone.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence

import numpy as np


def enabled(quiet: bool = False) -> bool:
    """True when a progress bar should be drawn (stderr is a terminal, not ``--quiet``)."""
    return not quiet and sys.stderr.isatty()


class RunProgress:
    """A bar over [t0, t_end] (s) of one run; ``label`` names it (scenario, backend)."""

    def __init__(self, label: str, t_end: float, t0: float = 0.0, file=None) -> None:
        from tqdm import tqdm

        self._bar = tqdm(total=t_end, initial=t0, desc=label, unit="s", unit_scale=False,
                         file=file or sys.stderr, dynamic_ncols=True, leave=False,
                         bar_format="{desc}: t = {n:.3g}/{total:.3g} s |{bar}| "
                         "{elapsed}<{remaining}{postfix}")
        self._t = t0
        self.shown = time.perf_counter()  #: wall time of the last update (s)
        self.worst = {"generator": np.inf, "tracking": np.inf}

    def advance(self, t: float, summaries: Sequence[dict[str, np.ndarray]],
                steps: int | None = None) -> None:
        """The run reached ``t`` (s); ``summaries`` are the frames' per-sample summaries and
        ``steps`` the executor's steps so far (for the rate)."""
        for s in summaries:
            self.worst["generator"] = min(self.worst["generator"],
                                          float(s["generator_margin_min"]))
            self.worst["tracking"] = min(self.worst["tracking"], float(s["tracking_margin_min"]))
        self._bar.update(t - self._t)
        self._t = t
        elapsed = self._bar.format_dict.get("elapsed", 0.0) or 0.0
        post = {"margins": f"gen {self.worst['generator']:.3g} / track "
                           f"{self.worst['tracking']:.3g}"}
        if steps and elapsed > 0:
            post["rate"] = f"{steps / elapsed:.3g} steps/s"
        self._bar.set_postfix(post, refresh=True)
        self.shown = time.perf_counter()

    def close(self) -> None:
        """Remove the bar (the command prints its summary after)."""
        self._bar.close()


class TaskProgress:
    """A bar over a count of tasks (frames, runs, variants, stages): ``total`` may be None
    when it is not known in advance (the bar then shows the count and the rate). A
    disabled one draws nothing."""

    def __init__(self, label: str, total: int | None = None, enabled: bool = True,
                 unit: str = "task", file=None) -> None:
        self._bar = None
        if enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=label, unit=unit, file=file or sys.stderr,
                             dynamic_ncols=True, leave=False)

    def update(self, done: int = 1, note: str | None = None) -> None:
        """``done`` more tasks; ``note`` replaces the text after the bar (what runs now)."""
        if self._bar is None:
            return
        self._bar.update(done)
        if note is not None:  # drawn at once: it says what runs now
            self._bar.set_postfix_str(note, refresh=True)

    def set_total(self, total: int) -> None:
        """The number of tasks, once known."""
        if self._bar is not None and self._bar.total != total:
            self._bar.total = total
            self._bar.refresh()

    def close(self) -> None:
        """Remove the bar."""
        if self._bar is not None:
            self._bar.close()
