"""Every error a user can cause, under one base class that carries the CLI's exit code.

- `ScenarioError` (exit 2): bad input found before any compute starts (bad key, type,
  value, shape, or a scenario that violates a constraint of the model).
- `RunFileError` (exit 2): a run file that cannot be read, resumed or written as asked.
- `EngineError` (exit 2): the engine cannot honour a request in this process.
- `MissingExtraError` (exit 2): an optional dependency is not installed.
- `SimulationError` (exit 3): a numerical failure during a run (a funnel crossed, a
  non-finite state, a failed solve), with the simulated time and the culprit; the output
  written so far stays readable and its ``status`` names the failure.

The CLI prints any `PPCSwarmError` as one line and exits with its ``exit_code``.
"""

from __future__ import annotations

from dataclasses import dataclass


class PPCSwarmError(Exception):
    """Base of every error a user can cause; ``exit_code`` is the CLI's exit status."""

    exit_code = 2


class ScenarioError(PPCSwarmError, ValueError):
    """Invalid input: names the key (or option), the value and what is allowed."""

    def __init__(self, key: str, value: object, expected: str) -> None:
        self.key = key
        self.value = value
        self.expected = expected
        super().__init__(f"{key} = {_show(value)}: {expected}")


class EngineError(PPCSwarmError, RuntimeError):
    """The engine cannot honour a request in this process (e.g. precision after init)."""


class RunFileError(PPCSwarmError, ValueError):
    """A run file that cannot be opened, resumed or written as asked (names the path)."""


class MissingExtraError(PPCSwarmError, ImportError):
    """An optional dependency is missing; names it and the extra that installs it."""

    def __init__(self, module: str, extra: str, purpose: str) -> None:
        self.module, self.extra = module, extra
        super().__init__(f"{purpose} needs {module}, which is not installed: "
                         f"pip install 'ppc-swarm[{extra}]'")


def require(module: str, extra: str, purpose: str):
    """Import ``module`` or raise `MissingExtraError` naming the extra that provides it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingExtraError(module, extra, purpose) from None


@dataclass
class Failure:
    """What stopped a run: time [s], kind and location."""

    time: float
    kind: str  # "generator funnel" | "tracking funnel" | "non-finite state" | "solver"
    edge: int | None = None
    agent: int | None = None
    joint: int | None = None
    detail: str = ""

    def describe(self) -> str:
        where = []
        if self.edge is not None:
            where.append(f"edge {self.edge}")
        if self.agent is not None:
            where.append(f"agent {self.agent}")
        if self.joint is not None:
            where.append(f"joint {self.joint}")
        loc = (" at " + ", ".join(where)) if where else ""
        extra = f" ({self.detail})" if self.detail else ""
        return f"{self.kind}{loc} at t = {self.time:.6g} s{extra}"


class SimulationError(PPCSwarmError, RuntimeError):
    """A run stopped on a numerical failure; ``failure`` says when and where."""

    exit_code = 3

    def __init__(self, failure: Failure) -> None:
        self.failure = failure
        super().__init__(failure.describe())


def _show(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."
