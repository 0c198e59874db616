"""Shared fixtures: reference and engine runs of the paper case, cached per session.

The reference (adaptive DOP853 at rtol 1e-10) costs ~13 s per 5 s of simulated time here,
so each (velocity mode, observer) variant is integrated once and shared by the tests.
"""

from __future__ import annotations

import functools
import os
import subprocess
import sys
from pathlib import Path

import pytest

from engine import build_problem, load_scenario
from engine.runner import simulate

#: Horizon of the engine-vs-reference comparisons (t in [0, 5] s).
T_CMP = 5.0
SAMPLE = 0.05

VARIANTS = {
    "leader-fteso": {},
    "leader-leso": {"observer.beta": 1.0},
    "broadcast-fteso": {"generator.velocity_mode": "broadcast"},
    "broadcast-leso": {"generator.velocity_mode": "broadcast", "observer.beta": 1.0},
}


def paper_problem(extra: dict | None = None, t_end: float = T_CMP, sample_dt: float = SAMPLE):
    """The paper's problem with overrides."""
    ov = {"run.t_end": t_end, "run.sample_dt": sample_dt, **(extra or {})}
    return build_problem(load_scenario("paper", ov))


#: The most test workers `-n auto` starts (pyproject.toml's addopts): each is a Taichi
#: process whose tests mostly compile kernels (one core each) and run small cases, and
#: whose memory grows with the kernels it holds.
MOST_WORKERS = 4


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_auto_num_workers(config) -> int:
    """`-n auto`: a worker per core the process may use, at most `MOST_WORKERS`."""
    return min(MOST_WORKERS, len(os.sched_getaffinity(0)))


@functools.cache
def cached_run(variant: str, backend: str):
    """One run of a paper variant on a backend, frames kept (cached for the session)."""
    return simulate(paper_problem(VARIANTS[variant]), backend=backend, keep_frames=True)


@pytest.fixture(scope="session")
def run_cached():
    return cached_run


def run_cli(*args: str, check: bool = False, cwd: Path | None = None,
            module: str = "engine") -> subprocess.CompletedProcess:
    """Run ``python -m MODULE ARGS`` (the CLI by default) in a fresh process (own Taichi
    runtime)."""
    proc = subprocess.run([sys.executable, "-m", module, *args], capture_output=True,
                          text=True, cwd=cwd, timeout=600)
    if check and proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}")
    return proc


def assert_resumes_bit_for_bit(tmp_path: Path, run: list[str], t_cut: float,
                               t_end: float) -> None:
    """A run cut at ``t_cut`` (between sampling instants) and resumed to ``t_end`` holds the
    uninterrupted run's series, byte for byte (``run``: the command's arguments after
    ``run``, with checkpoints)."""
    from scaling.crash import series

    full, part = tmp_path / "full.h5", tmp_path / "part.h5"
    run_cli("run", *run, "--t-end", str(t_end), "--out", str(full), check=True)
    run_cli("run", *run, "--t-end", str(t_cut), "--out", str(part), check=True)
    run_cli("resume", str(part), "--t-end", str(t_end), check=True)
    assert series(part) == series(full)


def assert_same_bits_for_threads_and_modes(tmp_path: Path, *sets: str) -> None:
    """The paper's case with the scenario keys ``sets`` (``key=value``) gives the same
    series on 1 and 2 threads in parallel mode and in serial mode."""
    from scaling.crash import series

    files = []
    for threads, mode in ((1, "parallel"), (2, "parallel"), (2, "serial")):
        out = tmp_path / f"t{threads}{mode}.h5"
        run_cli("run", "paper", "--threads", str(threads), "--engine-mode", mode,
                "--t-end", "0.05", "--sample-dt", "0.005", "--out", str(out),
                *[a for kv in sets for a in ("--set", kv)], check=True)
        files.append(series(out))
    assert files[0] == files[1] == files[2]


@pytest.fixture(autouse=True)
def _close_figures():
    """Tests that draw figures without saving them leave them to pyplot: close them after
    each test (the engine closes its own; `figures.save` and `figures.draw` on failure)."""
    yield
    if "matplotlib.pyplot" in sys.modules:
        sys.modules["matplotlib.pyplot"].close("all")
