"""`ppc-swarm watch` follows a live run to its end, and recognises a killed one."""

from __future__ import annotations

import io
import re

from engine.analysis.watch import watch
from scaling.faults import engine, finish, wait_for_samples

#: A run that lasts a few seconds and flushes in several batches.
LIVE = ["strip", "--set", "graph.n=2000", "--t-end", "2", "--set", "record.buffer_mb=2",
        "--quiet"]


def test_watch_follows_a_live_run_to_its_end(tmp_path):
    path = tmp_path / "live.h5"
    proc = engine("run", *LIVE, "--out", str(path))
    wait_for_samples(path, 1, proc)
    out = io.StringIO()
    status = watch(path, interval=0.2, out=out, timeout=300)
    code, err = finish(proc)
    assert code == 0, err  # a reader attached to the file does not disturb its writer
    assert status == "complete"
    lines = out.getvalue().splitlines()
    times = [float(m.group(1)) for ln in lines if (m := re.search(r"t = ([0-9.e+-]+)/2", ln))]
    assert times[-1] == 2.0 and times == sorted(times) and len(set(times)) >= 2
    assert "margins gen" in lines[-1] and lines[-1].endswith("[complete]")


def test_watch_stops_on_a_killed_run(tmp_path):
    path = tmp_path / "killed.h5"
    proc = engine("run", *LIVE, "--out", str(path))
    wait_for_samples(path, 1, proc)
    proc.kill()
    proc.wait()
    status = watch(path, interval=0.2, out=io.StringIO(), timeout=60)
    assert status.startswith("running (no live writer")
