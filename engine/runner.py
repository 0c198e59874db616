"""Run a `Problem` on an executor, streaming frames to metrics and (optionally) HDF5.

Executors never touch files and the writer never knows which executor produced a frame:
this module is the only place where the two meet.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import Failure, SimulationError
from .frames import Frame
from .metrics import Metrics, MetricsAccumulator
from .problem import Problem


@dataclass
class RunResult:
    """What a run produced. ``failure`` is None for a run that reached t_end."""

    problem: Problem
    backend: str
    metrics: Metrics
    stats: object  #: `SolverStats` (reference) or `EngineStats` (taichi)
    wall_s: float  #: whole run, set-up and writing included (s)
    failure: Failure | None = None
    frames: list[Frame] | None = field(default=None, repr=False)
    out: Path | None = None

    @property
    def ok(self) -> bool:
        """True when the run reached t_end with every guard satisfied."""
        return self.failure is None


def new_stats(backend: str) -> object:
    """An empty stats object of ``backend``."""
    if backend == "reference":
        from .reference import SolverStats

        return SolverStats()
    from .kernels.executor import EngineStats

    return EngineStats()


def simulate(prob: Problem, backend: str | None = None, out: str | Path | None = None,
             keep_frames: bool = False, resume: tuple | None = None) -> RunResult:
    """Run ``prob`` on ``backend`` (default: the scenario's ``run.backend``).

    ``resume`` is ``H5MDWriter.reopen(...)``'s (writer, checkpoint): the run continues from
    the checkpoint into that file. A numerical failure does not raise: it ends the run, is
    written to the file's ``status`` and is returned in ``RunResult.failure`` with the
    frames so far.
    """
    backend = backend or prob.scenario.run.backend
    stats = new_stats(backend)
    acc = MetricsAccumulator(prob)
    frames: list[Frame] | None = [] if keep_frames else None
    every = prob.scenario.record.checkpoint_every
    writer, start_step, state = None, 0, None
    if resume is not None:
        writer, point = resume
        start_step, state = point["step"], point["state"]
        if point["metrics"] is not None:
            acc.restore(point["metrics"], point["times"])
        out = writer.path
    elif out is not None:
        from .output import H5MDWriter

        writer = H5MDWriter(out, prob, backend)
    if writer is not None:
        from .output import BackgroundWriter

        writer = BackgroundWriter(writer)
    engine = None
    if backend == "taichi":
        from .kernels.executor import TaichiRun

        engine = TaichiRun(prob, stats, start=(start_step, state) if state is not None else None)
        source = engine.frames()
    else:
        from .reference import simulate_reference

        source = simulate_reference(prob, stats)
    last_mark = _mark(start_step * prob.dt, every)
    failure = None
    start = time.perf_counter()
    try:
        for frame in source:
            summary = acc.add(frame)
            if writer is not None:
                writer.append(frame, summary)
                mark = _mark(frame.time, every)
                if engine is not None and mark > last_mark:
                    writer.checkpoint(frame.step, frame.time, engine.state(), acc.state())
                    last_mark = mark
            if frames is not None:
                frames.append(frame)
    except SimulationError as exc:
        failure = exc.failure
    except BaseException as exc:
        if writer is not None:
            writer.close(f"error: {type(exc).__name__}: {exc}", acc.result())
        raise
    wall = time.perf_counter() - start
    metrics = acc.result()
    if writer is not None:
        if engine is not None and every > 0 and failure is None:
            last = prob.sample_steps[-1]  # a final checkpoint lets `resume --t-end` extend
            writer.checkpoint(int(last), float(last * prob.dt), engine.state(), acc.state())
        status = "complete" if failure is None else f"failed: {failure.describe()}"
        writer.close(status, metrics, {"wall_s": wall, **_stats_attrs(stats)})
    return RunResult(prob, backend, metrics, stats, wall, failure, frames,
                     Path(out) if out is not None else None)


def _stats_attrs(stats: object) -> dict[str, float]:
    """Executor timings as ``stats_*`` attributes of /parameters (numbers only)."""
    out: dict[str, float] = {}
    for key, value in vars(stats).items():
        if isinstance(value, int | float) and not isinstance(value, bool):
            out[f"stats_{key}"] = float(value)
    if hasattr(stats, "ns_per_agent_step"):
        out["stats_ns_per_agent_step"] = float(stats.ns_per_agent_step)
    return out


def _mark(t: float, every: float) -> int:
    """Index of the checkpoint interval containing t (−1 when checkpoints are off)."""
    return int(np.floor(t / every + 1e-9)) if every > 0 else -1
