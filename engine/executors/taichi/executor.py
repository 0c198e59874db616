"""The Taichi executor: steps the kernels along the step schedule and yields `Frame` objects.

The schedule (`engine.executors.schedule`) fixes every step before the run. Small n
(serial mode) launches one serialized kernel per batch of sample intervals, which steps
and records each sample into its own slot of two packed arrays; large n (parallel mode)
launches one parallel kernel per step and one `record` per sample. After each launch it
reads the small ``status`` guard (never a whole field); the records are copied in one
transfer per batch and decoded through the variant's record columns and `EDGE_RECORD`.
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
from ...model.links import view_positions
from ...model.performance import performance  # ϱ_ij(t): a scalar of time, not engine state
from ...problem import Problem
from ...state import HELD_NAMES, LINK_NAMES, SENSED_NAMES, STATE_NAMES
from ...taichi_runtime import ensure_runtime
from ..base import RunStats, tracking_failure, tracking_hint, view_failure
from ..schedule import build_schedule, scheme, stability_bound
from . import layout as L
from .params import EDGE_RECORD, FLAG, NO_CULPRIT, STATUS, agent_record

#: Below this many agents, `auto` mode runs serialized multi-step kernels: where a step's
#: launches cost more than the second thread gains, which depends on the plant's work per
#: agent-step (results/scaling/overhead*.md, ns per agent-step, serial / parallel on 2
#: threads). The spatial serial chains: n = 1600: 2438 / 1935, n = 3200: 2339 / 2336; the
#: strip (in an earlier session, with the kernels of then): n = 1024: 1396 / 1707;
#: n = 2048: 1423 / 1124.
SERIAL_BELOW = 1536
#: The same for swarms of one plant whose crossover was measured apart. The paper's
#: two-link arm on the strip, random and sheet: n = 4800: 484 / 616, 514 / 545;
#: n = 6400: 471 / 463, 524 / 506, 469 / 423. Point masses on the layered lattice:
#: n = 3200: 659 / 748, n = 6400: 652 / 616 (the planar ones do less per agent still).
SERIAL_BELOW_FOR: dict[str, int] = {"two_link": 4096, "point_mass": 4096}
#: From this many agent-steps (n × Module II's steps) on, a process's first run starts Taichi
#: with its advanced IR optimisations (`choose_optimization`). They made the serial kernels
#: step 1-16 % faster (the parallel ones at scale within the noise) and every kernel compile
#: 2.4-5.9x slower from an empty cache (3-58 s more), with the same bits
#: (results/scaling/compile.md): 10⁹ agent-steps are 4-8 min of stepping, of which 3 %
#: (7-14 s) is about what the planar kernels take longer to compile (3-22 s).
ADVANCED_FROM_AGENT_STEPS = 10**9
#: Parallel mode launches this many steps per kernel (`step.steps_parallel`, each step's
#: loops still at the kernel's top level) where a run has `UNROLL_FROM_STEPS` steps or
#: more and runs on Taichi's basic IR passes: a launch pays Taichi's marshalling of the
#: argpack's 46 ndarrays in Python, most of a parallel step's fixed cost, once for them all
#: (results/scaling/overhead_launches.md). The unrolled kernel compiles in about the time
#: of as many steps' (sheet, 2 threads, basic passes, empty cache: one step 5.1 s, two
#: 9.6 s, four 20.7 s); under the advanced passes eight took 648 s, so those runs (at n
#: where a step's fixed part is a few per cent) launch one step at a time.
STEPS_PER_LAUNCH = 4
#: ... from this many steps on (a 2-s run at 1e-4 s): about what a first run's compile of
#: the unrolled kernel takes back; later runs find it in Taichi's offline cache.
UNROLL_FROM_STEPS = 20_000
#: ``run.threads`` above this many per CPU is refused before Taichi starts.
MAX_THREADS_PER_CPU = 4
#: Serial mode records up to this many samples per launch and transfer, within this many
#: bytes of records.
RECORD_BATCH_MAX = 256
RECORD_BATCH_BYTES = 16 * 2**20


@dataclass
class EngineStats(RunStats):
    """Timings of one engine run (s)."""

    mode: str = ""
    precision: str = ""
    integrator: str = ""
    threads: int = 0
    n: int = 0  #: agents
    init_s: float = 0.0  #: import + ti.init of this process (paid by its first run only)
    alloc_s: float = 0.0  #: ndarray creation and upload
    compile_s: float = 0.0  #: first-call minus steady-state time of each kernel
    #: the kernels were compiled with Taichi's advanced IR optimisations (`choose_optimization`)
    advanced_optimization: bool = False
    step_s: float = 0.0  #: wall time spent in stepping kernels after compile
    record_s: float = 0.0  #: wall time of record launches, transfers and frame decoding
    steps: int = 0  #: steps taken (of Module I, under the cascade's own generator step)
    arm_steps: int = 0  #: Module II's steps taken (more than ``steps`` with substeps)
    frames: int = 0
    h_min: float = 0.0  #: smallest step of the schedule (s)
    h_max: float = 0.0  #: largest step of the schedule (s)
    extra: dict = field(default_factory=dict)

    derived: ClassVar[tuple[str, ...]] = ("ns_per_agent_step",)

    @property
    def ns_per_agent_step(self) -> float:
        """Stepping wall time per agent and Module II step (ns): Module I's steps, however
        many, are paid inside it."""
        return self.step_s / max(1, self.arm_steps * self.n) * 1e9

    def describe(self) -> str:
        """One line: integrator, mode, precision, threads, steps and where the time went."""
        h = (f"{self.h_min:.3g} s" if self.h_min == self.h_max
             else f"{self.h_min:.3g}..{self.h_max:.3g} s")
        steps = (f"{self.steps} steps of h = {h}" if self.arm_steps == self.steps else
                 f"{self.steps} Module I steps of h = {h}, {self.arm_steps} Module II steps "
                 f"({self.arm_steps / max(1, self.steps):.3g} per Module I step)")
        return (f"taichi ({self.integrator}, {self.mode}, {self.precision}, {self.threads} "
                f"threads): {steps}, "
                f"stepping {self.step_s:.3f} s ({self.ns_per_agent_step:.0f} ns/agent-step), "
                f"recording {self.record_s:.3f} s, compile {self.compile_s:.2f} s"
                f"{' (advanced IR passes)' if self.advanced_optimization else ''}, "
                f"Taichi init {self.init_s:.2f} s")


def choose_mode(prob: Problem) -> str:
    """'serial' or 'parallel' from ``run.engine_mode``, n and the plant (`SERIAL_BELOW_FOR`:
    a swarm of one plant measured apart, else `SERIAL_BELOW`). Both give the same bits."""
    mode = prob.run.engine_mode
    if mode == "auto":
        models = prob.arms.plant.models
        below = SERIAL_BELOW_FOR.get(models[0], SERIAL_BELOW) if len(models) == 1 \
            else SERIAL_BELOW
        return "serial" if prob.n < below else "parallel"
    return mode


def choose_unroll(mode: str, steps: int, advanced: bool) -> int:
    """Steps per launch in parallel mode for a run of ``steps`` steps of Module I
    (`STEPS_PER_LAUNCH` from `UNROLL_FROM_STEPS` on, unless the kernels compile with
    Taichi's ``advanced`` IR passes; else 1); serial mode launches whole sample intervals
    (1). Every choice gives the same bits."""
    long_run = mode == "parallel" and steps >= UNROLL_FROM_STEPS and not advanced
    return STEPS_PER_LAUNCH if long_run else 1


def choose_optimization(n: int, arm_steps: int) -> bool:
    """Whether a run of n agents over ``arm_steps`` steps of Module II is long enough for
    Taichi's advanced IR optimisations (`ADVANCED_FROM_AGENT_STEPS`). It counts for a
    process's first run only (`ensure_runtime`); the two settings gave the same bits in
    every case measured."""
    return n * arm_steps >= ADVANCED_FROM_AGENT_STEPS


def record_batch(prob: Problem, mode: str) -> int:
    """Samples recorded per transfer: many in serial mode (one launch steps and records
    them), one in parallel mode; at most `RECORD_BATCH_BYTES` of records."""
    if mode != "serial":
        return 1
    dims = prob.dims
    per_sample = 8 * (prob.n * agent_record(dims.d, dims.m).size + prob.l * EDGE_RECORD.size)
    return int(max(1, min(RECORD_BATCH_MAX, RECORD_BATCH_BYTES // per_sample,
                          len(prob.time.sample_steps) - 1)))


class TaichiExecutor:
    """One engine run over a `Problem`; `frames()` yields the recorded samples."""

    name: ClassVar[str] = "taichi"
    resumable: ClassVar[bool] = True

    @classmethod
    def check(cls, prob: Problem) -> None:
        """The thread count must lie within `MAX_THREADS_PER_CPU` × this machine's CPUs
        (Taichi hangs creating 10⁵ threads); a fixed step inside the stability bound of the
        integrator's explicit parts over the horizon; the schedule's step count within 32
        bits (`build_schedule` refuses more)."""
        cpus = os.cpu_count() or 1
        run = prob.run
        if run.threads > MAX_THREADS_PER_CPU * cpus:
            raise ScenarioError("run.threads", run.threads,
                                f"must be <= {MAX_THREADS_PER_CPU * cpus} ({MAX_THREADS_PER_CPU} "
                                f"x the {cpus} CPUs of this machine; 0 uses them all)")
        if run.step_policy == "fixed":
            dt = prob.time.dt
            bound = float(np.min(stability_bound(prob, np.array([0.0, prob.time.t_end]))))
            if dt > bound:
                raise ScenarioError(
                    "run.dt", dt,
                    f"exceeds the stability bound {bound:.4g} s of the {run.integrator} "
                    f"integrator's explicit parts (docs/model.md §7); use a smaller dt, "
                    f"dt = \"auto\", or run.step_policy = \"stiffness\"")
        if prob.time.control_every > 0 and scheme(prob).implicit:
            raise ScenarioError(
                "controller.sample_period", prob.controller.sample_period,
                f"a digital controller holds u and τ between its instants; run.arm_scheme = "
                f"\"{run.arm_scheme}\" treats the funnel term implicitly, as a function of the "
                "state: use run.arm_scheme = \"rk4\" (or run.integrator = \"rk4\")")
        if prob.actuation.saturated and scheme(prob).implicit:
            raise ScenarioError(
                "actuation.tau_max", prob.actuation.tau_max,
                f"a clipped torque is not the linear funnel term run.arm_scheme = "
                f"\"{run.arm_scheme}\" solves implicitly: use run.arm_scheme = \"rk4\" "
                "(or run.integrator = \"rk4\")")
        build_schedule(prob)

    def __init__(self, prob: Problem, start: tuple[int, dict[str, np.ndarray]] | None = None,
                 stats: EngineStats | None = None, batch: int | None = None,
                 unroll: int | None = None) -> None:
        """``start`` = (step, state arrays of `state`) continues a checkpointed run; ``batch``
        caps the samples per launch (`record_batch` by default; 1: the state after each
        yielded frame is that frame's); ``unroll``: parallel mode's steps per launch
        (`choose_unroll` by default; the same bits for any)."""
        run = prob.run
        self.prob = prob
        self.schedule = build_schedule(prob)
        info = ensure_runtime(run.precision, run.threads,
                              advanced_optimization=choose_optimization(
                                  prob.n, int(self.schedule.arm_counts.sum())))
        from . import step as kernels  # import after ti.init: the kernels' module
        from .variant import variant

        self.k = kernels
        self.scheme = scheme(prob)  #: the `Scheme`, the kernels' compile-time ``S``
        self.digital = prob.time.control_every > 0
        dims = prob.dims
        arms = prob.arms
        self.variant = variant(dims.d, dims.m, prob.generator.law.name, arms.plant.models,
                               self.digital, prob.sensing.taichi_form,
                               prob.actuation.taichi_form, prob.links.taichi_form,
                               bool(np.array_equal(arms.theta, arms.theta_hat)))
        self.stats = stats if stats is not None else EngineStats()
        self.stats.mode = choose_mode(prob)
        self.stats.precision = run.precision
        self.stats.integrator = run.integrator
        self.stats.threads = info.threads
        self.stats.init_s = info.init_s
        self.stats.advanced_optimization = info.advanced_optimization
        self.stats.n = prob.n
        self.stats.h_min = float(self.schedule.h.min())
        self.stats.h_max = float(self.schedule.h.max())
        self.batch = record_batch(prob, self.stats.mode) if batch is None else batch
        self.unroll = choose_unroll(self.stats.mode, int(self.schedule.counts.sum()),
                                    info.advanced_optimization) if unroll is None else unroll
        t_alloc = time.perf_counter()
        self.arrays = L.allocate(prob, run.precision, self.schedule, self.batch)
        self.start_sample = 0
        #: a continued run yields the samples after its start only (its start sample, even
        #: the one at t = 0 of a run stopped before its first step, is in the file)
        self.resumed = start is not None
        if start is not None:
            self.start_sample = self.schedule.interval_of_tick(start[0])
            npreal = np.float64 if run.precision == "f64" else np.float32
            for name in STATE_NAMES:
                part = np.asarray(start[1][name], dtype=npreal)
                full = np.broadcast_to(part, (3, *part.shape))
                getattr(self.arrays, name).from_numpy(np.ascontiguousarray(full))
            if self.digital:
                held = np.stack([start[1][name] for name in HELD_NAMES]).astype(npreal)
                self.arrays.held.from_numpy(np.ascontiguousarray(held))
            if self.variant.sensor.sampled:
                sensed = np.asarray(start[1][SENSED_NAMES[0]], dtype=npreal)
                self.arrays.sensed.from_numpy(np.ascontiguousarray(sensed))
            if self.variant.links.viewed:
                for name in LINK_NAMES:
                    getattr(self.arrays, name).from_numpy(
                        np.ascontiguousarray(start[1][name], dtype=npreal))
        self.args = self.arrays.pack()
        #: the sample step (``Frame.step``) of the state `state` returns
        self.state_step = int(prob.time.sample_steps[self.start_sample])
        self.stats.alloc_s = time.perf_counter() - t_alloc

    # ------------------------------------------------------------------ kernels

    def warm_up(self) -> None:
        """Compile every kernel this run uses, without advancing the state; sets
        ``stats.compile_s`` (first launch minus a second one)."""
        a = self.arrays
        saved = a.status.to_numpy()
        # With a flag set, every stepping loop skips; the record and prime loops run
        # (they write scratch only).
        blocked = saved.copy()
        blocked[STATUS.flags] = FLAG.nonfinite
        blocked[STATUS.step] = 0

        def launch_blocked() -> float:
            t0 = time.perf_counter()
            a.status.from_numpy(blocked)
            if self.stats.mode == "serial":
                self.k.advance_serial(self.scheme, self.variant, 0, 1, self.args)
            else:
                self.k.step_parallel(self.scheme, self.variant, 0.0, 0.0, 0.0, 0, 1, self.args)
            if self.unroll > 1:
                self.k.steps_parallel(self.scheme, self.variant, self.unroll, 0.0, 0.0, 0, 0,
                                      1, self.args)
            self.k.record(self.variant, 0, 0.0, 0, self.args)
            if not self.scheme.whole_loop:
                self.k.prime(self.variant, 0.0, 0, self.args)
            if self.variant.latches:
                self.k.latch(self.scheme, self.variant, 0.0, 0, 0, self.args)
            self.sync()
            return time.perf_counter() - t0

        first = launch_blocked()  # compile + run
        self.stats.compile_s = max(0.0, first - launch_blocked())
        a.status.from_numpy(saved)

    def advance(self, j0: int, count: int) -> None:
        """Launch sample intervals j0 .. j0 + count − 1 of the schedule (asynchronous:
        `sync` waits). Serial mode also records each interval's end into its slot; parallel
        mode records nothing."""
        if self.stats.mode == "serial":
            self.k.advance_serial(self.scheme, self.variant, j0, count, self.args)
            return
        sch = self.schedule
        for j in range(j0, j0 + count):
            for g in sch.segments_of(j):
                self._segment(g)

    def _segment(self, g: int) -> None:
        """Launch segment g of the schedule, parallel mode: each latching step, and the last
        (it ends on the segment's end itself), launched alone; the steps before it
        ``unroll`` at a time, the rest one at a time."""
        sch, S, V, A, u = self.schedule, self.scheme, self.variant, self.args, self.unroll
        every = self.prob.time.instant_every
        t_a, h, m = float(sch.seg_times[g]), float(sch.h[g]), int(sch.counts[g])
        k0, sub = int(sch.first_step[g]), int(sch.sub[g])
        latches = {int(s): int(sch.latch_tick[g]) + c * every
                   for c, s in enumerate(sch.latches_after(g))}
        s = 0
        for last in sorted({*latches, m - 1}):
            while last - s >= u > 1:
                self.k.steps_parallel(S, V, u, t_a, h, s, k0, sub, A)
                s += u
            for r in range(s, last + 1):
                t1 = float(sch.seg_times[g + 1]) if r == m - 1 else t_a + (r + 1) * h
                self.k.step_parallel(S, V, t_a + r * h, h, t1, k0 + r, sub, A)
            if last in latches:
                self.k.latch(S, V, t1, latches[last], k0 + last + 1, A)
            s = last + 1

    def prime(self) -> None:
        """The cascade's first slope at the start sample (nothing for RK4), and the first
        sampling instant's latch at t = 0 (a resumed run restores what was latched)."""
        j = self.start_sample
        if not self.scheme.whole_loop:
            self.k.prime(self.variant, float(self.schedule.times[j]),
                         int(self.schedule.step_at_sample[j]), self.args)
        if self.variant.latches and j == 0:
            self.k.latch(self.scheme, self.variant, 0.0, 0, 0, self.args)

    @staticmethod
    def sync() -> None:
        """Wait for every launched kernel."""
        import taichi as ti

        ti.sync()

    def derivative(self, t: float) -> dict[str, np.ndarray]:
        """f(t, y) of the current state, per state array ([n, d] or [n, m], float64, named
        as `STATE_NAMES`), with the status of its guards: the engine's right-hand side at
        one instant."""
        self.k.evaluate(self.variant, t, self.args)
        self.sync()
        out = {name: getattr(self.arrays, name).to_numpy()[2].astype(np.float64)
               for name in STATE_NAMES}
        out["status"] = self._status()
        return out

    def _status(self) -> np.ndarray:
        return self.arrays.status.to_numpy()

    def _failure(self, status: np.ndarray) -> Failure:
        arm = int(status[STATUS.arm_stage])
        stage, arm_stage = int(status[STATUS.stage]), arm if arm < NO_CULPRIT else None
        t = self.schedule.time_of(int(status[STATUS.step]), stage, arm_stage)
        flags = int(status[STATUS.flags])
        if flags & FLAG.nonfinite:
            return Failure(t, "non-finite state", agent=int(status[STATUS.agent]))
        if flags & FLAG.generator:
            e = int(status[STATUS.edge])
            i, j = self.prob.edges.ends[e]
            return Failure(t, "generator funnel", edge=e, detail=f"agents {i}-{j}")
        if flags & FLAG.view:
            c = int(status[STATUS.view])
            return view_failure(self.prob, t, c, self._view_value(c, t))
        jnt, m = int(status[STATUS.joint]), self.variant.m
        latched = self.schedule.at_step_start(stage, arm_stage) and self.prob.links.sampled
        hint = tracking_hint(self.prob, t, jnt // m, latched=self._links() if latched else None,
                             explicit=not self.scheme.implicit)
        return tracking_failure(self.prob, t, jnt, hint)

    def _frames(self, j0: int, count: int) -> list[Frame]:
        """Decode record slots 0 .. count − 1 as the samples j0 .. j0 + count − 1."""
        rec = self.variant.record.unpack(self.arrays.agent_rec.to_numpy()[:count].astype(
            np.float64, copy=False))
        erec = EDGE_RECORD.unpack(self.arrays.edge_rec.to_numpy()[:count].astype(
            np.float64, copy=False))
        n, out = self.prob.n, []
        times = self.schedule.times[j0:j0 + count]
        rho_gen = performance(times, self.prob.generator.performance, 1.0)  # [count]
        agents = {k: v for k, v in rec.items() if k != "xhat"}
        for slot in range(count):
            out.append(Frame(
                step=int(self.schedule.ticks[j0 + slot]), time=float(times[slot]),
                **{k: v[slot] for k, v in agents.items()},
                xhat=rec["xhat"][slot].reshape(n, 3, self.variant.m),
                edge_dist=erec["edge_dist"][slot, :, 0], edge_varpi=erec["edge_varpi"][slot, :, 0],
                rho_gen=float(rho_gen[slot]),
                edge_views=erec["edge_views"][slot] if self.variant.links.viewed else None,
            ))
        return out

    def _view_value(self, c: int, t: float) -> float:
        """ϖ (m²) of own view c (directed edge 2e + end) from the state in buffer 0 and the
        view held, at t (s): where the guard found it outside its funnel."""
        e, end = divmod(c, 2)
        phi = self.arrays.phi.to_numpy()[0].astype(np.float64)
        view = view_positions(t, self._links(), self.prob.links, self.prob.edges.ends)[c]
        d = phi[self.prob.edges.ends[e, end]] - view
        return float(d @ d - self.prob.edges.delta[e] ** 2)

    def _links(self) -> dict[str, np.ndarray]:
        """The link state held now (`LINK_NAMES`, float64), as the reference holds it."""
        return {name: getattr(self.arrays, name).to_numpy().astype(np.float64)
                for name in LINK_NAMES}

    def _record(self, j: int) -> list[Frame]:
        """Record sample j (the current state) into slot 0 and decode it."""
        self.k.record(self.variant, 0, float(self.schedule.times[j]),
                      int(self.schedule.step_at_sample[j]), self.args)
        self.sync()
        status = self._status()
        if status[STATUS.flags]:
            raise SimulationError(self._failure(status))
        return self._frames(j, 1)

    def _batches(self, j: int) -> Iterator[tuple[int, int]]:
        """(first interval, count) of each launch from sample j: at most `batch` intervals,
        and a batch ends at every sample where the run may checkpoint (`state` must then
        be that sample's state)."""
        marks = self.prob.time.checkpoint_marks(self.prob.record.checkpoint_every)
        last = self.schedule.intervals
        while j < last:
            end = min(last, j + self.batch)
            for e in range(j + 1, end):
                if marks[e] > marks[e - 1]:
                    end = e
                    break
            yield j, end - j
            j = end

    # ------------------------------------------------------------------ the run

    def frames(self) -> Iterator[Frame]:
        """Yield a frame at every sample; raise `SimulationError` on a guard."""
        self.warm_up()
        stats, sch = self.stats, self.schedule
        t0 = time.perf_counter()
        self.prime()
        status = self._status()
        stats.step_s += time.perf_counter() - t0
        if status[STATUS.flags]:
            raise SimulationError(self._failure(status))
        if not self.resumed:
            t0 = time.perf_counter()
            frames = self._record(0)
            stats.record_s += time.perf_counter() - t0
            stats.frames += 1
            yield frames[0]
        first = sch.step_at_sample
        for j0, count in self._batches(self.start_sample):
            t0 = time.perf_counter()
            self.advance(j0, count)
            self.state_step = int(self.prob.time.sample_steps[j0 + count])
            status = self._status()
            stats.step_s += time.perf_counter() - t0
            # records written by this launch before a failure (parallel mode records after)
            done = int(status[STATUS.samples]) if self.stats.mode == "serial" else 0
            t0 = time.perf_counter()
            if status[STATUS.flags]:
                stats.steps += max(0, int(status[STATUS.step]) - int(first[j0]))
                stats.arm_steps += max(0, sch.arm_steps_before(int(status[STATUS.step]))
                                       - sch.arm_steps_before(int(first[j0])))
                frames = self._frames(j0 + 1, done) if done else []
            else:
                stats.steps += int(first[j0 + count] - first[j0])
                stats.arm_steps += (sch.arm_steps_before(int(first[j0 + count]))
                                    - sch.arm_steps_before(int(first[j0])))
                frames = (self._frames(j0 + 1, count) if self.stats.mode == "serial"
                          else self._record(j0 + count))
            stats.record_s += time.perf_counter() - t0
            for frame in frames:
                stats.frames += 1
                yield frame
            if status[STATUS.flags]:
                raise SimulationError(self._failure(status))

    def state(self) -> dict[str, np.ndarray]:
        """The current state (buffer 0) as float64 arrays by name (`State.named`):
        everything a step reads that changes (the rest is the `Problem`; the disturbance
        is a function of time, and a random draw a function of the seed and its instant). It
        is the state of the last frame yielded (batches end where a run may checkpoint). A
        digital controller adds its held output (`HELD_NAMES`), a sampled sensor its held
        reading (`SENSED_NAMES`), sampled links their state (`LINK_NAMES`)."""
        out = {name: getattr(self.arrays, name).to_numpy()[0].astype(np.float64)
               for name in STATE_NAMES}
        if self.digital:  # the zero-order hold's output, latched at the last control instant
            out.update(zip(HELD_NAMES, self.arrays.held.to_numpy().astype(np.float64),
                           strict=True))
        if self.variant.sensor.sampled:  # the sensor's reading, latched at its last instant
            out[SENSED_NAMES[0]] = self.arrays.sensed.to_numpy().astype(np.float64)
        if self.variant.links.viewed:  # the messages held, in flight and counted; the history
            out.update(self._links())
        return out
