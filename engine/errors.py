"""The two kinds of failure a run can meet.

`ScenarioError` is a user error found before any compute starts (bad key, type, value,
shape, or a scenario that violates a constraint of the model). The CLI prints it as one
line and exits with status 2.

`SimulationError` is a numerical failure during a run (a funnel crossed, a non-finite
state, a failed solve). It carries the simulated time and what failed; the output written
so far stays readable and its ``status`` attribute names the failure.
"""

from __future__ import annotations

from dataclasses import dataclass


class ScenarioError(ValueError):
    """Invalid input: names the key (or option), the value and what is allowed."""

    def __init__(self, key: str, value: object, expected: str) -> None:
        self.key = key
        self.value = value
        self.expected = expected
        super().__init__(f"{key} = {_show(value)}: {expected}")


class EngineError(RuntimeError):
    """The engine cannot honour a request in this process (e.g. precision after init)."""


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


class SimulationError(RuntimeError):
    """A run stopped on a numerical failure; ``failure`` says when and where."""

    def __init__(self, failure: Failure) -> None:
        self.failure = failure
        super().__init__(failure.describe())


def _show(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."
