"""Run a `Problem` on an executor, streaming frames to metrics and (optionally) HDF5.

Executors never touch files and the writer never knows which executor produced a frame:
this module is the only place where the two meet. `simulate` starts a run; `resume`
continues a run file from its last checkpoint.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from .analysis.metrics import Metrics, MetricsAccumulator
from .errors import Failure, RunFileError, ScenarioError, SimulationError
from .executors import RunStats, executor_class
from .frames import Frame
from .problem import Problem, build_problem, checkpoint_mark

#: Frames are accounted for (metrics, file) in batches of at most this many, and at every
#: checkpoint: the metrics are vectorised over a batch.
FLUSH_EVERY = 256


@dataclass
class RunResult:
    """What a run produced. ``failure`` is None for a run that reached t_end."""

    problem: Problem
    backend: str
    metrics: Metrics
    stats: RunStats  #: the executor's timings (`SolverStats` or `EngineStats`)
    wall_s: float  #: whole run, set-up and writing included (s)
    failure: Failure | None = None
    frames: list[Frame] | None = field(default=None, repr=False)
    out: Path | None = None

    @property
    def ok(self) -> bool:
        """True when the run reached t_end with every guard satisfied."""
        return self.failure is None


def simulate(prob: Problem, backend: str | None = None, out: str | Path | None = None,
             keep_frames: bool = False, resume: tuple | None = None,
             overwrite: bool = False) -> RunResult:
    """Run ``prob`` on ``backend`` (default: the scenario's ``run.backend``).

    ``out`` must not exist unless ``overwrite`` (`RunFileError`, before any compute).

    The executor checks the problem first (`Executor.check`), before any file is touched.
    ``resume`` is ``H5MDWriter.reopen(...)``'s (writer, checkpoint): the run continues
    from the checkpoint into that file (use `resume` for a file). A numerical failure does
    not raise: it ends the run, is written to the file's ``status`` and is returned in
    ``RunResult.failure`` with the frames so far.
    """
    backend = backend or prob.run.backend
    cls = executor_class(backend)
    cls.check(prob)
    acc = MetricsAccumulator(prob)
    frames: list[Frame] | None = [] if keep_frames else None
    every = prob.record.checkpoint_every
    writer, start = None, None
    if resume is not None:
        writer, point = resume
        if point["state"] is not None:
            start = (point["step"], point["state"])
        if point["metrics"] is not None:
            acc.restore(point["metrics"], point["times"])
        out = writer.path
    elif out is not None:
        from .io.writer import H5MDWriter

        writer = H5MDWriter(out, prob, backend, overwrite=overwrite)
    if writer is not None:
        from .io.writer import BackgroundWriter

        writer = BackgroundWriter(writer)
    executor = cls(prob, start=start)
    checkpoints = writer is not None and cls.resumable and every > 0
    last_mark = checkpoint_mark((start[0] if start else 0) * prob.time.dt, every)
    failure = None
    pending: list[Frame] = []  # frames not yet accounted for (metrics, file, list)

    def flush() -> None:
        for frame, summary in zip(pending, acc.add_batch(pending) if pending else [],
                                  strict=True):
            if writer is not None:
                writer.append(frame, summary)
            if frames is not None:
                frames.append(frame)
        pending.clear()

    begin = time.perf_counter()
    try:
        for frame in executor.frames():
            pending.append(frame)
            mark = checkpoint_mark(frame.time, every)
            due = checkpoints and mark > last_mark
            # A checkpoint is taken before the executor is asked for the next frame: the
            # executor's state is then this frame's (its record batches end there).
            if due or len(pending) >= FLUSH_EVERY:
                flush()
            if due:
                writer.checkpoint(frame.step, frame.time, executor.state(), acc.state())
                last_mark = mark
        flush()
    except SimulationError as exc:
        flush()
        failure = exc.failure
    except BaseException as exc:
        if writer is not None:
            flush()
            writer.close(f"error: {type(exc).__name__}: {exc}", acc.result())
        raise
    wall = time.perf_counter() - begin
    metrics = acc.result()
    if writer is not None:
        if checkpoints and failure is None:
            last = prob.time.sample_steps[-1]  # a final checkpoint lets `resume --t-end` extend
            writer.checkpoint(int(last), float(last * prob.time.dt), executor.state(),
                              acc.state())
        status = "complete" if failure is None else f"failed: {failure.describe()}"
        writer.close(status, metrics, {"wall_s": wall, **executor.stats.as_attrs()})
    return RunResult(prob, backend, metrics, executor.stats, wall, failure, frames,
                     Path(out) if out is not None else None)


@dataclass(frozen=True)
class ResumePlan:
    """What `resume` found in a run file before continuing it."""

    path: Path
    status: str  #: the file's status before resuming
    samples: int  #: samples in the file
    t_end: float  #: horizon of the resumed run (s)
    complete: bool  #: nothing to do: the file already reaches t_end


def resume(path: str | Path, t_end: float | None = None,
           announce=None) -> tuple[ResumePlan, RunResult | None]:
    """Continue the run file ``path`` from its last checkpoint, into the same file.

    ``t_end`` extends the horizon (default: the file's own). Refuses, with `RunFileError`,
    a file whose executor cannot resume, a failed run, a file written before format
    version 1, and a checkpoint off the new sample grid. ``announce(plan, point)`` is
    called just before the run continues. Returns the plan and the run's result (None when
    the file was already complete).
    """
    from .io.layout import FORMAT_VERSION
    from .io.reader import open_run
    from .io.writer import H5MDWriter

    path = Path(path)
    with open_run(path) as run:
        sc, status, backend = run.scenario, run.status, str(run.attrs.get("backend"))
        n_file, samples, ck = int(run.attrs["n"]), len(run.times), run.checkpoint
        version = run.format_version
    if not executor_class(backend).resumable:
        raise RunFileError(f"{path}: written by the {backend} backend, which cannot resume "
                           "bit for bit (rerun it)")
    if version != FORMAT_VERSION:
        raise RunFileError(f"{path}: format version {version}; resume needs version "
                           f"{FORMAT_VERSION} (rerun it with this ppc-swarm)")
    horizon = sc.run.t_end if t_end is None else t_end
    plan = ResumePlan(path, status, samples, horizon,
                      complete=status == "complete" and horizon <= sc.run.t_end)
    if plan.complete:
        return plan, None
    if status.startswith("failed"):
        raise RunFileError(f"{path}: the run {status}; resuming would fail the same way")
    from .config.validation import with_overrides

    try:
        prob = build_problem(with_overrides(sc, {"run.t_end": horizon}))
    except ScenarioError as exc:
        raise ScenarioError(f"--t-end ({exc.key})", exc.value, exc.expected) from None
    if prob.n != n_file:
        raise RunFileError(f"{path}: n = {n_file} in the file, {prob.n} rebuilt")
    if ck is not None and ck["step"] not in set(prob.time.sample_steps.tolist()):
        raise RunFileError(f"{path}: checkpoint at step {ck['step']} is not on the sample "
                           f"grid of t_end = {horizon:g}")
    executor_class(backend).check(prob)
    writer, point = H5MDWriter.reopen(path, prob, backend)
    if announce is not None:
        announce(plan, point)
    return plan, simulate(prob, backend=backend, resume=(writer, point))
