"""ppc-swarm: robot swarms (two-link arms, serial chains, point masses) under modular
prescribed-performance formation control.

Shi, Han, Zhang & Zhang, Electronics 2025, 14(9), 1783; the model is docs/model.md.

Public API (each ``ppc-swarm`` command is one of these calls)::

    sc = load_scenario("paper", {"run.t_end": 5.0})   # or a path to a TOML file
    prob = build_problem(sc)                           # every check, before compute
    result = simulate(prob, backend="taichi", out="run.h5")
    val = validate(prob)                               # both executors, compared
    plan, result = resume("run.h5", t_end=40.0)        # continue from the checkpoint
    check = check_graph(sc)                            # the full rigidity certificate
    run = open_run("run.h5")                           # read it back
"""

import os

# Taichi prints a banner to stdout when imported, into anything a user pipes; the versions
# it names are in every run file's provenance (`engine.io.provenance`).
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")

from ._version import __version__
from .config import Scenario, load_scenario
from .errors import (
    EngineError,
    MissingExtraError,
    PPCSwarmError,
    RunFileError,
    ScenarioError,
    SimulationError,
)
from .problem import Problem, build_problem


def simulate(*args, **kwargs):
    """See `engine.runner.simulate`."""
    from .runner import simulate as _simulate

    return _simulate(*args, **kwargs)


def resume(*args, **kwargs):
    """See `engine.runner.resume`."""
    from .runner import resume as _resume

    return _resume(*args, **kwargs)


def validate(*args, **kwargs):
    """See `engine.analysis.compare.validate`."""
    from .analysis.compare import validate as _validate

    return _validate(*args, **kwargs)


def check_graph(*args, **kwargs):
    """See `engine.certify.check_graph`."""
    from .certify import check_graph as _check_graph

    return _check_graph(*args, **kwargs)


def open_run(path):
    """See `engine.io.reader.open_run`."""
    from .io.reader import open_run as _open_run

    return _open_run(path)


__all__ = [
    "EngineError",
    "MissingExtraError",
    "PPCSwarmError",
    "Problem",
    "RunFileError",
    "Scenario",
    "ScenarioError",
    "SimulationError",
    "__version__",
    "build_problem",
    "check_graph",
    "load_scenario",
    "open_run",
    "resume",
    "simulate",
    "validate",
]
