"""Run a `Problem` on an executor, streaming frames to metrics and (optionally) HDF5.

Executors never touch files and the writer never knows which executor produced a frame:
this module is the only place where the two meet. `simulate` starts a run; `resume`
continues a run file from its last checkpoint.
"""

from __future__ import annotations

import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from .errors import (
    DiskFullError,
    Failure,
    Interrupted,
    RunFileError,
    ScenarioError,
    SimulationError,
)
from .executors import RunStats, executor_class
from .frames import Frame
from .metrics import Metrics, MetricsAccumulator
from .problem import Problem, build_problem, checkpoint_mark
from .resources import frame_bytes

#: Frames are accounted for (metrics, file) in batches of at most this many (and at most
#: ``record.buffer_mb`` of frames), and at every checkpoint: the metrics are vectorised
#: over a batch.
FLUSH_EVERY = 256


#: With a progress bar, frames are also accounted for after this many wall seconds.
PROGRESS_EVERY = 0.5


def flush_every(prob: Problem) -> int:
    """Frames per accounting batch: `FLUSH_EVERY`, fewer when frames are large (at least 1)."""
    whole = frame_bytes(prob.dims, prob.l)
    return max(1, min(FLUSH_EVERY, int(prob.record.buffer_mb * 2**20) // whole))


class StopRequest:
    """SIGINT and SIGTERM, caught while a run is on (main thread only): the first asks the
    run to stop at the next sample where its state can be checkpointed; a second SIGINT
    raises KeyboardInterrupt at once (the file then reads ``error: KeyboardInterrupt``)."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.signum: int | None = None
        self._old: dict[int, object] = {}

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self._old[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)

    def _handle(self, signum: int, _frame: object) -> None:
        if self.signum is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.signum = signum

    def interrupted(self, t: float, out: Path | None, checkpointed: bool,
                    resumable: bool) -> Interrupted:
        """The error that reports this stop (its advice fits the executor: ``resumable``)."""
        return Interrupted(signal.Signals(self.signum).name, self.signum, t, out, checkpointed,
                           resumable)


@dataclass
class RunResult:
    """What a run produced.

    Parameters
    ----------
    problem : Problem
        The problem that ran.
    backend : str
        ``"taichi"`` or ``"reference"``.
    metrics : Metrics
        The claims' metrics over every sample (docs/model.md §5).
    stats : RunStats
        The executor's work and timings (``stats.describe()`` is one line).
    wall_s : float
        The whole run, set-up and writing included (s).
    failure : Failure or None
        What stopped the run (time, kind, agent or edge), None when it reached t_end.
    frames : list of Frame or None
        Every recorded sample, when asked for (``keep_frames``).
    out : Path or None
        The run file written.
    """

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
             overwrite: bool = False, progress: bool = False) -> RunResult:
    """Run a problem on one executor, optionally into a run file.

    The executor checks the problem first (`Executor.check`), before any file is touched;
    ``out`` is refused (`RunFileError`, before any compute) when it exists without
    ``overwrite`` or is not a run file of ours, and is created only after the executor is
    built, so a failing engine leaves no file behind. A numerical failure does not raise: it
    ends the run, is written to the file's ``status`` and is returned in
    ``RunResult.failure`` with the frames so far. SIGINT or SIGTERM stops the run at the
    next sample whose state can be stored, checkpoints it (when checkpoints are on), writes
    the status ``interrupted by SIG… at t = …`` and raises `Interrupted`; a full disk raises
    `DiskFullError`. Either file is resumable.

    Parameters
    ----------
    prob : Problem
        The checked problem (`build_problem`).
    backend : str, optional
        ``"taichi"`` (the engine) or ``"reference"`` (numpy/scipy); default the scenario's
        ``run.backend``.
    out : str or Path, optional
        The run file to write (HDF5, H5MD layout); none: nothing is written.
    keep_frames : bool
        Keep every recorded `Frame` in memory (``RunResult.frames``), for comparisons.
    resume : tuple, optional
        ``H5MDWriter.reopen(...)``'s (writer, checkpoint): continue into that file (use
        `resume` for a file by path).
    overwrite : bool
        Replace an existing run file of ours at ``out``.
    progress : bool
        Draw a progress bar on stderr.

    Returns
    -------
    RunResult
        The metrics (docs/model.md §5), the failure if the run stopped, timings
        (``stats``), wall time and, with ``keep_frames``, the frames.

    Raises
    ------
    ScenarioError
        The executor refuses the problem (a step past its bound, say), before any compute.
    RunFileError
        ``out`` exists, or is not a run file of ours.

    Examples
    --------
    >>> from engine import build_problem, load_scenario, simulate
    >>> prob = build_problem(load_scenario("paper", {"run.t_end": 0.1}))
    >>> result = simulate(prob, backend="taichi")
    >>> result.failure is None, result.metrics.generator_margin > 0
    (True, True)
    """
    backend = backend or prob.run.backend
    cls = executor_class(backend)
    cls.check(prob)
    if resume is None and out is not None:
        from .io.writer import check_target

        check_target(out, overwrite)
    try:
        with StopRequest() as stop:
            return _run(prob, backend, cls, out, keep_frames, resume, overwrite, stop,
                        progress)
    except BaseException:
        if resume is not None:
            resume[0].lock.release()
        raise


def _run(prob: Problem, backend: str, cls, out, keep_frames: bool, resume, overwrite: bool,
         stop: StopRequest, progress: bool) -> RunResult:
    """`simulate`'s run, with ``stop`` watching for signals."""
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
    executor = cls(prob, start=start)
    if writer is None and out is not None:
        from .io.writer import H5MDWriter

        writer = H5MDWriter(out, prob, backend, overwrite=overwrite)
    if writer is not None:
        from .io.writer import BackgroundWriter

        writer = BackgroundWriter(writer)
    checkpoints = writer is not None and cls.resumable and every > 0
    last_mark = checkpoint_mark((start[0] if start else 0) * prob.time.dt, every)
    failure = None
    pending: list[Frame] = []  # frames not yet accounted for (metrics, file, list)
    batch = flush_every(prob)

    bar = None
    if progress:
        from .progress import RunProgress

        bar = RunProgress(f"{prob.name} ({backend})", prob.time.t_end,
                          t0=(start[0] if start else 0) * prob.time.dt)

    def flush() -> None:
        summaries = acc.add_batch(pending) if pending else []
        for frame, summary in zip(pending, summaries, strict=True):
            if writer is not None:
                writer.append(frame, summary)
            if frames is not None:
                frames.append(frame)
        if bar is not None and pending:
            bar.advance(pending[-1].time, summaries, getattr(executor.stats, "steps", None))
        pending.clear()

    begin = time.perf_counter()
    try:
        for frame in executor.frames():
            pending.append(frame)
            mark = checkpoint_mark(frame.time, every)
            due = checkpoints and mark > last_mark
            # A checkpoint is taken before the executor is asked for the next frame: the
            # executor's state is then this frame's (its record batches end there).
            if due or len(pending) >= batch or (
                    bar is not None and time.perf_counter() - bar.shown > PROGRESS_EVERY):
                flush()
            if due:
                writer.checkpoint(frame.step, frame.time, executor.state(), acc.state())
                last_mark = mark
            if stop.signum is not None and (not cls.resumable or executor.state_step == frame.step):
                flush()
                if checkpoints and not due:
                    writer.checkpoint(frame.step, frame.time, executor.state(), acc.state())
                raise stop.interrupted(frame.time, out, checkpoints, cls.resumable)
        flush()
    except SimulationError as exc:
        flush()
        failure = exc.failure
    except (Interrupted, DiskFullError) as exc:
        if writer is not None:
            writer.close(exc.status, acc.result())
        raise
    except BaseException as exc:
        if writer is not None:
            flush()
            writer.close(f"error: {type(exc).__name__}: {exc}", acc.result())
        raise
    finally:
        if bar is not None:
            bar.close()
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


def resume(path: str | Path, t_end: float | None = None, announce=None,
           progress: bool = False) -> tuple[ResumePlan, RunResult | None]:
    """Continue a run file from its last checkpoint, into the same file, bit for bit.

    Parameters
    ----------
    path : str or Path
        The run file (written with ``record.checkpoint_every``, or rerun from t = 0 without).
    t_end : float, optional
        A new horizon (s) to extend the run to; default the file's own.
    announce : callable, optional
        ``announce(plan, point)`` is called just before the run continues (the CLI prints it).
    progress : bool
        Draw a progress bar on stderr.

    Returns
    -------
    plan : ResumePlan
        The file, its samples and horizon.
    result : RunResult or None
        The continued run's result; None when the file was already complete.

    Raises
    ------
    RunFileError
        A file whose executor cannot resume, a failed run, a file written before format
        version 1, a checkpoint off the new sample grid, or a live run's file.

    Examples
    --------
    >>> from engine import build_problem, load_scenario, resume, simulate
    >>> sc = load_scenario("paper", {"run.t_end": 0.2, "record.checkpoint_every": 0.1})
    >>> _ = simulate(build_problem(sc), out="resumed.h5", overwrite=True)
    >>> plan, result = resume("resumed.h5", t_end=0.3)
    >>> float(plan.t_end), result.failure is None
    (0.3, True)
    """
    from .io.layout import FORMAT_VERSION
    from .io.lock import busy, is_live
    from .io.reader import open_run
    from .io.writer import H5MDWriter

    path = Path(path)
    if is_live(path):
        raise busy(path, "a live run cannot be resumed (wait for it to end or stop it first)")
    with open_run(path) as run:
        sc, status, backend = run.scenario, run.status, str(run.attrs.get("backend"))
        n_file, samples, ck = int(run.attrs["n"]), len(run.times), run.checkpoint
        version = run.format_version
        if not status.startswith("failed"):  # everything resume keeps must read back
            run.verify(samples=None if status == "complete" else
                       0 if ck is None else ck["samples"])
    if not executor_class(backend).resumable:
        raise RunFileError(f"{path}: written by the {backend} backend, which cannot resume "
                           "bit for bit (rerun it)")
    if version != FORMAT_VERSION:
        raise RunFileError(f"{path}: format version {version}; resume needs version "
                           f"{FORMAT_VERSION} (rerun it with this ppc-swarm)")
    if t_end is not None and not t_end >= sc.run.t_end:
        raise ScenarioError("--t-end", t_end, f"expected at least the file's horizon "
                            f"{sc.run.t_end:g} s (resume continues or extends a run; it "
                            "cannot shorten one)")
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
    return plan, simulate(prob, backend=backend, resume=(writer, point), progress=progress)
