"""The reference executor: the closed loop of `engine.model` on scipy's adaptive solvers.

It drives the public `scipy.integrate` solver class that ``solve_ivp(method=...)`` uses
(DOP853 by default) step by step, so that frames stream out on the sample grid through the solver's
dense output, and every accepted step is checked against the funnels. A failed step raises
`SimulationError` with the solver's message; a funnel crossed inside a step is located by
root finding on the dense output and reported with time, edge or agent and joint.

Continuous delayed links [D12] are integrated by the method of steps: every accepted
step's dense output is kept (`SolverPast`) and the views read φ_j(t − τ) from it, the
solver's steps no longer than the shortest delay, so a stage never reads the step it is in.
"""

from __future__ import annotations

import time as _time
from bisect import bisect_left
from collections.abc import Iterator
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import scipy.integrate as si
from scipy.optimize import brentq

from .. import model
from ..errors import Failure, ScenarioError, SimulationError
from ..frames import Frame
from ..model.closed_loop import views_at
from ..model.controller import surface, tracking_margin
from ..model.generator import (
    edge_signals,
    generator_margin,
    generator_terms,
    generator_velocity,
    own_views,
)
from ..model.links import LINK_NAMES, receivers_senders, senders_at, view_positions
from ..model.links import at_instant as links_at_instant
from ..model.sensing import measure
from ..problem import Problem
from ..resources import check_dense_matrices
from ..state import State
from .base import RunStats, joint_of, tracking_failure, tracking_hint, view_ends, view_failure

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
        """Checkpoints need a resumable executor: the solver's state is not restorable. An
        implicit method's dense Jacobian must fit in memory (`resources.check_dense_matrices`)."""
        if prob.record.checkpoint_every > 0:
            raise ScenarioError("record.checkpoint_every", prob.record.checkpoint_every,
                                "checkpoints need run.backend = 'taichi' (the adaptive solver's "
                                "internal state cannot be resumed bit for bit)")
        check_dense_matrices(prob.run.method, prob.dims)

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
             latched: model.Latched | None = None) -> Frame:
    """Build a `Frame` from the packed state y (`State.flat`) at time t (``latched``: what
    is held at t, as `model.closed_loop`)."""
    phi, q, dq, xhat = _unpack(y, prob)
    cl = model.closed_loop(t, phi, q, dq, xhat, prob, latched)
    e = edge_signals(phi, t, prob.edges, prob.generator)  # the true edges'
    views = messages = None
    if cl.views is not None:
        views = np.stack([v.varpi for v in cl.views], axis=1)
        messages = np.zeros((prob.n, 2))  # continuous links send no messages
        if latched.links is not None:
            messages = np.stack([latched.links["msg_lost"], latched.links["msg_cut"]], axis=1)
    return Frame(
        step=step, time=t, phi=phi.copy(), sigma=cl.sigma, q=q.copy(), dq=dq.copy(),
        xhat=xhat.copy(), x3=cl.x3, s=cl.s, rho=cl.rho, u=cl.u, tau=cl.tau,
        edge_dist=e.dist, edge_varpi=e.varpi, rho_gen=e.rho, edge_views=views,
        messages=messages,
    )


def margins(prob: Problem, t: float, y: np.ndarray, latched: model.Latched | None = None
            ) -> tuple[np.ndarray, np.ndarray]:
    """Funnel margins at (t, y): generator = `generator_margin` per edge [l], or under
    sampled links per own view [2l] (directed edge 2e + end, [D12]), and tracking [n, m] =
    1 − |s|/ϱ. Both are > 0 inside the funnels; NaN for a non-finite state. A law without a
    generator funnel (the gradient law) has margins +inf (NaN if non-finite)."""
    phi, _q, _dq, xhat = _unpack(y, prob)
    views = views_at(t, prob, latched)
    sigma, true, own = generator_terms(phi, t, prob.edges, prob.generator, views)
    if own is not None:
        gen = np.stack([generator_margin(v.Lam, prob.edges) for v in own], axis=1).ravel()
        lam = np.stack([v.Lam for v in own], axis=1).ravel()
    else:
        lam = true.Lam
        gen = generator_margin(lam, prob.edges)
    if not prob.generator.law.funnel:  # no generator funnel to guard
        gen = np.where(np.isfinite(lam), np.inf, np.nan)
    ctl = prob.controller
    s = surface(phi, sigma, xhat[:, 0], xhat[:, 1], ctl.lam)
    return gen, tracking_margin(s, model.performance(t, ctl.performance, ctl.rho0))


def _min_margin(prob: Problem, t: float, y: np.ndarray,
                latched: model.Latched | None = None) -> float:
    gen, trk = margins(prob, t, y, latched)
    return float(min(gen.min(), trk.min()))


def locate_failure(prob: Problem, t: float, y: np.ndarray,
                   latched: model.Latched | None = None) -> Failure:
    """Which constraint fails at (t, y): non-finite state, generator edge (under sampled
    links: an agent's own view of it) or tracking joint.

    Like the engine, it names the smallest failing id (edge e, directed edge 2e + end, or
    joint m i + j).
    """
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        return _locate(prob, t, y, latched)


def _locate(prob: Problem, t: float, y: np.ndarray, latched: model.Latched | None) -> Failure:
    phi, q, dq, xhat = _unpack(y, prob)
    bad = ~np.isfinite(y.reshape(-1))
    if bad.any():
        per_agent = np.concatenate([
            (~np.isfinite(phi)).any(1)[:, None], (~np.isfinite(q)).any(1)[:, None],
            (~np.isfinite(dq)).any(1)[:, None], (~np.isfinite(xhat)).any((1, 2))[:, None]], 1)
        return Failure(t, "non-finite state", agent=int(np.argmax(per_agent.any(1))))
    gen, trk = margins(prob, t, y, latched)
    bad_edges = ~(gen > 0)
    if bad_edges.any():
        c = int(np.argmax(bad_edges))
        if prob.links.viewed:
            return view_failure(prob, t, c, _view_value(prob, t, y, latched, c))
        i, j = prob.edges.ends[c]
        return Failure(t, "generator funnel", edge=c, detail=f"agents {i}-{j}")
    k = int(np.argmax(~(trk > 0).ravel()))
    links = latched.links if latched is not None else None
    hint = tracking_hint(prob, t, k // prob.dims.m, latched=links, explicit=False)
    return tracking_failure(prob, t, k, hint)


def solver_failure(prob: Problem, t: float, y: np.ndarray, latched: model.Latched | None,
                   why: str) -> Failure:
    """The solver's own failure (``why``, its message) at its last accepted state (t, y),
    naming the funnel nearest its boundary there with its margin.

    A solver gives up where a log barrier steepens without bound, on its funnel's boundary.
    When that margin is within the solver's own accuracy (≤ run.rtol) the state is on the
    boundary as far as the solver can tell, and the failure is that funnel's (its kind);
    otherwise it stays the solver's ("solver").
    """
    why = why.rstrip(". ")  # scipy's message ends a sentence; ours go on after it
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        gen, trk = margins(prob, t, y, latched)
    gen, trk = np.where(np.isnan(gen), np.inf, gen), np.where(np.isnan(trk), np.inf, trk)
    least = float(min(gen.min(), trk.min()))
    if not np.isfinite(least):
        return Failure(t, "solver", detail=why)
    if trk.min() <= gen.min():
        kind, what, where = "tracking funnel", "tracking", joint_of(prob, int(np.argmin(trk)))
    elif not prob.links.viewed:  # one margin per edge
        e = int(np.argmin(gen))
        kind, what, where = "generator funnel", "generator", {"edge": e}
    else:  # one per directed edge 2e + end, [D12]
        e, holder, _other = view_ends(prob, int(np.argmin(gen)))
        kind, what = "own view funnel", f"agent {holder}'s own view"
        where = {"edge": e, "agent": holder}
    rtol = prob.run.rtol
    if least <= rtol:
        return Failure(t, kind, **where, detail=f"{why}; on the funnel's boundary within "
                                                f"rtol = {rtol:g}: margin {least:.3g}")
    return Failure(t, "solver", **where,
                   detail=f"{why}; the nearest funnel: {what}, margin {least:.3g}")


def _view_value(prob: Problem, t: float, y: np.ndarray, latched: model.Latched | None,
                c: int) -> float:
    """ϖ of own view c (directed edge 2e + end) at (t, y) (m²)."""
    phi = _unpack(y, prob)[0]
    views = views_at(t, prob, latched)
    own = own_views(phi, t, prob.edges, prob.generator, views)
    return float(own[c % 2].varpi[c // 2])


def _unpack(y: np.ndarray, prob: Problem) -> tuple[np.ndarray, ...]:
    """(φ, q, q̇, x̂) views into the packed y."""
    x = State.from_flat(y, prob.dims)
    return x.phi, x.q, x.dq, x.xhat


#: Continuous delayed links: the reference restarts at t = k τ for k up to this, for each
#: distinct delay τ: where the past's first kinks (φ_j(s) constant before s = 0) reach the
#: loop, each one derivative smoother than the last.
KINKS = 3


def event_ticks(prob: Problem) -> np.ndarray:
    """[K] sorted ticks of every sampling instant in [0, n_steps]: control, sensor, the
    links' sends and their arrivals on every directed edge (the reference restarts its
    solver at each; the engine ends a step on every multiple of `TimeGrid.instant_every`,
    which they all are); under continuous links the first `KINKS` multiples of each delay
    (the engine's history entries are its own, not instants of the model). Tick 0 leads
    whenever there is any: the solver's segments run between consecutive ticks."""
    grid, links = prob.time, prob.links
    end = grid.n_steps
    ticks = [np.zeros(0, np.int64)]
    for every in (grid.control_every, grid.sense_every):
        if every > 0:
            ticks.append(np.arange(0, end + 1, every, dtype=np.int64))
    if links.sampled:  # each agent's sends, and their arrivals on each directed edge
        senders = receivers_senders(prob.edges.ends)[1]
        for offset in np.unique(np.concatenate([links.phase,
                                                links.delay + links.phase[senders]])):
            ticks.append(np.arange(int(offset), end + 1, links.every, dtype=np.int64))
    elif links.viewed:
        for delay in np.unique(links.delay):
            kinks = int(delay) * np.arange(1, KINKS + 1, dtype=np.int64)
            ticks.append(kinks[kinks <= end])
    out = np.unique(np.concatenate(ticks))
    return out if len(out) == 0 or out[0] == 0 else np.insert(out, 0, 0)  # segments from 0


class SolverPast:
    """The past of φ under continuous delayed links (`links.Past`): φ(0) for s ≤ 0, then the
    dense output of every accepted solver step, the steps older than ``keep`` s before the
    newest dropped as they fall out of reach (the method of steps).

    Parameters
    ----------
    phi0 : array of shape [n, d]
        φ(0) (m).
    keep : float
        How far back a view may read (s): the longest delay, with room.
    """

    def __init__(self, phi0: np.ndarray, keep: float) -> None:
        self.phi0 = phi0.copy()
        self.keep = keep
        self.ends: list[float] = []  # each step's end time, ascending
        self.dense: list = []  # its dense output

    def add(self, t_end: float, dense) -> None:
        """Keep the dense output of the step that ended at ``t_end`` (s)."""
        self.ends.append(t_end)
        self.dense.append(dense)
        if len(self.ends) > 64 and self.ends[len(self.ends) // 2] < t_end - self.keep:
            cut = bisect_left(self.ends, t_end - self.keep)
            del self.ends[:cut], self.dense[:cut]

    def __call__(self, s: float) -> np.ndarray:
        """φ [n, d] at s (s)."""
        if not s > 0:
            return self.phi0
        k = min(bisect_left(self.ends, s), len(self.ends) - 1)
        n, d = self.phi0.shape
        return self.dense[k](s)[: n * d].reshape(n, d)


def latch(prob: Problem, tick: int, y: np.ndarray,
          latched: model.Latched | None) -> model.Latched:
    """What is held after sampling instant ``tick`` from the state y there: the sensor's
    reading, then the links' sends and arrivals, then a digital controller's output (the
    engine's order); what is not due at this tick is kept."""
    grid, t = prob.time, tick * prob.time.dt
    prev = latched or model.Latched()
    x = State.from_flat(y, prob.dims)
    sensed = prev.sensed
    if grid.sense_every > 0 and tick % grid.sense_every == 0:
        sensed = measure(x.q, tick // grid.sense_every, prob.sensing)
    links = prev.links
    if prob.links.sampled:
        if links is None:
            links = {k: v for k, v in prob.initial.held.items() if k in LINK_NAMES}
        sigma = None  # what a send carries: ς with the views held before the instant
        if senders_at(tick, prob.links).any():
            views = view_positions(t, links, prob.links, prob.edges.ends)
            sigma = generator_velocity(x.phi, t, prob.edges, prob.generator, views)
        links = links_at_instant(tick, grid.dt, x.phi, sigma, links, prob.links, prob.edges)
    out = model.Latched(prev.control, sensed, links, prev.past)
    if grid.control_every > 0 and tick % grid.control_every == 0:
        out = model.Latched(model.control(t, y, prob, out), sensed, links, prev.past)
    return out


def simulate_reference(prob: Problem, stats: SolverStats | None = None) -> Iterator[Frame]:
    """Yield the frames of ``prob`` on its sample grid, integrated by the reference solver.

    Continuous control, exact sensing and exact links integrate [0, T] with one solver.
    Otherwise the solver restarts at every sampling instant t_k (`event_ticks`), where
    `latch` updates what is held: a digital controller's output (u, τ) (`model.control`),
    held until its next instant; a sampled sensor's reading [D13]; the links' sends and
    arrivals [D12]. A sample at t_k shows the new values (the holds are right-continuous).

    Raises `SimulationError` after the last good frame when a funnel is crossed, a state
    goes non-finite or the solver fails.
    """
    run, grid = prob.run, prob.time
    stats = stats if stats is not None else SolverStats()
    stats.method = run.method
    times, steps = grid.sample_times, grid.sample_steps
    y = prob.initial.flat()
    instants = event_ticks(prob)
    ends = [int(t) for t in instants[1:] if t < grid.n_steps] + [grid.n_steps]
    start = _time.perf_counter()
    past = None
    if prob.links.continuous:  # the method of steps: views read the solver's own past
        longest = float(prob.links.delay.max()) * prob.links.tick
        past = SolverPast(prob.initial.phi, 2.0 * longest + 1e-3)
    first = model.Latched(past=past) if past is not None else None
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        latched = latch(prob, 0, y, first) if len(instants) else first
        if not _min_margin(prob, 0.0, y, latched) > 0:
            raise SimulationError(locate_failure(prob, 0.0, y, latched))
        tick_a, k, h = 0, 0, None
        for tick_b in ends:
            if tick_a > 0:  # what is latched may jump (ς with new views): check at once
                latched = latch(prob, tick_a, y, latched)
                if not _min_margin(prob, tick_a * grid.dt, y, latched) > 0:
                    raise SimulationError(locate_failure(prob, tick_a * grid.dt, y, latched))
            t_a, t_b = tick_a * grid.dt, float(times[-1]) if tick_b == grid.n_steps \
                else tick_b * grid.dt
            y, h = yield from _segment(prob, stats, t_a, t_b, y, latched, times, steps, k,
                                       start, h)
            k = int(np.searchsorted(times, t_b - 1e-12 * max(1.0, t_b)))
            tick_a = tick_b
        if len(instants) and instants[-1] == grid.n_steps:
            latched = latch(prob, grid.n_steps, y, latched)  # the last sample is an instant
        yield frame_at(prob, int(steps[-1]), float(times[-1]), y, latched)
    stats.wall_s = _time.perf_counter() - start


def _segment(prob: Problem, stats: SolverStats, t_a: float, t_b: float, y_a: np.ndarray,
             latched: model.Latched | None, times: np.ndarray, steps: np.ndarray, k: int,
             start: float, h: float | None = None):
    """Integrate [t_a, t_b] from y_a with ``latched`` fixed; yield the frames of the samples
    times[k:] in [t_a, t_b) and return (the state at t_b, the step the solver would take
    next) (a generator's return value).

    ``h``: the step the previous segment's solver would have taken next (s), the first
    step of this one (clipped to the segment) instead of scipy's starting guess, which
    costs an evaluation at every restart. The dense output of a step is built only where
    something reads it: the past of continuous links, a sample inside the step, a crossing
    to locate."""
    run = prob.run

    def fun(t: float, y: np.ndarray) -> np.ndarray:
        return model.rhs(t, y, prob, latched)

    def before_end(tk: float) -> bool:
        return tk < t_b - 1e-12 * max(1.0, t_b)

    def sample_due(k: int, t: float) -> bool:  # sample k lies in the step that ended at t
        return k < len(times) and times[k] <= t + 1e-12 * max(1.0, t) and before_end(times[k])

    def frame(k: int, y: np.ndarray) -> Frame:
        return frame_at(prob, int(steps[k]), float(times[k]), y, latched)

    def least(t: float, y: np.ndarray) -> float:
        return _min_margin(prob, t, y, latched)

    if k < len(times) and abs(times[k] - t_a) <= 1e-12 * max(1.0, t_a):
        yield frame(k, y_a)
        k += 1
    past = latched.past if latched is not None else None
    options = {}
    if past is not None:  # no step longer than the shortest delay: its stages read the past
        options["max_step"] = float(prob.links.delay.min()) * prob.links.tick
    if h is not None:  # (LSODA keeps no next step to pass on: it guesses its own)
        options["first_step"] = min(h, t_b - t_a, options.get("max_step", np.inf))
    solver = SOLVERS[run.method](fun, t_a, y_a, t_b, rtol=run.rtol, atol=run.atol, **options)
    nfev0 = stats.nfev
    while True:
        message = solver.step()
        if solver.status == "failed":
            stats.wall_s = _time.perf_counter() - start
            raise SimulationError(solver_failure(prob, solver.t, solver.y, latched,
                                                 f"{run.method}: {message}"))
        stats.steps += 1
        stats.nfev = nfev0 + solver.nfev
        t_new = solver.t
        dense = solver.dense_output() if past is not None or sample_due(k, t_new) else None
        if past is not None:
            past.add(t_new, dense)
        if not least(t_new, solver.y) > 0:
            dense = dense or solver.dense_output()
            t_fail = _crossing_time(least, dense, solver.t_old, t_new)
            while k < len(times) and times[k] < t_fail and before_end(times[k]):
                yield frame(k, dense(times[k]))
                k += 1
            stats.wall_s = _time.perf_counter() - start
            raise SimulationError(_at(locate_failure(prob, t_new, solver.y, latched), t_fail))
        while sample_due(k, t_new):
            yield frame(k, dense(float(times[k])))
            k += 1
        if solver.status == "finished":
            return solver.y, getattr(solver, "h_abs", None)


def _at(failure: Failure, t: float) -> Failure:
    failure.time = t
    return failure


def _crossing_time(least, dense, t0: float, t1: float) -> float:
    """First time in [t0, t1] where the smallest funnel margin ``least(t, y)`` reaches 0
    (bisection on the dense output)."""
    def f(t: float) -> float:
        m = least(t, dense(t))
        return m if np.isfinite(m) else -1.0

    if f(t0) <= 0:
        return t0
    return float(brentq(f, t0, t1, xtol=1e-12))
