"""The Taichi executor: steps the kernels between samples and yields `Frame` objects.

Between two samples it launches either one serialized kernel for all the steps (small n)
or one parallel kernel per step (large n); after each chunk it reads the 8-int ``status``
guard (never a whole field), and at each sample one `record` launch fills two packed
arrays that are copied in one transfer each.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from ..errors import Failure, SimulationError
from ..frames import Frame
from ..model import performance  # ϱ_ij(t) of a frame: a scalar of time, not engine state
from ..problem import Problem
from . import layout as L
from .runtime import ensure_runtime

#: Below this many agents, `auto` mode runs serialized multi-step kernels. Measured on the
#: strip (ns per agent-step, serial / parallel on 2 threads): n = 1024: 1396 / 1707;
#: n = 2048: 1423 / 1124.
SERIAL_BELOW = 1536


@dataclass
class EngineStats:
    """Timings of one engine run (s)."""

    mode: str = ""
    precision: str = ""
    threads: int = 0
    init_s: float = 0.0  #: import + ti.init of this process (paid by its first run only)
    alloc_s: float = 0.0  #: ndarray creation and upload
    compile_s: float = 0.0  #: first-call minus steady-state time of each kernel
    step_s: float = 0.0  #: wall time spent in stepping kernels after compile
    record_s: float = 0.0  #: wall time of record launches and frame copies
    steps: int = 0
    frames: int = 0
    extra: dict = field(default_factory=dict)

    @property
    def ns_per_agent_step(self) -> float:
        """Stepping wall time per agent and RK4 step (ns)."""
        n = self.extra.get("n", 0)
        return self.step_s / max(1, self.steps * n) * 1e9


def choose_mode(prob: Problem) -> str:
    """'serial' or 'parallel' from ``run.engine_mode`` and n."""
    mode = prob.scenario.run.engine_mode
    if mode == "auto":
        return "serial" if prob.n < SERIAL_BELOW else "parallel"
    return mode


class TaichiRun:
    """One engine run over a `Problem`; `frames()` yields the recorded samples."""

    def __init__(self, prob: Problem, stats: EngineStats | None = None,
                 start: tuple[int, dict[str, np.ndarray]] | None = None) -> None:
        """``start`` = (step, state arrays of `state`) continues a checkpointed run."""
        run = prob.scenario.run
        self.prob = prob
        info = ensure_runtime(run.precision, run.threads)
        from . import step as kernels  # import after ti.init: the kernels' module

        self.k = kernels
        self.stats = stats if stats is not None else EngineStats()
        self.stats.mode = choose_mode(prob)
        self.stats.precision = run.precision
        self.stats.threads = info.threads
        self.stats.init_s = info.init_s
        self.stats.extra["n"] = prob.n
        t_alloc = time.perf_counter()
        self.arrays = L.allocate(prob, run.precision)
        self.args = self.arrays.args()
        self.start_step = 0
        if start is not None:
            self.start_step, state = start
            npreal = np.float64 if run.precision == "f64" else np.float32
            for name, values in state.items():
                full = np.broadcast_to(np.asarray(values, dtype=npreal), (3, prob.n, 2))
                getattr(self.arrays, name).from_numpy(np.ascontiguousarray(full))
        self.stats.alloc_s = time.perf_counter() - t_alloc

    # ------------------------------------------------------------------ kernels

    def _warm_up(self) -> None:
        """Compile every kernel this run uses, without advancing the state."""
        import taichi as ti

        a = self.arrays
        saved = a.status.to_numpy()
        # With a flag set, stage 0 runs (writing scratch buffers only) and the rest skip.
        blocked = saved.copy()
        blocked[L.S_FLAGS] = L.F_NONFINITE
        blocked[L.S_STEP] = 0

        def launch_blocked() -> float:
            t0 = time.perf_counter()
            a.status.from_numpy(blocked)
            if self.stats.mode == "serial":
                self.k.steps_serial(0, 1, *self.args)
            else:
                self.k.step_parallel(0, *self.args)
            self.k.record(0, *self.args)
            ti.sync()
            return time.perf_counter() - t0

        first = launch_blocked()  # compile + run
        self.stats.compile_s = max(0.0, first - launch_blocked())
        a.status.from_numpy(saved)

    def _advance(self, k0: int, count: int) -> None:
        if self.stats.mode == "serial":
            self.k.steps_serial(k0, count, *self.args)
        else:
            step = self.k.step_parallel
            for s in range(count):
                step(k0 + s, *self.args)

    def _status(self) -> np.ndarray:
        return self.arrays.status.to_numpy()

    def _failure(self, status: np.ndarray) -> Failure:
        step = int(status[L.S_STEP])
        stage = max(0, int(status[L.S_STAGE]))
        # the stage that failed was evaluated at t_k + c dt, c = 0, 1/2, 1/2, 1
        t = (step + (0.0, 0.5, 0.5, 1.0)[stage]) * self.prob.dt
        flags = int(status[L.S_FLAGS])
        if flags & L.F_NONFINITE:
            return Failure(t, "non-finite state", agent=int(status[L.S_AGENT]))
        if flags & L.F_GENERATOR:
            e = int(status[L.S_EDGE])
            i, j = self.prob.edges[e]
            return Failure(t, "generator funnel", edge=e, detail=f"agents {i}-{j}")
        jnt = int(status[L.S_JOINT])
        return Failure(t, "tracking funnel", agent=jnt // 2, joint=jnt % 2)

    def _frame(self, step: int) -> Frame:
        rec = self.arrays.agent_rec.to_numpy().astype(np.float64, copy=False)
        erec = self.arrays.edge_rec.to_numpy().astype(np.float64, copy=False)
        n = self.prob.n
        t = step * self.prob.dt

        def pair(col: int) -> np.ndarray:
            return rec[:, col : col + 2].copy()

        return Frame(
            step=step, time=t, phi=pair(L.REC_PHI), sigma=pair(L.REC_SIGMA), q=pair(L.REC_Q),
            dq=pair(L.REC_DQ), xhat=rec[:, L.REC_XHAT : L.REC_XHAT + 6].reshape(n, 3, 2).copy(),
            x3=pair(L.REC_X3), s=pair(L.REC_S), rho=pair(L.REC_RHO), u=pair(L.REC_U),
            tau=pair(L.REC_TAU), edge_dist=erec[:, 0].copy(), edge_varpi=erec[:, 1].copy(),
            rho_gen=float(performance(t, self.prob.gen_perf, 1.0)),
        )

    # ------------------------------------------------------------------ the run

    def frames(self) -> Iterator[Frame]:
        """Yield a frame at every sample step; raise `SimulationError` on a guard."""
        import taichi as ti

        self._warm_up()
        stats = self.stats
        samples = self.prob.sample_steps
        k = self.start_step
        samples = samples[samples > k] if k > 0 else samples
        for idx, target in enumerate(samples):
            if target > k:
                t0 = time.perf_counter()
                self._advance(k, int(target - k))
                status = self._status()
                stats.step_s += time.perf_counter() - t0
                if status[L.S_FLAGS]:
                    stats.steps += int(status[L.S_STEP]) - k
                    raise SimulationError(self._failure(status))
                stats.steps += int(target - k)
                k = int(target)
            t0 = time.perf_counter()
            self.k.record(k, *self.args)
            ti.sync()
            status = self._status()
            if status[L.S_FLAGS]:
                raise SimulationError(self._failure(status))
            frame = self._frame(k)
            stats.record_s += time.perf_counter() - t0
            stats.frames = idx + 1
            yield frame

    def state(self) -> dict[str, np.ndarray]:
        """The current state (buffer 0) as float64 [n, 2] arrays: everything a step reads
        that changes (the rest is the `Problem`; the disturbance is a function of time and
        no random numbers are drawn during a run), for checkpoints and tests."""
        a = self.arrays
        return {name: getattr(a, name).to_numpy()[0].astype(np.float64)
                for name in ("phi", "q", "dq", "x1", "x2", "x3")}


def simulate_taichi(prob: Problem, stats: EngineStats | None = None) -> Iterator[Frame]:
    """Yield the frames of ``prob`` computed by the Taichi engine."""
    yield from TaichiRun(prob, stats).frames()
