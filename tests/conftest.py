"""Shared fixtures: reference and engine runs of the paper case, cached per session.

The reference (adaptive DOP853 at rtol 1e-10) costs ~13 s per 5 s of simulated time here,
so each (velocity mode, observer) variant is integrated once and shared by the tests.
"""

from __future__ import annotations

import functools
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


@functools.cache
def cached_run(variant: str, backend: str):
    """One run of a paper variant on a backend, frames kept (cached for the session)."""
    return simulate(paper_problem(VARIANTS[variant]), backend=backend, keep_frames=True)


@pytest.fixture(scope="session")
def run_cached():
    return cached_run


def run_cli(*args: str, check: bool = False,
            cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run ``python -m engine ARGS`` in a fresh process (own Taichi runtime)."""
    proc = subprocess.run([sys.executable, "-m", "engine", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=600)
    if check and proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}")
    return proc


@pytest.fixture(autouse=True)
def _close_figures():
    """Tests that draw figures without saving them leave them to pyplot: close them after
    each test (the engine closes its own; `figures.save` and `figures.draw` on failure)."""
    yield
    if "matplotlib.pyplot" in sys.modules:
        sys.modules["matplotlib.pyplot"].close("all")
