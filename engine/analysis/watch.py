"""Follow a run file while it is written (`ppc-swarm watch`).

The writer is in SWMR mode, so a reader can open the file and see each flushed batch.
`watch` polls it: simulated time against the horizon, the samples so far, the rate in
simulated seconds per wall second, the ETA, and the worst generator and tracking margins
of every sample so far (from the per-sample summaries). It stops when the status leaves
``running``, or when no live writer holds the file's lock any more (a killed run), and
returns the final status. Started before the run has created its file (a run compiles
its kernels first), it waits for the file, saying so once, up to ``wait`` seconds.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import TextIO

import numpy as np

from ..errors import RunFileError
from ..io.layout import CLOCK
from ..io.lock import is_live
from ..io.reader import RunFile, open_run


def _open_when_written(path: Path, wait: float, interval: float, out: TextIO) -> RunFile:
    """`open_run` of ``path`` once it exists and reads as a run file: while it is missing
    (or being created by a live writer), retry every ``interval`` s for up to ``wait`` s."""
    deadline = time.monotonic() + wait
    said = False
    while True:
        try:
            return open_run(path)
        except (RunFileError, FileNotFoundError) as exc:
            if path.exists() and not is_live(path):
                raise  # a finished file that does not read: nothing will mend it
            if time.monotonic() > deadline:
                raise RunFileError(f"{path}: no run file after waiting {wait:g} s (is its "
                                   "run started? `ppc-swarm watch --wait` waits longer)") from exc
        if not said:
            print(f"{path.name}: waiting for the run to create it (a run compiles its "
                  "kernels first)", file=out, flush=True)
            said = True
        time.sleep(interval)


def watch(path: str | Path, interval: float = 1.0, out: TextIO | None = None,
          timeout: float | None = None, wait: float = 0.0) -> str:
    """Print the progress of run file ``path`` every ``interval`` s on ``out`` (default
    stderr) until it ends; returns its final status ('complete', 'failed: …', …, or
    'running' with the writer gone, or after ``timeout`` s). A file not yet written is
    waited for up to ``wait`` s."""
    out = out or sys.stderr
    tty = out.isatty()
    path = Path(path)
    with _open_when_written(path, wait, interval, out) as run:
        t_end = run.scenario.run.t_end
        times = run.h5[f"{CLOCK}/time"]
        margins = {key: run.h5[f"observables/summary/{key}_margin_min/value"]
                   for key in ("generator", "tracking")}
        worst = {"generator": np.inf, "tracking": np.inf}
        seen, last = 0, None
        rate = eta = None
        start = time.monotonic()
        while True:
            if run.h5.swmr_mode:
                for ds in (times, *margins.values()):
                    ds.refresh()
            k = min(ds.shape[0] for ds in (times, *margins.values()))
            if k > seen:
                for key, ds in margins.items():
                    worst[key] = min(worst[key], float(np.min(ds[seen:k])))
                seen = k
            t = float(times[k - 1]) if k else 0.0
            now = time.monotonic()
            status = run.status
            if last is not None and now > last[0] and t > last[1]:
                rate = (t - last[1]) / (now - last[0])
                eta = (t_end - t) / rate
            if last is None or t > last[1]:
                last = (now, t)
            margins_so_far = (f"margins gen {worst['generator']:.3g} / track "
                              f"{worst['tracking']:.3g}" if k else "no sample yet")
            line = (f"{path.name}: t = {t:.4g}/{t_end:g} s, {k} samples"
                    + (f", {rate:.3g} s/s, ETA {eta:.0f} s" if rate else "")
                    + f", {margins_so_far} [{status}]")
            print(("\r" + line + "\x1b[K") if tty else line, file=out, end="" if tty else "\n",
                  flush=True)
            if status != "running":
                break
            if not is_live(path):
                status = "running (no live writer: killed? `ppc-swarm resume` continues it)"
                break
            if timeout is not None and now - start > timeout:
                break
            time.sleep(interval)
    if tty:
        print(file=out)
    return status
