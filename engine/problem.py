"""Scenario → Problem: every array both executors need, resolved and checked once.

A `Problem` is composed of small frozen parts:
- the model's parameters (`EdgeArrays`, `GeneratorParams`, `ArmParams`, `ObserverGains`,
  `ControllerParams`, from `engine.model.params`);
- the initial `State` and the `TimeGrid`;
- the graph certificate, the stiffness estimate, and the run, record and metrics
  settings of the scenario.

Executors, the writer and the analysis read these parts and never the scenario itself.
Building a Problem performs every cross-field check of the scenario and raises
`ScenarioError` before any compute starts. Checks that depend on the executor (a fixed
step's stability bound, checkpoints) are the executor's own (`Executor.check`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .arms import plant_rows
from .config.arrays import per_agent, shaped
from .config.schema import MetricsConfig, RecordConfig, RunConfig, Scenario
from .errors import ScenarioError
from .graph.certificate import Certificate
from .graph.incidence import incidence_csr
from .graph.resolve import ResolvedGraph, check_distances, resolve_graph
from .model import rng
from .model.controller import surface
from .model.generator import generator_velocity
from .model.laws import law_of
from .model.links import initial_views
from .model.params import (
    ActuationParams,
    ArmParams,
    ControllerParams,
    Disturbance,
    EdgeArrays,
    GeneratorParams,
    LinkParams,
    ObserverGains,
    Performance,
    SensingParams,
)
from .model.rng import seed_key
from .model.stiffness import Stiffness, estimate_stiffness
from .resources import check_link_state, check_memory
from .state import Dims, State

#: `run.dt = "auto"` takes this fraction of RK4's stability bound.
AUTO_DT_FRACTION = 0.25
#: Steps of the sample grid (t_end / dt) must stay below this: step indices are 32-bit.
MAX_TICKS = 2**31 - 1


@dataclass(frozen=True)
class TimeGrid:
    """The step and the sample grid shared by both executors: t_k = k · dt."""

    dt: float  #: fixed step of the engine (s)
    n_steps: int  #: t_end / dt
    sample_steps: np.ndarray = field(repr=False)  #: [T] step of every sample, 0 and n_steps in
    #: ticks per control period of a digital controller (``controller.sample_period`` / dt);
    #: 0: continuous control
    control_every: int = 0
    #: ticks per sensor period (``sensing.period`` / dt, [D13]); 0: the exact, continuous q
    sense_every: int = 0
    #: ticks between the sends of sampled links (``comms.period`` / dt, [D12]); 0: exact links
    link_every: int = 0
    #: every sampling instant (control, sensor, send, arrival) lies on a multiple of this
    #: many ticks: the gcd of the periods and the links' delays; 0: nothing is sampled
    instant_every: int = 0

    @property
    def instant_ticks(self) -> np.ndarray:
        """[K] ticks of the sampling instants 0, P, 2P, … ≤ n_steps (P = `instant_every`);
        empty when nothing is sampled."""
        if self.instant_every <= 0:
            return np.zeros(0, dtype=np.int64)
        return np.arange(0, self.n_steps + 1, self.instant_every, dtype=np.int64)

    @property
    def t_end(self) -> float:
        """The horizon (s)."""
        return self.n_steps * self.dt

    @property
    def sample_times(self) -> np.ndarray:
        """[T] recorded times (s) = sample_steps · dt."""
        return self.sample_steps * self.dt

    def checkpoint_marks(self, every: float) -> np.ndarray:
        """[T] index of the checkpoint interval of each sample (−1 everywhere when ``every``
        is 0): a run checkpoints at each sample whose mark exceeds the last one's."""
        return np.array([checkpoint_mark(float(t), every) for t in self.sample_times],
                        dtype=np.int64)


def checkpoint_mark(t: float, every: float) -> int:
    """Index of the checkpoint interval containing t (s); −1 when checkpoints are off."""
    return int(np.floor(t / every + 1e-9)) if every > 0 else -1


@dataclass(frozen=True)
class Problem:
    """The resolved arrays of one run, checked: what both executors run.

    n agents, l edges, 0-based ids, SI units. Made by `build_problem`.

    Parameters
    ----------
    name : str
        The scenario's name.
    n, l : int
        Agents and edges.
    edges : EdgeArrays
        Per edge: ends [l, 2], Δ, r, R, the funnels' bounds and gains.
    generator : GeneratorParams
        Module I's law, funnel and reference velocity.
    arms : ArmParams
        The plants and their parameters θ, θ̂ [n, ...].
    observer, controller : ObserverGains, ControllerParams
        Module II's gains and funnels.
    links, sensing, actuation : LinkParams, SensingParams, ActuationParams
        What each agent holds of its neighbours [D12], its sensor [D13], its limit [D14].
    initial : State
        The state at t = 0: φ [n, d], q and q̇ [n, m], x̂ [n, 3, m] = (q(0), 0, 0).
    time : TimeGrid
        The tick, the samples and the control, sensor and link instants.
    target : numpy.ndarray or None
        [n, d] φ* (m), where known.
    certificate : Certificate
        The graph's rigidity certificate.
    stiffness : Stiffness
        The stiffest rates (1/s), from which the engine's steps are planned.
    run, record, metrics_config : RunConfig, RecordConfig, MetricsConfig
        The scenario's sections of the same names.
    scenario : Scenario
        The source, for provenance.
    """

    name: str  #: the scenario's name
    n: int
    l: int
    edges: EdgeArrays
    generator: GeneratorParams
    arms: ArmParams
    observer: ObserverGains
    controller: ControllerParams
    links: LinkParams  #: what each agent holds of its neighbours' φ_j [D12]
    sensing: SensingParams  #: the observer's measured position [D13]
    actuation: ActuationParams  #: the actuators' limit [D14]
    initial: State  #: the state at t = 0, x̂(0) = (q(0), 0, 0)
    time: TimeGrid
    target: np.ndarray | None  #: [n, d] φ* (m), if known
    certificate: Certificate
    stiffness: Stiffness
    run: RunConfig  #: executor, precision, threads, seed, solver settings
    record: RecordConfig  #: what the writer stores
    metrics_config: MetricsConfig  #: tolerances of the metrics
    scenario: Scenario = field(repr=False)  #: the source, for provenance (`scenario_toml`)

    @property
    def dims(self) -> Dims:
        """(n, d, m): agents, the formation's dimension and the joints per agent [D11]."""
        return self.initial.dims

    @property
    def scenario_toml(self) -> str:
        """The resolved scenario as TOML, as run files store it."""
        return self.scenario.to_toml()


def build_problem(sc: Scenario) -> Problem:
    """Resolve a scenario into the arrays both executors run, after every check.

    The graph is built and certified, the edges' funnels and the arms' parameters resolved,
    the initial state set, the time grid and the stiffness bounds computed; the memory it
    needs is estimated first, before anything of size n is built.

    Parameters
    ----------
    sc : Scenario
        A validated scenario (`load_scenario`).

    Returns
    -------
    Problem
        Edge arrays, generator, plants, observer and controller parameters, the state at
        t = 0, the time grid, the graph's certificate and the stiffness bounds.

    Raises
    ------
    ScenarioError
        Names the first bad key, its value and what was expected.

    Examples
    --------
    >>> from engine import build_problem, load_scenario
    >>> prob = build_problem(load_scenario("paper"))
    >>> prob.n, prob.l, prob.certificate.minimally_infinitesimally_rigid
    (4, 5, True)
    """
    n = sc.graph.n
    check_memory(sc)  # before anything of size n is built
    graph = resolve_graph(sc)
    generator = _generator_params(sc)
    edges = _edge_arrays(sc, graph, generator)
    check_distances(sc, graph.edges, graph.delta)
    arms, q0, dq0 = _arm_params(sc, graph.phi0)
    observer = _observer_gains(sc)
    xhat0 = np.zeros((n, 3, arms.joints))
    xhat0[:, 0] = q0
    initial = State(graph.phi0, q0, dq0, xhat0)
    controller = _controller_params(sc, initial, edges, generator, arms)
    stiffness = estimate_stiffness(n, edges, generator, observer, controller)
    time, sensing, links = _sampling(
        sc, _time_grid(sc.run, stiffness, sc.controller.sample_period, _sense_period(sc)), edges)
    if links.viewed:  # the messages or the history fit before they are built
        check_link_state(sc, n, graph.phi0.shape[1], edges.count, links.ring,
                         float(links.delay.max(initial=0)) * links.tick)
        initial = replace(initial, held=initial_views(initial.phi, edges.ends, links.ring,
                                                      links.every * links.tick))
    return Problem(
        name=sc.name, n=n, l=edges.count, edges=edges, generator=generator, arms=arms,
        observer=observer, controller=controller, sensing=sensing, links=links,
        actuation=_actuation_params(sc), initial=initial, time=time, target=graph.target,
        certificate=graph.certificate, stiffness=stiffness, run=sc.run, record=sc.record,
        metrics_config=sc.metrics, scenario=sc)


def with_run(prob: Problem, **changes) -> Problem:
    """``prob`` with ``run.<key> = value`` for each change (in its scenario too) and the
    time grid rebuilt from them; the graph, parameters and initial state are kept (no
    rebuild of size n), e.g. to ask what another horizon or step policy would take."""
    run = replace(prob.run, **changes)
    sc = replace(prob.scenario, run=run)
    time, sensing, links = _sampling(
        sc, _time_grid(run, prob.stiffness, prob.controller.sample_period, _sense_period(sc)),
        prob.edges)
    return replace(prob, run=run, scenario=sc, time=time, sensing=sensing, links=links)


def _edge_arrays(sc: Scenario, graph: ResolvedGraph, gen: GeneratorParams) -> EdgeArrays:
    """Per-edge radii and funnel bounds; Δ must lie in (r_ij, R_ij) and so must φ(0)."""
    n = sc.graph.n
    ends, delta, phi0 = graph.edges, graph.delta, graph.phi0
    r_i, big_r = gen.safety_radius, gen.comm_radius
    i, j = ends[:, 0], ends[:, 1]
    r_edge = r_i[i] + r_i[j]
    R_edge = np.minimum(big_r[i] + r_i[j], big_r[j] + r_i[i])
    h_lo = delta**2 - r_edge**2
    h_hi = R_edge**2 - delta**2
    bad = ~((h_lo > 0) & (h_hi > 0))
    if bad.any():
        e = int(np.argmax(bad))
        raise ScenarioError(
            f"graph.distances[{e}]", float(delta[e]),
            f"edge {e} ({i[e]}, {j[e]}): desired distance must lie in "
            f"(r_ij, R_ij) = ({r_edge[e]:g}, {R_edge[e]:g})")
    d0 = np.linalg.norm(phi0[i] - phi0[j], axis=1)
    bad = ~((r_edge < d0) & (d0 < R_edge))
    if bad.any():
        e = int(np.argmax(bad))
        key = "graph.initial" if sc.graph.family == "explicit" else "graph.perturbation"
        raise ScenarioError(
            key, f"|phi_{i[e]} - phi_{j[e]}| = {d0[e]:.6g}",
            f"edge {e} ({i[e]}, {j[e]}) must start inside (r_ij, R_ij) = "
            f"({r_edge[e]:g}, {R_edge[e]:g}), i.e. inside the generator funnel at t = 0")
    offsets, csr_e, csr_s = incidence_csr(ends, n)
    return EdgeArrays(ends, delta, r_edge, R_edge, h_lo, h_hi,
                      np.full(len(ends), sc.generator.gain), offsets, csr_e, csr_s)


def _generator_params(sc: Scenario) -> GeneratorParams:
    """Module I's law, funnel and reference velocity weights [D2]."""
    n, gen = sc.graph.n, sc.generator
    if gen.leader >= n:
        raise ScenarioError("generator.leader", gen.leader, f"expected an agent id in 0..{n - 1}")
    if gen.velocity_mode == "leader":
        v_weight = np.zeros(n)
        v_weight[gen.leader] = float(n)
    else:
        v_weight = np.ones(n)
    r_i = per_agent(gen.safety_radius, n, "generator.safety_radius")
    big_r = per_agent(gen.comm_radius, n, "generator.comm_radius")
    if not np.all(big_r > r_i):  # else every edge's interval (r_ij, R_ij) is empty
        a = int(np.argmax(~(big_r > r_i)))
        raise ScenarioError("generator.comm_radius", gen.comm_radius,
                            f"must exceed generator.safety_radius for every agent (agent {a}: "
                            f"R_i = {big_r[a]:g} m <= r_i = {r_i[a]:g} m); no distance "
                            "would be admissible")
    return GeneratorParams(
        law_of(gen.law), Performance(gen.form, gen.rho_inf, gen.decay, gen.t_f, gen.kappa),
        gen.velocity_mode, gen.leader, v_weight,
        gen.velocity_amplitude, gen.velocity_frequency, r_i, big_r)


def _arm_params(sc: Scenario, phi0: np.ndarray) -> tuple[ArmParams, np.ndarray, np.ndarray]:
    """The plant (``arms.model``, or one per agent group: `engine.arms`), θ and θ̂ [n, P],
    the disturbance, q(0) and q̇(0) [n, m]."""
    arms, n = sc.arms, sc.graph.n
    m = phi0.shape[1]  # = d: the output map z = q [D11], checked by plant_rows
    rng = np.random.default_rng([sc.run.seed, 2])
    plant, theta, theta_hat = plant_rows(arms, n, m, rng)
    if arms.q0:
        q0 = shaped(arms.q0, (n, m), "arms.q0")
    else:
        q0 = phi0 + rng.uniform(-arms.q0_offset, arms.q0_offset, size=phi0.shape)
    dq0 = shaped(arms.dq0, (n, m), "arms.dq0") if arms.dq0 else np.zeros((n, m))
    dist = sc.disturbance
    disturbance = Disturbance(dist.model, dist.amplitude, dist.omega, dist.step_time,
                              psi=np.arange(n) * dist.phase_step)
    return ArmParams(plant, theta, theta_hat, arms.g, disturbance), q0, dq0


def _observer_gains(sc: Scenario) -> ObserverGains:
    """α from ``observer.alpha`` or the bandwidth form (3ω_o, 3ω_o², ω_o³), then scaled to
    (α1 c, α2 c², α3 c³) by ``observer.scale``; a = (β + 1)/2."""
    obs = sc.observer
    if obs.bandwidth is not None:
        w = obs.bandwidth
        alpha = (3.0 * w, 3.0 * w**2, w**3)
    else:
        alpha = obs.alpha
    c = obs.scale
    alpha = (alpha[0] * c, alpha[1] * c**2, alpha[2] * c**3)
    return ObserverGains(alpha, obs.beta, (obs.beta + 1.0) / 2.0)


#: The sensor period (s) of a sensor with noise or rounding but no period of its own and no
#: digital controller to share one with [D13].
DEFAULT_SENSE_PERIOD = 1e-3


def _sense_period(sc: Scenario) -> float:
    """The sensor period (s) [D13]: ``sensing.period``; unset, the control period of a
    digital controller or `DEFAULT_SENSE_PERIOD`, when noise or rounding is on; 0: exact q."""
    sen, ctl = sc.sensing, sc.controller.sample_period
    if sen.period > 0:
        return sen.period
    if sen.noise > 0 or sen.quantum > 0:
        return ctl if ctl > 0 else DEFAULT_SENSE_PERIOD
    return 0.0


def _sensing_params(sc: Scenario, time: TimeGrid) -> SensingParams:
    """[D13] from ``[sensing]`` and the grid's sensor period."""
    sen = sc.sensing
    period = time.sense_every * time.dt
    return SensingParams(sen.noise, sen.quantum, period, seed_key(sc.run.seed))


def _actuation_params(sc: Scenario) -> ActuationParams:
    """[D14] from ``actuation.tau_max`` and ``observer.input``."""
    return ActuationParams(sc.actuation.tau_max, sc.observer.input)


def _on_ticks(key: str, period: float, dt: float) -> int:
    """``period`` (s) in ticks of dt; `ScenarioError` unless a whole multiple, of at most
    `MAX_TICKS` − 1 ticks (the step indices' range)."""
    per = period / dt
    if not per < MAX_TICKS:
        raise ScenarioError(key, period, f"gives {per:.3g} ticks of run.dt = {dt:g}; at most "
                            f"{MAX_TICKS - 1} (32-bit step indices)")
    if abs(per - round(per)) > 1e-9 * per or round(per) < 1:
        raise ScenarioError(key, period, f"must be 0 or a whole multiple of run.dt = {dt:g} "
                            "(its instants lie on the time grid)")
    return round(per)


def _time_grid(run: RunConfig, stiff: Stiffness, sample_period: float = 0.0,
               sense_period: float = 0.0) -> TimeGrid:
    """dt (given, or "auto": a quarter of RK4's bound dividing sample_dt), the samples, the
    control instants of a digital controller (``controller.sample_period``, on ticks) and
    the sensor's (`_sense_period`)."""
    if run.sample_dt > run.t_end:
        raise ScenarioError("run.sample_dt", run.sample_dt, f"must be <= run.t_end = {run.t_end}")
    if run.engine_rtol > 0 and run.step_policy == "fixed":
        raise ScenarioError("run.engine_rtol", run.engine_rtol, "needs run.step_policy = "
                            "'stiffness' (under 'fixed' every step is run.dt); or 0")
    if run.dt == "auto":
        per_sample = math.ceil(run.sample_dt / (AUTO_DT_FRACTION * stiff.rk4_dt_max))
        dt = run.sample_dt / per_sample
    else:
        dt = float(run.dt)
    ratio = run.sample_dt / dt
    if dt > run.sample_dt or abs(ratio - round(ratio)) > 1e-9 * ratio:
        raise ScenarioError("run.sample_dt", run.sample_dt,
                            f"must be a whole multiple of run.dt = {dt:g}")
    steps = run.t_end / dt
    if not steps < MAX_TICKS:
        raise ScenarioError("run.dt", dt, f"gives {steps:.3g} steps of the sample grid over "
                            f"run.t_end = {run.t_end:g} s; at most {MAX_TICKS - 1} (32-bit "
                            "step indices)")
    if abs(steps - round(steps)) > 1e-9 * steps:
        raise ScenarioError("run.t_end", run.t_end, f"must be a whole multiple of run.dt = {dt:g}")
    n_steps, every = round(steps), round(ratio)
    samples = np.arange(0, n_steps + 1, every, dtype=np.int64)
    if samples[-1] != n_steps:
        samples = np.append(samples, n_steps)
    control = _on_ticks("controller.sample_period", sample_period, dt) if sample_period else 0
    sense = _on_ticks("sensing.period", sense_period, dt) if sense_period else 0
    return TimeGrid(dt, n_steps, samples, control, sense,
                    instant_every=math.gcd(control, sense))


def _link_params(sc: Scenario, edges: EdgeArrays, time: TimeGrid) -> LinkParams:
    """[D12] from ``[comms]``: the send period and each directed edge's delay on ticks; with
    no period and a delay, continuous delayed links and the engine's history period."""
    com, dt = sc.comms, time.dt
    key = seed_key(sc.run.seed)
    delayed = com.delay != 0.0 or com.delay_max > 0
    if com.period <= 0:
        keys = {"comms.loss": com.loss > 0, "comms.burst": com.burst > 0,
                "comms.range_cut": com.range_cut, "comms.hold": com.hold != "zero",
                "comms.phase": com.phase}
        for name, on in keys.items():
            if on:
                raise ScenarioError(name, getattr(com, name.split(".")[1]),
                                    "needs sampled links, comms.period > 0 (a continuous "
                                    "link sends no messages)")
        if not delayed:
            return LinkParams(key=key, tick=dt)
        ticks = _delay_ticks(sc, edges, dt)
        if ticks.min() < 2:
            raise ScenarioError("comms.delay", float(ticks.min() * dt),
                                f"continuous delayed links need every delay >= 2 run.dt = "
                                f"{2 * dt:g} s (the engine's history keeps an entry at least "
                                "every half of the shortest delay); or set comms.period")
        return LinkParams(history_period(ticks, sc.run.generator_dt_max, dt), ticks, key=key,
                          continuous=True, tick=dt, phase=np.zeros(sc.graph.n, np.int64))
    every = _on_ticks("comms.period", com.period, dt)
    ticks = _delay_ticks(sc, edges, dt)
    if com.burst > 0:
        if com.burst < 1:
            raise ScenarioError("comms.burst", com.burst, "must be 0 or a mean burst length "
                                ">= 1 message")
        if com.loss * (1.0 / com.burst) / (1.0 - com.loss) > 1:
            raise ScenarioError("comms.burst", com.burst,
                                f"bursts this short cannot lose comms.loss = {com.loss:g} of "
                                f"the messages; at least {com.loss / (1 - com.loss):.3g}")
    phase = np.zeros(sc.graph.n, np.int64)
    if com.phase:  # p_j uniform on the ticks of [0, period)
        u = rng.uniform(key, rng.STREAMS["phase"], np.arange(sc.graph.n), 0, 0)
        phase = np.minimum(np.floor(u * every), every - 1).astype(np.int64)
    return LinkParams(every, ticks, com.hold, com.loss, com.burst, com.range_cut, key,
                      tick=dt, phase=phase)


def _delay_ticks(sc: Scenario, edges: EdgeArrays, dt: float) -> np.ndarray:
    """τ [2l] (ticks, int64) of each directed edge from ``comms.delay`` (one number or one per
    edge) and ``comms.delay_max`` (seeded uniform, rounded to ticks); `ScenarioError` for a
    delay off the time grid or past the step indices' range."""
    com = sc.comms
    l = edges.count
    per_edge = np.asarray(com.delay if isinstance(com.delay, tuple) else [com.delay] * l,
                          dtype=float)
    if per_edge.shape != (l,):
        raise ScenarioError("comms.delay", list(com.delay),
                            f"expected one number or {l} (one per edge)")
    delay = np.repeat(per_edge, 2)
    if com.delay_max > 0:
        lo = float(np.min(per_edge))
        if com.delay_max < lo or isinstance(com.delay, tuple):
            raise ScenarioError("comms.delay_max", com.delay_max,
                                "must be >= comms.delay, a single number")
        u = rng.uniform(seed_key(sc.run.seed), rng.STREAMS["delay"], np.arange(2 * l), 0, 0)
        delay = np.round((lo + u * (com.delay_max - lo)) / dt) * dt
    ticks = np.round(delay / dt)
    if not ticks.max(initial=0) < MAX_TICKS:
        key = "comms.delay_max" if com.delay_max > 0 else "comms.delay"
        raise ScenarioError(key, float(delay.max()), f"gives {ticks.max():.3g} ticks of run.dt "
                            f"= {dt:g}; at most {MAX_TICKS - 1} (32-bit step indices)")
    off = np.abs(ticks * dt - delay) > 1e-9 * np.maximum(delay, dt)
    if np.any(off):
        raise ScenarioError("comms.delay", float(delay[np.argmax(off)]),
                            f"must be a whole multiple of run.dt = {dt:g} (arrivals lie on "
                            "the time grid)")
    return ticks.astype(np.int64)


def history_period(delays: np.ndarray, most: float, dt: float) -> int:
    """T (ticks) of the engine's history under continuous links (docs/model.md §9.5): at
    most half the shortest delay (every view then reads entries already kept) and at most
    ``most`` s (``run.generator_dt_max``: the Hermite interpolant is as fine as Module I's
    step); the largest such T dividing every delay, so that each delay's first kink, at
    t = τ, ends a step, unless that T is under half the bound."""
    bound = max(1, min(int(delays.min()) // 2, math.floor(most / dt + 1e-9)))
    g = math.gcd(*(int(v) for v in np.unique(delays)))
    aligned = max(k for k in range(1, bound + 1) if g % k == 0)
    return aligned if 2 * aligned >= bound else bound


def _sampling(sc: Scenario, time: TimeGrid, edges: EdgeArrays
              ) -> tuple[TimeGrid, SensingParams, LinkParams]:
    """The grid with the links' sends and arrivals among its instants, the sensor and the
    links."""
    links = _link_params(sc, edges, time)
    every = time.instant_every
    if links.viewed:  # sends (or history entries) and, on sampled links, arrivals
        offsets = np.unique(np.concatenate([links.delay, links.phase])) if links.sampled \
            else ()
        every = math.gcd(every, links.every, *(int(d) for d in offsets))
    time = replace(time, link_every=links.every, instant_every=every)
    return time, _sensing_params(sc, time), links


def _controller_params(sc: Scenario, x0: State, edges: EdgeArrays,
                       gen: GeneratorParams, arms: ArmParams) -> ControllerParams:
    """Gains and funnel; [D9]: ϱ_i0 = max(ϱ_0, margin |s_i(0)|) per joint, or refuse under
    'fixed' when the funnel does not hold at t = 0."""
    ctl = sc.controller
    if ctl.rho_inf >= ctl.rho0:
        raise ScenarioError("controller.rho_inf", ctl.rho_inf,
                            f"must be < controller.rho0 = {ctl.rho0}")
    perf = Performance(ctl.form, ctl.rho_inf, ctl.decay, ctl.t_f, ctl.kappa)
    sigma0 = generator_velocity(x0.phi, 0.0, edges, gen)
    s0 = surface(x0.phi, sigma0, x0.xhat[:, 0], x0.xhat[:, 1], ctl.lam)
    if ctl.rho0_rule == "fixed":
        bad = np.abs(s0) >= ctl.rho0
        if np.any(bad):
            a, jnt = (int(v) for v in np.argwhere(bad)[0])
            raise ScenarioError(
                "controller.rho0", ctl.rho0,
                f"tracking funnel violated at t = 0 under rho0_rule = 'fixed': agent {a} "
                f"{arms.coordinate(a)} {jnt} has |s(0)| = {abs(s0[a, jnt]):.6g} >= rho0; raise "
                f"rho0 or use rho0_rule = 'auto'")
        return ControllerParams(ctl.k, ctl.lam, perf, np.full(s0.shape, ctl.rho0),
                                np.zeros(s0.shape, bool), ctl.feedforward, ctl.sample_period)
    rho0 = np.maximum(ctl.rho0, ctl.rho0_margin * np.abs(s0))
    return ControllerParams(ctl.k, ctl.lam, perf, rho0, rho0 > ctl.rho0, ctl.feedforward,
                            ctl.sample_period)
