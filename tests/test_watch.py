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


def test_watch_started_before_the_file_waits_for_it(tmp_path):
    """`watch` right after `run` (README's order): the run compiles before it creates its
    file, so watch says it waits, then follows the run; no "no such file", no "inf"."""
    path = tmp_path / "early.h5"
    proc = engine("run", *LIVE, "--out", str(path))
    out = io.StringIO()
    status = watch(path, interval=0.2, out=out, timeout=300, wait=300)
    code, err = finish(proc)
    assert code == 0, err
    lines = out.getvalue().splitlines()
    assert status == "complete" and "inf" not in out.getvalue()
    assert "waiting for the run to create it" in lines[0]  # a fresh process needs seconds


def test_watch_of_a_file_that_never_comes_is_one_line(tmp_path):
    import pytest

    from engine.errors import RunFileError

    with pytest.raises(RunFileError, match=r"no run file after waiting 0\.2 s"):
        watch(tmp_path / "never.h5", interval=0.05, out=io.StringIO(), wait=0.2)
