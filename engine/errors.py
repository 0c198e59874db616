"""Every error a user can cause, under one base class that carries the CLI's exit code.

- `ScenarioError` (exit 2): bad input found before any compute starts (bad key, type,
  value, shape, or a scenario that violates a constraint of the model).
- `RunFileError` (exit 2): a run file that cannot be read, resumed or written as asked.
- `EngineError` (exit 2): the engine cannot honour a request in this process.
- `MissingExtraError` (exit 2): an optional dependency is not installed.
- `SimulationError` (exit 3): a numerical failure during a run (a funnel crossed, a
  non-finite state, a failed solve), with the simulated time and the culprit; the output
  written so far stays readable and its ``status`` names the failure.
- `DiskFullError` (exit 4): the run file's disk filled up; the run stopped before HDF5
  ran out of space, the file is readable and ``resume`` continues it once space is free.
- `NoSpaceError` (exit 4): the disk filled while writing a derived file (an export, a
  figure, a report); nothing was left under the file's final name.
- `Interrupted` (exit 130 for SIGINT, 143 for SIGTERM): the run stopped at the next
  sample, checkpointed when checkpoints are on; ``resume`` continues it.

The CLI prints any `PPCSwarmError` as one line and exits with its ``exit_code``; a `Note`
warning is printed as one ``ppc-swarm: note:`` line.
"""

from __future__ import annotations

from dataclasses import dataclass


class PPCSwarmError(Exception):
    """Base of every error a user can cause; ``exit_code`` is the CLI's exit status."""

    exit_code = 2


class ScenarioError(PPCSwarmError, ValueError):
    """Invalid input: names the key (or option), the value and what is allowed (exit 2).

    Parameters
    ----------
    key : str
        The scenario key (``"generator.gain"``), option or file it concerns.
    value : object
        The value given.
    expected : str
        What is allowed.
    """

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
    """An optional dependency is missing; names it and the extra that installs it.

    Parameters
    ----------
    module : str
        The module that could not be imported.
    extra : str
        The ``pip install 'ppc-swarm[extra]'`` that brings it.
    purpose : str
        What needed it.
    """

    def __init__(self, module: str, extra: str, purpose: str) -> None:
        self.module, self.extra = module, extra
        super().__init__(f"{purpose} needs {module}, which is not installed: "
                         f"pip install 'ppc-swarm[{extra}]'")


class DiskFullError(PPCSwarmError, OSError):
    """No space left for the next batch of a run file; names the disk and the bytes."""

    exit_code = 4

    def __init__(self, path, size: int, free: int, time: float, kept: float | None,
                 checkpointed: bool = True) -> None:
        self.path, self.size, self.free, self.time = path, size, free, time
        held = "no samples" if kept is None else f"samples up to t = {kept:.6g} s"
        then = "continues from the last checkpoint" if checkpointed else \
            "reruns it from t = 0 (no checkpoints: record.checkpoint_every = 0)"
        super().__init__(
            f"{path}: no space left on device at t = {time:.6g} s ({size} bytes written, "
            f"{held}; {free} bytes free on {_mount(path)}); free space, then `ppc-swarm "
            f"resume {path}` {then}")

    @property
    def status(self) -> str:
        """The file's status line."""
        return f"error: no space left on device at t = {self.time:.6g} s"


class NoSpaceError(PPCSwarmError, OSError):
    """No space left while writing a derived file; names it (nothing left under its name)."""

    exit_code = 4

    def __init__(self, path) -> None:
        self.path = path
        super().__init__(f"{path}: no space left on device while writing it ({_free(path)} "
                         f"bytes free on {_mount(path)}); nothing was written under that name")


class CommandInterrupted(PPCSwarmError):
    """A long command other than a run (a sweep) stopped by SIGINT or SIGTERM after
    stopping its children and recording their state (``exit_code`` 128 + signal)."""

    def __init__(self, signum: int, message: str) -> None:
        self.exit_code = 128 + signum
        super().__init__(message)


class Interrupted(PPCSwarmError):
    """A run stopped by SIGINT or SIGTERM at a sample (``exit_code`` 128 + signal)."""

    def __init__(self, signame: str, signum: int, time: float, out=None,
                 checkpointed: bool = False, resumable: bool = True) -> None:
        self.signame, self.time, self.exit_code = signame, time, 128 + signum
        where = ""  # the advice is a command that then works
        if out is not None and not resumable:
            where = (f"; {out} holds the samples so far (this backend cannot resume: rerun "
                     "the scenario to continue)")
        elif out is not None:
            where = (f"; {out} is checkpointed there: `ppc-swarm resume {out}` continues it"
                     if checkpointed else f"; `ppc-swarm resume {out}` reruns it from t = 0 "
                     "(no checkpoints: record.checkpoint_every = 0)")
        super().__init__(f"interrupted by {signame} at t = {time:.6g} s{where}")

    @property
    def status(self) -> str:
        """The file's status line."""
        return f"interrupted by {self.signame} at t = {self.time:.6g} s"


class Note(UserWarning):
    """A one-line notice (a stale lock taken over, …): the CLI prints it on stderr."""


def _mount(path) -> str:
    """The mount point that holds ``path``."""
    import os
    from pathlib import Path

    p = Path(path).resolve().parent
    while not os.path.ismount(p) and p != p.parent:
        p = p.parent
    return str(p)


def _free(path) -> int:
    """Bytes free on the disk that holds ``path`` (−1 if it cannot be asked)."""
    import shutil
    from pathlib import Path

    try:
        return shutil.disk_usage(Path(path).resolve().parent).free
    except OSError:
        return -1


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
    #: "generator funnel" | "own view funnel" | "tracking funnel" | "non-finite state" | "solver"
    kind: str
    edge: int | None = None
    agent: int | None = None
    joint: int | None = None
    detail: str = ""
    #: what ``joint`` indexes: the agent's plant's `Plant.coordinate` ("joint", "axis")
    coordinate: str = "joint"

    def describe(self) -> str:
        where = []
        if self.edge is not None:
            where.append(f"edge {self.edge}")
        if self.agent is not None:
            where.append(f"agent {self.agent}")
        if self.joint is not None:
            where.append(f"{self.coordinate} {self.joint}")
        loc = (" at " + ", ".join(where)) if where else ""
        extra = f" ({self.detail})" if self.detail else ""
        return f"{self.kind}{loc} at t = {self.time:.6g} s{extra}"


class SimulationError(PPCSwarmError, RuntimeError):
    """A run stopped on a numerical failure (exit 3).

    Parameters
    ----------
    failure : Failure
        When and where: time, kind (funnel crossed, non-finite state), agent or edge.
    """

    exit_code = 3

    def __init__(self, failure: Failure) -> None:
        self.failure = failure
        super().__init__(failure.describe())


def _show(value: object) -> str:
    text = _spelled(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _spelled(value: object) -> str:
    """``repr``, but a boolean as the scenario spells it (``true``, ``false``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list):
        return "[" + ", ".join(_spelled(v) for v in value) + "]"
    return repr(value)
