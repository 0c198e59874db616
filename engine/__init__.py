"""ppc-swarm: swarms of two-link arms under modular prescribed-performance formation control.

Shi, Han, Zhang & Zhang, Electronics 2025, 14(9), 1783; the model is ``shared/SPEC.md``.

Public API::

    sc = load_scenario("paper", {"run.t_end": 5.0})   # or a path to a TOML file
    prob = build_problem(sc)                           # every check, before compute
    result = simulate(prob, backend="taichi", out="run.h5")
    run = open_run("run.h5")                           # read it back
"""

__version__ = "0.1.0"

from .errors import EngineError, ScenarioError, SimulationError
from .problem import Problem, build_problem
from .scenario import Scenario, load_scenario


def simulate(*args, **kwargs):
    """See `engine.runner.simulate`."""
    from .runner import simulate as _simulate

    return _simulate(*args, **kwargs)


def open_run(path):
    """See `engine.reader.open_run`."""
    from .reader import open_run as _open_run

    return _open_run(path)


__all__ = [
    "EngineError",
    "Problem",
    "Scenario",
    "ScenarioError",
    "SimulationError",
    "__version__",
    "build_problem",
    "load_scenario",
    "open_run",
    "simulate",
]
