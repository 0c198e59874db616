"""SIGKILL campaign: kill a recording run at random moments, reopen, resume, compare bytes.

    python -m scaling.crash [--trials 20] [--seed 2026]

The run is the crash test's (the paper case, t_end = 4 s, sample_dt = 0.01 s, a checkpoint
every 0.5 s, a flush per frame). Each trial starts it in a fresh process, kills it with
SIGKILL once the file holds a random number of samples (plus a random 0–20 ms), then
checks that the file opens, that its samples equal the uninterrupted run's, and that
``ppc-swarm resume`` makes every recorded dataset byte-identical to the uninterrupted
run. Prints one line per trial and the totals.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import h5py

from engine import open_run
from engine.errors import RunFileError

#: The crash run: the paper case over 4 s, a checkpoint every 0.5 s, a flush per frame (the
#: tiny buffer), so that a kill can land between any two frames.
RUN = ["paper", "--t-end", "4", "--sample-dt", "0.01", "--checkpoint-every", "0.5",
       "--set", "record.buffer_mb=0.002"]


def series(path: str | Path, k: int | None = None) -> dict[str, bytes]:
    """Bytes of every time-series dataset (value, step, time) in a file, its first k samples
    (all when k is None)."""
    out = {}
    with h5py.File(path, "r", swmr=True) as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[:k].tobytes())
                     if isinstance(obj, h5py.Dataset) and name.split("/")[-1] in
                     ("value", "step", "time") and not name.startswith("checkpoint") else None)
    return out


def samples(path: str | Path) -> int:
    """Samples a (possibly live or cut) run file holds; 0 when it cannot be read yet."""
    try:
        with open_run(path) as run:
            return len(run.times)
    except (RunFileError, OSError, KeyError):
        return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--trials", type=int, default=20)
    p.add_argument("--seed", type=int, default=2026)
    args = p.parse_args(argv)
    rng = random.Random(args.seed)
    engine = [sys.executable, "-m", "engine"]
    with tempfile.TemporaryDirectory() as tmp:
        full = Path(tmp) / "full.h5"
        subprocess.run([*engine, "run", *RUN, "--out", str(full)], check=True,
                       capture_output=True)
        reference = series(full)
        readable = same_prefix = same_after_resume = 0
        for trial in range(args.trials):
            path = Path(tmp) / f"kill{trial}.h5"
            target = rng.randint(1, 400)
            proc = subprocess.Popen([*engine, "run", *RUN, "--out", str(path)],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            while samples(path) < target and proc.poll() is None:
                time.sleep(0.001)
            time.sleep(rng.uniform(0, 0.02))
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()
            try:
                with open_run(path) as run:
                    k, status = len(run.times), run.status
            except RunFileError as exc:
                print(f"trial {trial}: unreadable: {exc}")
                continue
            readable += 1
            same_prefix += series(path, k) == series(full, k)
            done = subprocess.run([*engine, "resume", str(path)], capture_output=True)
            ok = done.returncode == 0 and series(path) == reference
            same_after_resume += ok
            print(f"trial {trial}: killed at {k} samples ({status}); resumed identical: {ok}",
                  flush=True)
    print(f"kills {args.trials}, readable {readable}, prefix identical {same_prefix}, "
          f"resumed identical {same_after_resume}")
    return 0 if same_after_resume == args.trials else 1


if __name__ == "__main__":
    raise SystemExit(main())
