"""Crash safety and resume: SIGKILL at random moments, resume into the same file, bad files.

Each run is a fresh ``python -m engine`` process; ``record.buffer_mb`` is tiny so that every
frame is flushed on its own and a kill can land between any two of them.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from engine import open_run
from engine.cli import main
from engine.io.reader import RunFileError
from scaling.crash import RUN, series
from scaling.crash import samples as _samples

from .conftest import run_cli


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    path = tmp_path_factory.mktemp("crash") / "full.h5"
    run_cli("run", *RUN, "--out", str(path), check=True)
    return path


def assert_same_metrics(path, uninterrupted):
    """The resumed run is complete and its every metric is the uninterrupted run's, bit for bit."""
    with open_run(path) as a, open_run(uninterrupted) as b:
        assert a.status == "complete"
        ma, mb = a.metrics, b.metrics
        assert ma and ma.keys() == mb.keys()
        for key in ma:
            np.testing.assert_array_equal(ma[key], mb[key], err_msg=key)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_sigkill_at_a_random_moment_then_resume(seed, uninterrupted, tmp_path):
    target = random.Random(seed).randint(20, 380)  # kill after this many samples (of 401)
    path = tmp_path / "killed.h5"
    for _attempt in range(4):  # a busy machine can let the run outrun its reader: again,
        proc = subprocess.Popen([sys.executable, "-m", "engine", "run", *RUN, "--out",
                                 str(path), "--overwrite"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 300
        while _samples(path) < target and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.002)  # a live reader follows the growing file
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        if proc.returncode == -signal.SIGKILL:
            break
        target //= 2  # with an earlier kill (the outcome, not the timing, is tested)
    # the killed file opens, says it was running, and holds every frame flushed so far
    with open_run(path) as run:
        k = len(run.times)
        assert run.status == "running" and k >= target
        assert run.metrics == {}
    assert series(path, k) == series(uninterrupted, k)
    # resume into the same file: identical bytes in every recorded dataset, same metrics
    run_cli("resume", str(path), check=True)
    assert series(path) == series(uninterrupted)
    assert_same_metrics(path, uninterrupted)


def test_stop_at_half_then_resume_to_the_end(uninterrupted, tmp_path):
    path = tmp_path / "half.h5"
    half = [a if a != "4" else "2" for a in RUN]
    run_cli("run", *half, "--out", str(path), check=True)
    assert main(["resume", str(path)]) == 0  # complete: nothing to do
    run_cli("resume", str(path), "--t-end", "4", check=True)
    assert series(path) == series(uninterrupted)
    # a completed run's metrics are carried into its extension, not restarted at t = 2
    assert_same_metrics(path, uninterrupted)


def test_decimated_recording_keeps_summaries_for_every_sample(tmp_path):
    path = tmp_path / "dec.h5"
    run_cli("run", "sheet", "--set", "graph.n=200", "--t-end", "0.2", "--sample-dt", "0.01",
            "--set", "record.agents=7", "--set", "record.edges=none",
            "--set", "record.compression=\"gzip\"", "--out", str(path), check=True)
    with open_run(path) as run:
        ids = run.agent_ids
        assert ids.size == 7 and np.all(np.diff(ids) > 0) and ids.max() < 200
        assert run.position("arms").shape == (21, 7, 2)
        assert "observables/edges/distance" not in run.elements()
        assert run.value("observables/summary/tracking_margin_min").shape == (21,)
        within = run.value("observables/summary/observer_within_tol")[()]
        assert within.shape == (21, 3) and within[0, 0] == 200  # x̂_1(0) = q(0) for all
        sel = run.select("particles/arms/joint_angle", agents=ids[[1, 4]])
        np.testing.assert_array_equal(sel, run.position("arms")[:, [1, 4]])
        with pytest.raises(RunFileError, match="not recorded"):
            run.select("particles/arms/joint_angle", agents=[int(np.setdiff1d(np.arange(200),
                                                                             ids)[0])])
        assert run.value("particles/arms/joint_angle").compression == "gzip"


def test_truncated_and_corrupt_files_give_one_line_errors(uninterrupted, tmp_path, capsys):
    data = uninterrupted.read_bytes()
    cut = tmp_path / "cut.h5"
    cut.write_bytes(data[: len(data) // 2])
    bad = tmp_path / "bad.h5"
    bad.write_bytes(data)
    with h5py.File(bad, "r") as f:
        info = f["particles/arms/observer/value"].id.get_chunk_info(0)
    with open(bad, "r+b") as fh:  # flip bytes inside the first chunk of x̂
        fh.seek(info.byte_offset + info.size // 2)
        fh.write(b"\xff\x00\xff\x00\xff\x00\xff\x00")
    for path, fragment in ((cut, "truncated or damaged"), (bad, "corrupt data in "
                                                           "/particles/arms/observer/value")):
        assert main(["inspect", str(path)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and fragment in err, err


def test_stopped_before_the_first_step_resumes_without_a_second_t0(tmp_path, monkeypatch):
    """A stop that lands on the first sample (Ctrl-C right after `run` starts) leaves a
    checkpoint at t = 0 with that sample written; resume continues after it, so the file
    ends with the uninterrupted run's samples, none twice (found following README)."""
    from engine import build_problem, load_scenario, resume, simulate
    from engine.errors import Interrupted
    from engine.runner import StopRequest

    enter = StopRequest.__enter__

    def stopped_at_once(self):
        out = enter(self)
        self.signum = signal.SIGINT  # as if Ctrl-C came before the first step
        return out

    prob = build_problem(load_scenario("paper", {"run.t_end": 0.2, "run.sample_dt": 0.01,
                                                 "record.checkpoint_every": 0.1}))
    path = tmp_path / "early.h5"
    with monkeypatch.context() as patch:
        patch.setattr(StopRequest, "__enter__", stopped_at_once)
        with pytest.raises(Interrupted):
            simulate(prob, "taichi", out=path)
    with open_run(path) as run:
        assert len(run.times) == 1 and run.checkpoint["samples"] == 1
    resume(path)
    simulate(prob, "taichi", out=tmp_path / "whole.h5")
    with open_run(path) as a, open_run(tmp_path / "whole.h5") as b:
        assert a.status == "complete"
        np.testing.assert_array_equal(a.times, b.times)  # 21 samples, t = 0 once
        np.testing.assert_array_equal(a.position("arms"), b.position("arms"))


#: Damage a resume must find before it writes: (what is done, the path inside the file).
DAMAGE = (
    ("delete", "checkpoint/0/q"), ("delete", "checkpoint/0/metrics/tracking_margin"),
    ("delete", "observables/summary/tracking_margin_min/value"),
    ("delete", "particles/arms/torque/value"), ("delete", "parameters/status"),
    ("retype", "checkpoint/0/phi"), ("retype", "observables/generator_funnel/time"),
    ("nan", "checkpoint/0/xh2"),
)


@pytest.mark.parametrize("damage", DAMAGE, ids=[f"{a} {p}" for a, p in DAMAGE])
def test_a_resume_refused_on_a_damaged_file_leaves_it_as_it_was(damage, tmp_path, capsys):
    """Transactional resume: everything it needs is read and checked before its first
    write, so a damaged file gets one line and keeps every byte (exit 2, no traceback)."""
    import hashlib

    from engine import build_problem, load_scenario, simulate

    action, name = damage
    path = tmp_path / "short.h5"
    prob = build_problem(load_scenario("paper", {"run.t_end": 0.2, "run.sample_dt": 0.01,
                                                 "record.checkpoint_every": 0.1}))
    simulate(prob, "taichi", out=path)
    with h5py.File(path, "r+") as f:
        f["checkpoint/active"][()] = 0  # the damaged slot is the one resume reads
        if action == "delete":
            del f[name]
        elif action == "retype":
            shape = f[name].shape
            del f[name]
            f.create_dataset(name, data=np.zeros((2, *shape[1:]), dtype="S4") if shape
                             else np.bytes_("x"))
        else:
            f[name][(0,) * f[name].ndim] = np.nan
    before = hashlib.sha256(path.read_bytes()).hexdigest()
    code = main(["resume", str(path), "--t-end", "0.4"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.count("\n") == 0 and "Traceback" not in err, err
    assert str(path) in err and "resume" in err, err
    assert hashlib.sha256(path.read_bytes()).hexdigest() == before
