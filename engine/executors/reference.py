"""The reference executor: the closed loop of `engine.model` on scipy's adaptive solvers.

It drives the public `scipy.integrate` solver class that ``solve_ivp(method=...)`` uses
(DOP853 by default) step by step, so that frames stream out on the sample grid through the solver's
dense output, and every accepted step is checked against the funnels. A failed step raises
`SimulationError` with the solver's message; a funnel crossed inside a step is located by
root finding on the dense output and reported with time, edge or agent and joint.
"""

from __future__ import annotations

import time as _time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import scipy.integrate as si
from scipy.optimize import brentq

from .. import model
from ..errors import Failure, ScenarioError, SimulationError
from ..frames import Frame
from ..model.generator import generator_margin, generator_velocity
from ..model.sensing import measure
from ..problem import Problem
from ..state import State
from .base import RunStats, held_hint

#: ``run.method`` → the public scipy solver class (what ``solve_ivp(method=...)`` uses).
SOLVERS: dict[str, type[si.OdeSolver]] = {
    "DOP853": si.DOP853, "RK45": si.RK45, "RK23": si.RK23, "Radau": si.Radau, "BDF": si.BDF,
    "LSODA": si.LSODA,
}


@dataclass
class SolverStats(RunStats):
    """Work done by the reference solver."""

    method: str = ""
    steps: int = 0  #: accepted steps
    nfev: int = 0  #: right-hand-side evaluations
    wall_s: float = 0.0  #: wall time of the integration (s)

    def describe(self) -> str:
        """One line: method, steps, evaluations, time."""
        return (f"reference {self.method}: {self.steps} steps, {self.nfev} RHS evaluations, "
                f"{self.wall_s:.3f} s integrating")


class ReferenceExecutor:
    """The problem on scipy's adaptive solver; `frames()` yields the recorded samples."""

    name: ClassVar[str] = "reference"
    resumable: ClassVar[bool] = False

    @classmethod
    def check(cls, prob: Problem) -> None:
        """Checkpoints need a resumable executor: the solver's state is not restorable."""
        if prob.record.checkpoint_every > 0:
            raise ScenarioError("record.checkpoint_every", prob.record.checkpoint_every,
                                "checkpoints need run.backend = 'taichi' (the adaptive solver's "
                                "internal state cannot be resumed bit for bit)")

    def __init__(self, prob: Problem, start: tuple[int, dict[str, np.ndarray]] | None = None,
                 stats: SolverStats | None = None) -> None:
        if start is not None:
            raise ScenarioError("run.backend", self.name, "cannot resume (not resumable)")
        self.prob = prob
        self.stats = stats if stats is not None else SolverStats()

    def frames(self) -> Iterator[Frame]:
        """Yield the frames on the sample grid; raise `SimulationError` on a guard."""
        return simulate_reference(self.prob, self.stats)

    def state(self) -> dict[str, np.ndarray]:
        """Not available: the adaptive solver cannot be restarted bit for bit."""
        raise NotImplementedError("the reference executor is not resumable")


def frame_at(prob: Problem, step: int, t: float, y: np.ndarray,
             held: model.Held | None = None, sensed: np.ndarray | None = None) -> Frame:
    """Build a `Frame` from the packed state y (`State.flat`) at time t (``held``: the
    digital controller's output in force at t; ``sensed``: the sensor's held y; as
    `model.closed_loop`)."""
    phi, q, dq, xhat = _unpack(y, prob)
    cl = model.closed_loop(t, phi, q, dq, xhat, prob, held, sensed)
    e = cl.edges
    return Frame(
        step=step, time=t, phi=phi.copy(), sigma=cl.sigma, q=q.copy(), dq=dq.copy(),
        xhat=xhat.copy(), x3=cl.x3, s=cl.s, rho=cl.rho, u=cl.u, tau=cl.tau,
        edge_dist=e.dist, edge_varpi=e.varpi, rho_gen=e.rho,
    )


def margins(prob: Problem, t: float, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Funnel margins at (t, y): generator [l] = `generator_margin` and
    tracking [n, m] = 1 − |s|/ϱ. Both are > 0 inside the funnels; NaN for a non-finite state.
    A law without a generator funnel (the gradient law) has margins +inf (NaN if
    non-finite)."""
    phi, _q, _dq, xhat = _unpack(y, prob)
    sigma, e = generator_velocity(phi, t, prob.edges, prob.generator)
    gen = generator_margin(e.Lam, prob.edges)
    if not prob.generator.law.funnel:  # no generator funnel to guard
        gen = np.where(np.isfinite(e.varpi), np.inf, np.nan)
    ctl = prob.controller
    s = (xhat[:, 1] - sigma) + ctl.lam * (xhat[:, 0] - phi)
    rho = model.performance(t, ctl.performance, ctl.rho0)
    return gen, 1.0 - np.abs(s) / rho


def _min_margin(prob: Problem, t: float, y: np.ndarray) -> float:
    gen, trk = margins(prob, t, y)
    return float(min(gen.min(), trk.min()))


def locate_failure(prob: Problem, t: float, y: np.ndarray) -> Failure:
    """Which constraint fails at (t, y): non-finite state, generator edge or tracking joint.

    Like the engine, it names the smallest failing id (edge e, or joint m i + j).
    """
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        return _locate(prob, t, y)


def _locate(prob: Problem, t: float, y: np.ndarray) -> Failure:
    phi, q, dq, xhat = _unpack(y, prob)
    bad = ~np.isfinite(y.reshape(-1))
    if bad.any():
        per_agent = np.concatenate([
            (~np.isfinite(phi)).any(1)[:, None], (~np.isfinite(q)).any(1)[:, None],
            (~np.isfinite(dq)).any(1)[:, None], (~np.isfinite(xhat)).any((1, 2))[:, None]], 1)
        return Failure(t, "non-finite state", agent=int(np.argmax(per_agent.any(1))))
    gen, trk = margins(prob, t, y)
    bad_edges = ~(gen > 0)
    if bad_edges.any():
        e = int(np.argmax(bad_edges))
        i, j = prob.edges.ends[e]
        return Failure(t, "generator funnel", edge=e, detail=f"agents {i}-{j}")
    k = int(np.argmax(~(trk > 0).ravel()))
    hint = held_hint(prob) if prob.time.control_every > 0 else ""
    m = prob.dims.m
    return Failure(t, "tracking funnel", agent=k // m, joint=k % m, detail=hint)


def _unpack(y: np.ndarray, prob: Problem) -> tuple[np.ndarray, ...]:
    """(φ, q, q̇, x̂) views into the packed y."""
    x = State.from_flat(y, prob.dims)
    return x.phi, x.q, x.dq, x.xhat


def simulate_reference(prob: Problem, stats: SolverStats | None = None) -> Iterator[Frame]:
    """Yield the frames of ``prob`` on its sample grid, integrated by the reference solver.

    Continuous control and exact sensing integrate [0, T] with one solver. Otherwise the
    solver restarts at every sampling instant t_k (`TimeGrid.instant_ticks`): a digital
    controller (``controller.sample_period`` > 0) computes its output (u, τ) there
    (`model.control`) and holds it until t_{k+1}, and a sampled sensor [D13] reads its y
    there (`sensing.measure`, instant k); a sample at t_k shows the new values (the holds
    are right-continuous).

    Raises `SimulationError` after the last good frame when a funnel is crossed, a state
    goes non-finite or the solver fails.
    """
    run, grid = prob.run, prob.time
    stats = stats if stats is not None else SolverStats()
    stats.method = run.method
    times, steps = grid.sample_times, grid.sample_steps
    x0 = prob.initial
    y = x0.flat()
    digital, sampled = grid.control_every > 0, prob.sensing.sampled
    # segment ends: the sampling instants, or just the horizon
    ends = grid.instant_ticks[1:] * grid.dt
    ends = np.append(ends[ends < grid.t_end - 1e-12 * grid.t_end], float(times[-1]))

    def latched(k_instant: int, t: float, y: np.ndarray):
        held = model.control(t, y, prob) if digital else None
        sensed = None
        if sampled:
            sensed = measure(State.from_flat(y, prob.dims).q, k_instant, prob.sensing)
        return held, sensed

    start = _time.perf_counter()
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        if not _min_margin(prob, 0.0, y) > 0:
            raise SimulationError(locate_failure(prob, 0.0, y))
        t_a, k = 0.0, 0
        held, sensed = None, None
        for instant, t_b in enumerate(ends.tolist()):
            held, sensed = latched(instant, t_a, y)
            segment = _segment(prob, stats, t_a, float(t_b), y, held, sensed, times, steps, k,
                               start)
            y = yield from segment
            k = int(np.searchsorted(times, t_b - 1e-12 * max(1.0, t_b)))
            t_a = float(t_b)
        if grid.instant_every > 0 and grid.n_steps % grid.instant_every == 0:
            # the last sample is a sampling instant
            held, sensed = latched(grid.n_steps // grid.instant_every, t_a, y)
        yield frame_at(prob, int(steps[-1]), float(times[-1]), y, held, sensed)
    stats.wall_s = _time.perf_counter() - start


def _segment(prob: Problem, stats: SolverStats, t_a: float, t_b: float, y_a: np.ndarray,
             held: model.Held | None, sensed: np.ndarray | None, times: np.ndarray,
             steps: np.ndarray, k: int, start: float):
    """Integrate [t_a, t_b] from y_a with ``held`` and ``sensed`` fixed; yield the frames of
    the samples times[k:] in [t_a, t_b) and return the state at t_b (a generator's return
    value)."""
    run = prob.run

    def fun(t: float, y: np.ndarray) -> np.ndarray:
        return model.rhs(t, y, prob, held, sensed)

    def before_end(tk: float) -> bool:
        return tk < t_b - 1e-12 * max(1.0, t_b)

    def frame(k: int, y: np.ndarray) -> Frame:
        return frame_at(prob, int(steps[k]), float(times[k]), y, held, sensed)

    if k < len(times) and abs(times[k] - t_a) <= 1e-12 * max(1.0, t_a):
        yield frame(k, y_a)
        k += 1
    solver = SOLVERS[run.method](fun, t_a, y_a, t_b, rtol=run.rtol, atol=run.atol)
    nfev0 = stats.nfev
    while True:
        message = solver.step()
        if solver.status == "failed":
            stats.wall_s = _time.perf_counter() - start
            raise SimulationError(Failure(solver.t, "solver", detail=f"{run.method}: {message}"))
        stats.steps += 1
        stats.nfev = nfev0 + solver.nfev
        t_new = solver.t
        dense = solver.dense_output()
        if not _min_margin(prob, t_new, solver.y) > 0:
            t_fail = _crossing_time(prob, dense, solver.t_old, t_new)
            while k < len(times) and times[k] < t_fail and before_end(times[k]):
                yield frame(k, dense(times[k]))
                k += 1
            stats.wall_s = _time.perf_counter() - start
            raise SimulationError(_at(locate_failure(prob, t_new, solver.y), t_fail))
        while (k < len(times) and times[k] <= t_new + 1e-12 * max(1.0, t_new)
               and before_end(times[k])):
            yield frame(k, dense(float(times[k])))
            k += 1
        if solver.status == "finished":
            return solver.y


def _at(failure: Failure, t: float) -> Failure:
    failure.time = t
    return failure


def _crossing_time(prob: Problem, dense, t0: float, t1: float) -> float:
    """First time in [t0, t1] where the smallest funnel margin reaches 0 (bisection)."""
    def f(t: float) -> float:
        m = _min_margin(prob, t, dense(t))
        return m if np.isfinite(m) else -1.0

    if f(t0) <= 0:
        return t0
    return float(brentq(f, t0, t1, xtol=1e-12))
