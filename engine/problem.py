"""Scenario → Problem: every array both executors need, resolved and checked once.

A `Problem` holds plain numpy arrays (edges with their CSR incidence, Δ, h̲, h̄, gains,
θ, θ̂, the initial state, ϱ_i0 per joint, the time grid) plus the graph certificate.
Building it performs every cross-field check of the scenario and raises `ScenarioError`
before any compute starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from .errors import ScenarioError
from .families import build_family
from .graphs import Certificate, certify
from .scenario import Scenario

#: RK4's stability interval on the negative real axis: |λ dt| ≤ 2.785.
RK4_REAL_STABILITY = 2.785
#: `dt = "auto"` takes this fraction of the stability bound.
AUTO_DT_FRACTION = 0.25


@dataclass(frozen=True)
class Performance:
    """ϱ(t) = (ϱ_0 − ϱ_∞) E(t) + ϱ_∞, E = e^{−decay t} or (1 − t/T_f)^κ (t < T_f)."""

    form: str
    rho_inf: float
    decay: float
    t_f: float
    kappa: float


@dataclass(frozen=True)
class ObserverGains:
    """FTESO gains α [3] and exponent a = (β + 1)/2 (SPEC §3.2)."""

    alpha: tuple[float, float, float]
    beta: float
    a: float


@dataclass(frozen=True)
class ControllerGains:
    """Tracking controller gains k and λ (SPEC §3.3)."""

    k: float
    lam: float


@dataclass(frozen=True)
class Disturbance:
    """Disturbance model [D5]."""

    model: str
    amplitude: float
    omega: float
    step_time: float


@dataclass(frozen=True)
class Stiffness:
    """Estimated fastest linear rates (1/s) of the closed loop, for the RK4 step bound."""

    tracking: float  #: k / ϱ_∞² of the tracking funnel
    generator: float  #: Gershgorin bound of the edge-error dynamics at ϱ_ij = ϱ_∞
    observer: float  #: largest |root| of s³ + α1 s² + α2 s + α3

    @property
    def fastest(self) -> tuple[str, float]:
        """Name and value of the largest rate."""
        rates = {
            "tracking funnel k/rho_inf^2": self.tracking,
            "generator funnel": self.generator,
            "observer gains": self.observer,
        }
        name = max(rates, key=rates.__getitem__)
        return name, rates[name]

    @property
    def dt_max(self) -> float:
        """Largest RK4 step inside the stability interval of the fastest rate (s)."""
        return RK4_REAL_STABILITY / self.fastest[1]


@dataclass(frozen=True)
class Problem:
    """Resolved arrays of one run. n agents, l edges; 0-based ids; SI units."""

    scenario: Scenario
    n: int
    l: int
    edges: np.ndarray  #: [l, 2] int64, i < j
    delta: np.ndarray  #: [l] Δ_ij (m)
    r_edge: np.ndarray  #: [l] r_ij = r_i + r_j (m)
    R_edge: np.ndarray  #: [l] R_ij = min(R_i + r_j, R_j + r_i) (m)
    h_lo: np.ndarray  #: [l] h̲_ij = Δ² − r_ij² (m²)
    h_hi: np.ndarray  #: [l] h̄_ij = R_ij² − Δ² (m²)
    k_edge: np.ndarray  #: [l] k_ij
    csr_offsets: np.ndarray  #: [n + 1] int64 incidence offsets per agent
    csr_edges: np.ndarray  #: [2 l] int64 incident edge ids, ascending per agent
    csr_signs: np.ndarray  #: [2 l] +1 if the agent is the edge's first endpoint, else −1
    v_weight: np.ndarray  #: [n] v_i(t) = v_weight_i v0(t) [D2]
    v_amplitude: float
    v_frequency: float
    theta: np.ndarray  #: [n, 5] plant parameters a1..a5
    theta_hat: np.ndarray  #: [n, 5] controller's nominal parameters [D4]
    g: float
    psi: np.ndarray  #: [n] disturbance phases ψ_i (rad)
    dist: Disturbance
    gen_perf: Performance
    track_perf: Performance
    observer: ObserverGains
    controller: ControllerGains
    phi0: np.ndarray  #: [n, 2] φ(0) (m)
    q0: np.ndarray  #: [n, 2] q(0) (rad)
    dq0: np.ndarray  #: [n, 2] q̇(0) (rad/s)
    xhat0: np.ndarray  #: [n, 3, 2] x̂(0) = (q(0), 0, 0)
    rho0_track: np.ndarray  #: [n, 2] ϱ_i0 per joint after the [D9] rule
    rho0_raised: np.ndarray  #: [n, 2] bool, True where [D9] raised ϱ_i0 above ϱ_0
    target: np.ndarray | None  #: [n, 2] φ* (m), if given
    certificate: Certificate
    stiffness: Stiffness
    dt: float  #: fixed RK4 step of the engine (s); also the time grid of both executors
    n_steps: int  #: t_end / dt
    sample_steps: np.ndarray = field(repr=False)  #: [T] step index of every recorded sample

    @cached_property
    def incidence(self) -> sp.csr_matrix | np.ndarray:
        """Signed incidence matrix B [n, l]: +1 at (i, e), −1 at (j, e) for e = (i, j).

        Dense for small graphs (a sparse product costs ~8 µs even at n = 4), else CSR.
        """
        cols = self.csr_edges
        rows = np.repeat(np.arange(self.n), np.diff(self.csr_offsets))
        b = sp.csr_matrix((self.csr_signs, (rows, cols)), shape=(self.n, self.l))
        return b.toarray() if self.n * self.l <= 4096 else b

    @property
    def sample_times(self) -> np.ndarray:
        """[T] recorded times (s) = sample_steps · dt, t = 0 and t_end included."""
        return self.sample_steps * self.dt


def _per_agent(value: float | tuple[float, ...], n: int, key: str) -> np.ndarray:
    if isinstance(value, tuple):
        if len(value) != n:
            raise ScenarioError(key, list(value), f"expected a number or a list of n = {n}")
        return np.array(value, dtype=float)
    return np.full(n, float(value))


def _array(rows: tuple, shape: tuple[int, ...], key: str, dtype: type = float) -> np.ndarray:
    arr = np.array(rows, dtype=dtype)
    if arr.shape != shape:
        raise ScenarioError(key, list(rows) if len(rows) <= 8 else f"<{len(rows)} rows>",
                            f"expected shape {list(shape)}, got {list(arr.shape)}")
    return arr


def _cycled(sets: tuple, n: int, key: str) -> np.ndarray:
    if not sets:
        raise ScenarioError(key, [], "expected at least one parameter set")
    base = np.array(sets, dtype=float)
    return base[np.arange(n) % base.shape[0]]


def _check_edges(edges: np.ndarray, n: int) -> np.ndarray:
    """Edges sorted within each row (i < j); ids in range, no loops, no duplicates."""
    if edges.shape[0] == 0:
        raise ScenarioError("graph.edges", [], "expected at least one edge")
    bad = (edges < 0).any(1) | (edges >= n).any(1) | (edges[:, 0] == edges[:, 1])
    if bad.any():
        e = int(np.argmax(bad))
        raise ScenarioError(f"graph.edges[{e}]", edges[e].tolist(),
                            f"expected two different agent ids in 0..{n - 1}")
    ordered = np.sort(edges, axis=1)
    key = ordered[:, 0] * n + ordered[:, 1]
    order = np.argsort(key, kind="stable")
    dup = np.nonzero(np.diff(key[order]) == 0)[0]
    if dup.size:
        e = int(order[dup[0] + 1])
        raise ScenarioError(f"graph.edges[{e}]", ordered[e].tolist(), "duplicate edge")
    return ordered


def incidence_csr(edges: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSR incidence of each agent: (offsets [n+1], edge ids [2l], signs [2l]).

    Edge ids are ascending within each agent, so a gather in CSR order is a fixed order.
    """
    l = edges.shape[0]
    agent = np.concatenate([edges[:, 0], edges[:, 1]])
    eid = np.concatenate([np.arange(l), np.arange(l)])
    sign = np.concatenate([np.ones(l), -np.ones(l)])
    order = np.lexsort((eid, agent))
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.add.at(offsets, agent + 1, 1)
    return np.cumsum(offsets), eid[order].astype(np.int64), sign[order]


def _stiffness(sc: Scenario, delta: np.ndarray, h_lo: np.ndarray, h_hi: np.ndarray,
               k_edge: np.ndarray, edges: np.ndarray, n: int, alpha: tuple) -> Stiffness:
    ctl, gen = sc.controller, sc.generator
    tracking = ctl.k / ctl.rho_inf**2
    # Linearised edge dynamics at Λ = 0: d(k p ξ)/dϖ = k (1/h̲ + 1/h̄)² / (2 ϱ²), and the
    # Gershgorin row sum of ϖ̇ = −J ϖ is bounded by 2 Δ_e (S_i + S_j), S_v = Σ_{f∋v} Δ_f c_f.
    c = k_edge * (1.0 / h_lo + 1.0 / h_hi) ** 2 / (2.0 * gen.rho_inf**2)
    if gen.law == "gradient":  # d(k ϖ)/dϖ = k
        c = np.asarray(k_edge, dtype=float) * np.ones_like(delta)
    s_v = np.zeros(n)
    np.add.at(s_v, edges[:, 0], delta * c)
    np.add.at(s_v, edges[:, 1], delta * c)
    generator = float(np.max(2.0 * delta * (s_v[edges[:, 0]] + s_v[edges[:, 1]])))
    observer = float(np.max(np.abs(np.roots([1.0, *alpha]))))
    return Stiffness(tracking, generator, observer)


def _time_grid(sc: Scenario, stiff: Stiffness) -> tuple[float, int, np.ndarray]:
    run = sc.run
    if run.sample_dt > run.t_end:
        raise ScenarioError("run.sample_dt", run.sample_dt, f"must be <= run.t_end = {run.t_end}")
    if run.dt == "auto":
        per_sample = math.ceil(run.sample_dt / (AUTO_DT_FRACTION * stiff.dt_max))
        dt = run.sample_dt / per_sample
    else:
        dt = float(run.dt)
        if run.backend == "taichi" and dt > stiff.dt_max:
            name, rate = stiff.fastest
            raise ScenarioError(
                "run.dt", dt,
                f"exceeds the RK4 stability bound {stiff.dt_max:.4g} s = 2.785/{rate:.4g} "
                f"of the stiffest rate ({name}); use a smaller dt or dt = \"auto\"")
    ratio = run.sample_dt / dt
    if dt > run.sample_dt or abs(ratio - round(ratio)) > 1e-9 * ratio:
        raise ScenarioError("run.sample_dt", run.sample_dt,
                            f"must be a whole multiple of run.dt = {dt:g}")
    steps = run.t_end / dt
    if abs(steps - round(steps)) > 1e-9 * steps:
        raise ScenarioError("run.t_end", run.t_end, f"must be a whole multiple of run.dt = {dt:g}")
    n_steps, every = round(steps), round(ratio)
    samples = np.arange(0, n_steps + 1, every, dtype=np.int64)
    if samples[-1] != n_steps:
        samples = np.append(samples, n_steps)
    return dt, n_steps, samples


@dataclass(frozen=True)
class Graph:
    """The resolved formation graph of a scenario."""

    edges: np.ndarray  #: [l, 2] i < j
    target: np.ndarray | None  #: [n, 2] φ* (m)
    delta: np.ndarray  #: [l] Δ_ij (m)
    phi0: np.ndarray  #: [n, 2] φ(0) (m)
    certificate: Certificate


def _explicit_graph(sc: Scenario) -> Graph:
    g, n = sc.graph, sc.graph.n
    edges = _check_edges(_array(g.edges, (len(g.edges), 2), "graph.edges", int)
                         if g.edges else np.zeros((0, 2), int), n)
    l = edges.shape[0]
    target = _array(g.target, (n, 2), "graph.target") if g.target else None
    if g.distances:
        delta = _array(g.distances, (l,), "graph.distances")
    elif target is not None:
        delta = np.linalg.norm(target[edges[:, 0]] - target[edges[:, 1]], axis=1)
        if np.any(delta <= 0):
            e = int(np.argmax(delta <= 0))
            raise ScenarioError("graph.target", "<positions>", f"edge {e} has zero desired length")
    else:
        raise ScenarioError("graph.distances", [], "expected [l] distances or graph.target")
    if not g.initial:
        raise ScenarioError("graph.initial", [], f"expected [n, 2] = [{n}, 2] initial positions")
    phi0 = _array(g.initial, (n, 2), "graph.initial")
    cert = certify(target, edges, n, full=True)  # no construction: the full tests are all we have
    if not cert.edge_count_ok:
        raise ScenarioError(
            "graph.edges", f"<{l} edges>",
            f"a minimally rigid graph on n = {n} agents has 2n-3 = {2 * n - 3} edges")
    if cert.laman is not None and not cert.laman.independent:
        raise ScenarioError(
            "graph.edges", f"<{l} edges>",
            f"fails the Laman count (pebble game): edge {cert.laman.bad_edge} is dependent; "
            f"vertices {list(cert.laman.bad_set)[:20]} span more than 2k-3 edges")
    if cert.infinitesimally_rigid is False:
        raise ScenarioError("graph.target", "<positions>",
                            f"framework is not infinitesimally rigid: min eig(R R^T) = "
                            f"{cert.min_eig_rrt:.3g}")
    return Graph(edges, target, delta, phi0, cert)


def _family_graph(sc: Scenario) -> Graph:
    g, n = sc.graph, sc.graph.n
    for key in ("edges", "distances", "target", "initial"):
        if getattr(g, key):
            raise ScenarioError(f"graph.{key}", "<given>",
                                f"must be empty for family {g.family!r} (it builds its own)")
    cons = build_family(g.family, n, seed=sc.run.seed, jitter=g.jitter)
    target = cons.target
    delta = np.linalg.norm(target[cons.edges[:, 0]] - target[cons.edges[:, 1]], axis=1)
    rng = np.random.default_rng([sc.run.seed, 1])
    centre = target.mean(axis=0)
    c, s = np.cos(g.rotation), np.sin(g.rotation)
    rot = np.array([[c, -s], [s, c]])
    phi0 = (target - centre) @ rot.T + centre + np.asarray(g.translation)
    phi0 = phi0 + rng.uniform(-g.perturbation, g.perturbation, size=phi0.shape)
    cert = certify(target, cons.edges, n, full=n <= g.certify_limit,
                   construction_aspect=cons.min_aspect)
    if cert.construction_aspect is not None and not cert.construction_aspect > 0:
        raise ScenarioError("graph.family", g.family,
                            "construction has a collinear vertex addition")
    if cert.laman is not None and not cert.laman.minimally_rigid:  # pragma: no cover
        raise ScenarioError("graph.family", g.family, "construction fails the Laman count")
    return Graph(cons.edges, target, delta, phi0, cert)


def _arms_initial(sc: Scenario, phi0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """θ [n, 5] (cycled, optionally banded), q(0) and q̇(0) [n, 2]."""
    arms, n = sc.arms, sc.graph.n
    rng = np.random.default_rng([sc.run.seed, 2])
    theta = _cycled(arms.theta, n, "arms.theta")
    if arms.theta_band > 0:
        theta = theta * (1.0 + rng.uniform(-arms.theta_band, arms.theta_band, theta.shape))
    if arms.q0:
        q0 = _array(arms.q0, (n, 2), "arms.q0")
    elif sc.graph.family == "explicit":
        raise ScenarioError("arms.q0", [], f"expected [n, 2] = [{n}, 2] initial joint angles")
    else:
        q0 = phi0 + rng.uniform(-arms.q0_offset, arms.q0_offset, size=phi0.shape)
    dq0 = _array(arms.dq0, (n, 2), "arms.dq0") if arms.dq0 else np.zeros((n, 2))
    return theta, q0, dq0


def build_problem(sc: Scenario) -> Problem:
    """Resolve and check ``sc``; raises `ScenarioError` naming the first bad key."""
    n = sc.graph.n
    graph = _explicit_graph(sc) if sc.graph.family == "explicit" else _family_graph(sc)
    edges, target, delta, phi0 = graph.edges, graph.target, graph.delta, graph.phi0
    l = edges.shape[0]

    gen = sc.generator
    r_i = _per_agent(gen.safety_radius, n, "generator.safety_radius")
    big_r = _per_agent(gen.comm_radius, n, "generator.comm_radius")
    i, j = edges[:, 0], edges[:, 1]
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
    if gen.leader >= n:
        raise ScenarioError("generator.leader", gen.leader, f"expected an agent id in 0..{n - 1}")
    if gen.velocity_mode == "leader":
        v_weight = np.zeros(n)
        v_weight[gen.leader] = float(n)
    else:
        v_weight = np.ones(n)
    k_edge = np.full(l, gen.gain)

    arms = sc.arms
    theta, q0, dq0 = _arms_initial(sc, phi0)
    theta_hat = _cycled(arms.nominal, n, "arms.nominal") if arms.nominal else theta.copy()
    for name, th in (("arms.theta", theta), ("arms.nominal", theta_hat)):
        # M is positive definite iff a2 > 0 and det = a1 a2 + a2² − a3² cos² q2 > 0 for all q2.
        bad = th[:, 0] * th[:, 1] + th[:, 1] ** 2 - th[:, 2] ** 2 <= 0
        if np.any(bad):
            k = int(np.argmax(bad))
            raise ScenarioError(f"{name}[{k % len(arms.theta)}]", th[k].tolist(),
                                "inertia M(q) must be positive definite: a1 a2 + a2^2 > a3^2")

    obs = sc.observer
    if obs.bandwidth is not None:
        w = obs.bandwidth
        alpha = (3.0 * w, 3.0 * w**2, w**3)
    else:
        alpha = obs.alpha
    observer = ObserverGains(alpha, obs.beta, (obs.beta + 1.0) / 2.0)
    ctl = sc.controller
    if ctl.rho_inf >= ctl.rho0:
        raise ScenarioError("controller.rho_inf", ctl.rho_inf,
                            f"must be < controller.rho0 = {ctl.rho0}")
    gen_perf = Performance(gen.form, gen.rho_inf, gen.decay, gen.t_f, gen.kappa)
    track_perf = Performance(ctl.form, ctl.rho_inf, ctl.decay, ctl.t_f, ctl.kappa)
    d = sc.disturbance
    dist = Disturbance(d.model, d.amplitude, d.omega, d.step_time)
    psi = np.arange(n) * d.phase_step
    xhat0 = np.zeros((n, 3, 2))
    xhat0[:, 0] = q0
    offsets, csr_e, csr_s = incidence_csr(edges, n)
    stiff = _stiffness(sc, delta, h_lo, h_hi, k_edge, edges, n, alpha)
    dt, n_steps, samples = _time_grid(sc, stiff)
    cert = graph.certificate
    if sc.record.checkpoint_every > 0 and sc.run.backend != "taichi":
        raise ScenarioError("record.checkpoint_every", sc.record.checkpoint_every,
                            "checkpoints need run.backend = 'taichi' (the adaptive solver's "
                            "internal state cannot be resumed bit for bit)")

    prob = Problem(
        scenario=sc, n=n, l=l, edges=edges, delta=delta, r_edge=r_edge, R_edge=R_edge,
        h_lo=h_lo, h_hi=h_hi, k_edge=k_edge, csr_offsets=offsets, csr_edges=csr_e,
        csr_signs=csr_s, v_weight=v_weight, v_amplitude=gen.velocity_amplitude,
        v_frequency=gen.velocity_frequency, theta=theta, theta_hat=theta_hat, g=arms.g,
        psi=psi, dist=dist, gen_perf=gen_perf, track_perf=track_perf, observer=observer,
        controller=ControllerGains(ctl.k, ctl.lam), phi0=phi0, q0=q0, dq0=dq0, xhat0=xhat0,
        rho0_track=np.full((n, 2), ctl.rho0), rho0_raised=np.zeros((n, 2), bool),
        target=target, certificate=cert, stiffness=stiff, dt=dt, n_steps=n_steps,
        sample_steps=samples,
    )
    return _with_tracking_funnel(prob)


def _with_tracking_funnel(prob: Problem) -> Problem:
    """Apply [D9]: ϱ_i0 = max(ϱ_0, margin |s_i(0)|) per joint, or refuse under 'fixed'."""
    from dataclasses import replace

    from .model import generator_velocity

    ctl = prob.scenario.controller
    sigma0, _ = generator_velocity(prob.phi0, 0.0, prob)
    s0 = (prob.xhat0[:, 1] - sigma0) + ctl.lam * (prob.xhat0[:, 0] - prob.phi0)
    if ctl.rho0_rule == "fixed":
        bad = np.abs(s0) >= ctl.rho0
        if np.any(bad):
            a, jnt = (int(v) for v in np.argwhere(bad)[0])
            raise ScenarioError(
                "controller.rho0", ctl.rho0,
                f"tracking funnel violated at t = 0 under rho0_rule = 'fixed': agent {a} "
                f"joint {jnt} has |s(0)| = {abs(s0[a, jnt]):.6g} >= rho0; raise rho0 or use "
                f"rho0_rule = 'auto'")
        return prob
    rho0 = np.maximum(ctl.rho0, ctl.rho0_margin * np.abs(s0))
    return replace(prob, rho0_track=rho0, rho0_raised=rho0 > ctl.rho0)
