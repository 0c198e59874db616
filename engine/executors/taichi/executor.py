"""The Taichi executor: steps the kernels between samples and yields `Frame` objects.

Between two samples it launches either one serialized kernel for all the steps (small n)
or one parallel kernel per step (large n). After each chunk it reads the small ``status``
guard (never a whole field). At each sample one `record` launch fills two packed arrays,
which are copied in one transfer each and decoded through `AGENT_RECORD` / `EDGE_RECORD`.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from ...errors import Failure, ScenarioError, SimulationError
from ...frames import Frame
from ...model.performance import performance  # ϱ_ij(t): a scalar of time, not engine state
from ...problem import Problem
from ..base import RunStats
from . import layout as L
from .params import AGENT_RECORD, EDGE_RECORD, FLAG, STATUS
from .runtime import ensure_runtime

#: Below this many agents, `auto` mode runs serialized multi-step kernels. Measured on the
#: strip (ns per agent-step, serial / parallel on 2 threads): n = 1024: 1396 / 1707;
#: n = 2048: 1423 / 1124.
SERIAL_BELOW = 1536
#: ``run.threads`` above this many per CPU is refused before Taichi starts.
MAX_THREADS_PER_CPU = 4


@dataclass
class EngineStats(RunStats):
    """Timings of one engine run (s)."""

    mode: str = ""
    precision: str = ""
    threads: int = 0
    n: int = 0  #: agents
    init_s: float = 0.0  #: import + ti.init of this process (paid by its first run only)
    alloc_s: float = 0.0  #: ndarray creation and upload
    compile_s: float = 0.0  #: first-call minus steady-state time of each kernel
    step_s: float = 0.0  #: wall time spent in stepping kernels after compile
    record_s: float = 0.0  #: wall time of record launches and frame copies
    steps: int = 0
    frames: int = 0
    extra: dict = field(default_factory=dict)

    derived: ClassVar[tuple[str, ...]] = ("ns_per_agent_step",)

    @property
    def ns_per_agent_step(self) -> float:
        """Stepping wall time per agent and RK4 step (ns)."""
        return self.step_s / max(1, self.steps * self.n) * 1e9

    def describe(self) -> str:
        """One line: mode, precision, threads, steps and where the time went."""
        return (f"taichi ({self.mode}, {self.precision}, {self.threads} threads): "
                f"{self.steps} RK4 steps, stepping {self.step_s:.3f} s "
                f"({self.ns_per_agent_step:.0f} ns/agent-step), recording {self.record_s:.3f} s, "
                f"compile {self.compile_s:.2f} s, Taichi init {self.init_s:.2f} s")


def choose_mode(prob: Problem) -> str:
    """'serial' or 'parallel' from ``run.engine_mode`` and n."""
    mode = prob.run.engine_mode
    if mode == "auto":
        return "serial" if prob.n < SERIAL_BELOW else "parallel"
    return mode


class TaichiExecutor:
    """One engine run over a `Problem`; `frames()` yields the recorded samples."""

    name: ClassVar[str] = "taichi"
    resumable: ClassVar[bool] = True

    @classmethod
    def check(cls, prob: Problem) -> None:
        """The fixed RK4 step must lie inside the stability bound of the stiffest rate, and
        the thread count within `MAX_THREADS_PER_CPU` × this machine's CPUs (Taichi hangs
        creating 10⁵ threads)."""
        cpus = os.cpu_count() or 1
        if prob.run.threads > MAX_THREADS_PER_CPU * cpus:
            raise ScenarioError("run.threads", prob.run.threads,
                                f"must be <= {MAX_THREADS_PER_CPU * cpus} ({MAX_THREADS_PER_CPU} "
                                f"x the {cpus} CPUs of this machine; 0 uses them all)")
        dt, stiff = prob.time.dt, prob.stiffness
        if dt > stiff.rk4_dt_max:
            name, rate = stiff.fastest
            raise ScenarioError(
                "run.dt", dt,
                f"exceeds the RK4 stability bound {stiff.rk4_dt_max:.4g} s = 2.785/{rate:.4g} "
                f"of the stiffest rate ({name}); use a smaller dt or dt = \"auto\"")

    def __init__(self, prob: Problem, start: tuple[int, dict[str, np.ndarray]] | None = None,
                 stats: EngineStats | None = None) -> None:
        """``start`` = (step, state arrays of `state`) continues a checkpointed run."""
        run = prob.run
        self.prob = prob
        info = ensure_runtime(run.precision, run.threads)
        from . import step as kernels  # import after ti.init: the kernels' module

        self.k = kernels
        self.stats = stats if stats is not None else EngineStats()
        self.stats.mode = choose_mode(prob)
        self.stats.precision = run.precision
        self.stats.threads = info.threads
        self.stats.init_s = info.init_s
        self.stats.n = prob.n
        t_alloc = time.perf_counter()
        self.arrays = L.allocate(prob, run.precision)
        self.start_step = 0
        if start is not None:
            self.start_step, state = start
            npreal = np.float64 if run.precision == "f64" else np.float32
            for name in L.STATE_NAMES:
                full = np.broadcast_to(np.asarray(state[name], dtype=npreal), (3, prob.n, 2))
                getattr(self.arrays, name).from_numpy(np.ascontiguousarray(full))
        self.args = self.arrays.pack()
        self.stats.alloc_s = time.perf_counter() - t_alloc

    # ------------------------------------------------------------------ kernels

    def warm_up(self) -> None:
        """Compile every kernel this run uses, without advancing the state; sets
        ``stats.compile_s`` (first launch minus a second one)."""
        a = self.arrays
        saved = a.status.to_numpy()
        # With a flag set, stage 0 runs (writing scratch buffers only) and the rest skip.
        blocked = saved.copy()
        blocked[STATUS.flags] = FLAG.nonfinite
        blocked[STATUS.step] = 0

        def launch_blocked() -> float:
            t0 = time.perf_counter()
            a.status.from_numpy(blocked)
            if self.stats.mode == "serial":
                self.k.steps_serial(0, 1, self.args)
            else:
                self.k.step_parallel(0, self.args)
            self.k.record(0, self.args)
            self.sync()
            return time.perf_counter() - t0

        first = launch_blocked()  # compile + run
        self.stats.compile_s = max(0.0, first - launch_blocked())
        a.status.from_numpy(saved)

    def advance(self, k0: int, count: int) -> None:
        """Launch ``count`` steps from step ``k0`` (asynchronous: `sync` waits for them)."""
        if self.stats.mode == "serial":
            self.k.steps_serial(k0, count, self.args)
        else:
            step = self.k.step_parallel
            for s in range(count):
                step(k0 + s, self.args)

    @staticmethod
    def sync() -> None:
        """Wait for every launched kernel."""
        import taichi as ti

        ti.sync()

    def derivative(self, t: float) -> dict[str, np.ndarray]:
        """f(t, y) of the current state, per state array [n, 2] (float64), with the status
        of its guards: the engine's right-hand side at one instant."""
        self.k.evaluate(t, self.args)
        self.sync()
        out = {name: getattr(self.arrays, name).to_numpy()[2].astype(np.float64)
               for name in L.STATE_NAMES}
        out["status"] = self._status()
        return out

    def _status(self) -> np.ndarray:
        return self.arrays.status.to_numpy()

    def _failure(self, status: np.ndarray) -> Failure:
        step = int(status[STATUS.step])
        stage = max(0, int(status[STATUS.stage]))
        # the stage that failed was evaluated at t_k + c dt, c = 0, 1/2, 1/2, 1
        t = (step + (0.0, 0.5, 0.5, 1.0)[stage]) * self.prob.time.dt
        flags = int(status[STATUS.flags])
        if flags & FLAG.nonfinite:
            return Failure(t, "non-finite state", agent=int(status[STATUS.agent]))
        if flags & FLAG.generator:
            e = int(status[STATUS.edge])
            i, j = self.prob.edges.ends[e]
            return Failure(t, "generator funnel", edge=e, detail=f"agents {i}-{j}")
        jnt = int(status[STATUS.joint])
        return Failure(t, "tracking funnel", agent=jnt // 2, joint=jnt % 2)

    def _frame(self, step: int) -> Frame:
        rec = AGENT_RECORD.unpack(self.arrays.agent_rec.to_numpy().astype(np.float64, copy=False))
        erec = EDGE_RECORD.unpack(self.arrays.edge_rec.to_numpy().astype(np.float64, copy=False))
        t = step * self.prob.time.dt
        return Frame(
            step=step, time=t, **{k: v for k, v in rec.items() if k != "xhat"},
            xhat=rec["xhat"].reshape(self.prob.n, 3, 2),
            edge_dist=erec["edge_dist"][:, 0], edge_varpi=erec["edge_varpi"][:, 0],
            rho_gen=float(performance(t, self.prob.generator.performance, 1.0)),
        )

    # ------------------------------------------------------------------ the run

    def frames(self) -> Iterator[Frame]:
        """Yield a frame at every sample step; raise `SimulationError` on a guard."""
        self.warm_up()
        stats = self.stats
        samples = self.prob.time.sample_steps
        k = self.start_step
        samples = samples[samples > k] if k > 0 else samples
        for idx, target in enumerate(samples):
            if target > k:
                t0 = time.perf_counter()
                self.advance(k, int(target - k))
                status = self._status()
                stats.step_s += time.perf_counter() - t0
                if status[STATUS.flags]:
                    stats.steps += int(status[STATUS.step]) - k
                    raise SimulationError(self._failure(status))
                stats.steps += int(target - k)
                k = int(target)
            t0 = time.perf_counter()
            self.k.record(k, self.args)
            self.sync()
            status = self._status()
            if status[STATUS.flags]:
                raise SimulationError(self._failure(status))
            frame = self._frame(k)
            stats.record_s += time.perf_counter() - t0
            stats.frames = idx + 1
            yield frame

    def state(self) -> dict[str, np.ndarray]:
        """The current state (buffer 0) as float64 [n, 2] arrays, named as `STATE_NAMES`:
        everything a step reads that changes (the rest is the `Problem`; the disturbance
        is a function of time and no random numbers are drawn during a run)."""
        return {name: getattr(self.arrays, name).to_numpy()[0].astype(np.float64)
                for name in L.STATE_NAMES}
