"""The model's parameters as small frozen parts, resolved once from a scenario.

`engine.problem.Problem` is composed of these parts (plus the initial state, the time grid
and the run settings). The equations in `engine.model` take any object with the parts
they read (the `Parameters` protocol), so the model never imports the problem.

Shapes: n agents, l edges; 0-based ids; SI units (m, rad, s, N·m).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Protocol

import numpy as np
import scipy.sparse as sp

from ..state import Dims
from .plants import Plant

if TYPE_CHECKING:
    from .laws import Law


@dataclass(frozen=True)
class Performance:
    """A performance function ϱ(t) = (ϱ_0 − ϱ_∞) E(t) + ϱ_∞ (docs/model.md §2, §3.3).

    ``form`` "exponential": E = e^{−decay t}; "finite_time": E = (1 − t/T_f)^κ before T_f,
    0 after. ϱ_0 is not part of it: 1 for the generator, ϱ_i0 per joint for tracking.
    """

    form: str
    rho_inf: float
    decay: float  #: 1/s
    t_f: float  #: s
    kappa: float


@dataclass(frozen=True)
class EdgeArrays:
    """The formation's edges and their generator bounds (docs/model.md §2), [l] unless noted."""

    ends: np.ndarray  #: [l, 2] int64 endpoints (i, j), i < j
    delta: np.ndarray  #: Δ_ij (m)
    r: np.ndarray  #: r_ij = r_i + r_j (m)
    R: np.ndarray  #: R_ij = min(R_i + r_j, R_j + r_i) (m)
    h_lo: np.ndarray  #: h̲_ij = Δ² − r_ij² (m²)
    h_hi: np.ndarray  #: h̄_ij = R_ij² − Δ² (m²)
    k: np.ndarray  #: gains k_ij
    csr_offsets: np.ndarray  #: [n + 1] int64 incidence offsets per agent
    csr_edges: np.ndarray  #: [2 l] int64 incident edge ids, ascending per agent
    csr_signs: np.ndarray  #: [2 l] +1 where the agent is the edge's first endpoint, else −1

    @property
    def count(self) -> int:
        """l, the number of edges."""
        return int(self.ends.shape[0])

    @cached_property
    def incidence(self) -> sp.csr_matrix | np.ndarray:
        """Signed incidence matrix B [n, l]: +1 at (i, e), −1 at (j, e) for e = (i, j).

        Dense for small graphs (a sparse product costs ~8 µs even at n = 4), else CSR.
        """
        n = self.csr_offsets.size - 1
        rows = np.repeat(np.arange(n), np.diff(self.csr_offsets))
        b = sp.csr_matrix((self.csr_signs, (rows, self.csr_edges)), shape=(n, self.count))
        return b.toarray() if n * self.count <= 4096 else b


@dataclass(frozen=True)
class GeneratorParams:
    """Module I (docs/model.md §2): the law, its funnel and the reference velocity."""

    law: Law  #: the Module I law (``generator.law``: "ppc", or "gradient" for comparison)
    performance: Performance  #: ϱ_ij(t), ϱ_ij(0) = 1
    velocity_mode: str  #: "leader" or "broadcast" [D2]
    leader: int  #: the leader's id in leader mode
    v_weight: np.ndarray  #: [n] v_i(t) = v_weight_i v0(t) [D2]
    v_amplitude: float  #: A_v (m/s)
    v_frequency: float  #: ω_v (rad/s)
    safety_radius: np.ndarray  #: [n] r_i (m)
    comm_radius: np.ndarray  #: [n] R_i (m)


@dataclass(frozen=True)
class Disturbance:
    """The external torque d_i(t) [D5]: model "sine", "step" or "none"."""

    model: str
    amplitude: float  #: A (N·m)
    omega: float  #: ω (rad/s) of the sine
    step_time: float  #: onset (s) of the step
    psi: np.ndarray  #: [n] phases ψ_i (rad)


@dataclass(frozen=True)
class ArmParams:
    """Module II plants (docs/model.md §3.1, §8) and the controller's inertia model [D4]."""

    plant: Plant  #: the plant model (``arms.model``); m = ``plant.joints``
    theta: np.ndarray  #: [n, P] plant parameters, one row per agent (the plant's layout)
    theta_hat: np.ndarray  #: [n, P] the controller's nominal θ̂
    g: float  #: gravity (m/s²)
    disturbance: Disturbance

    @property
    def joints(self) -> int:
        """m, each agent's joint count."""
        return self.plant.joints

    def coordinate(self, agent: int) -> str:
        """What an entry of agent ``agent``'s q is called ("joint", "axis": `Plant.coordinate`)."""
        return self.plant.coordinate_of(self.theta[agent])


@dataclass(frozen=True)
class ObserverGains:
    """FTESO gains α [3] and exponent a = (β + 1)/2 (docs/model.md §3.2)."""

    alpha: tuple[float, float, float]
    beta: float
    a: float


@dataclass(frozen=True)
class ControllerParams:
    """The tracking controller and its funnel (docs/model.md §3.3)."""

    k: float  #: funnel gain k_i
    lam: float  #: surface gain λ of s = e2 + λ e1
    performance: Performance  #: ϱ_i(t) without ϱ_i0
    rho0: np.ndarray  #: [n, m] ϱ_i0 per joint after the [D9] rule
    rho0_raised: np.ndarray  #: [n, m] bool, True where [D9] raised ϱ_i0 above ϱ_0
    feedforward: str = "none"  #: "none" | "gravity" | "model": what τ adds to M̂ u
    sample_period: float = 0.0  #: zero-order hold period of u and τ (s); 0: continuous


@dataclass(frozen=True)
class SensingParams:
    """The observer's measured position y = Q(q + n), sampled and held [D13]."""

    noise: float = 0.0  #: standard deviation of n per joint (rad)
    quantum: float = 0.0  #: Q's step (rad); 0: no rounding
    period: float = 0.0  #: sensor period (s); 0: exact, continuous q (the paper's)
    key: int = 0  #: the run's generator key (`rng.seed_key` of ``run.seed``)

    @property
    def sampled(self) -> bool:
        """Whether the observer sees a sampled, held y instead of q itself."""
        return self.period > 0

    @property
    def taichi_form(self) -> str:
        """The engine's form of this sensor (`sensing_ti`)."""
        name = "SampledSensorForm" if self.sampled else "ExactSensorForm"
        return f"engine.model.sensing_ti:{name}"


@dataclass(frozen=True)
class ActuationParams:
    """The actuators' limit and what the observer is told of the input [D14]."""

    tau_max: float | None = None  #: |τ| per joint at most (N·m); None: no saturation
    observer_input: str = "applied"  #: "applied": M̂⁻¹(τ − feedforward); "commanded": u

    @property
    def saturated(self) -> bool:
        """Whether τ is clipped."""
        return self.tau_max is not None

    @property
    def taichi_form(self) -> str:
        """The engine's form of these actuators (`actuation_ti`)."""
        name = "IdealActuatorForm"
        if self.saturated:
            name = ("SaturatedCommandedActuatorForm" if self.observer_input == "commanded"
                    else "SaturatedActuatorForm")
        return f"engine.model.actuation_ti:{name}"


@dataclass(frozen=True)
class LinkParams:
    """Imperfect links [D12]: what each agent holds of its neighbours' φ_j.

    Directed edge ``2e`` is the view of edge e's first endpoint i of its second j (messages
    from j to i), ``2e + 1`` the view of j of i. Sampled links: every agent j sends (φ, ς)
    every ``every`` ticks (message k at tick k · every + its phase p_j); on directed edge c
    it arrives ``delay[c]`` ticks later, unless lost or cut. Continuous delayed links
    (``continuous``): agent i sees φ_j(t − τ_c), τ_c = ``delay[c]`` ticks; the engine keeps
    each agent's (φ, ς) every ``every`` ticks (its history) and interpolates them
    (docs/model.md §9.5); the reference reads its own solver's past.
    """

    #: ticks between sends (continuous: between the history's entries); 0: the paper's
    #: exact, instant links
    every: int = 0
    delay: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  #: [2l] ticks
    hold: str = "zero"  #: "zero": the newest φ_j; "first": extrapolated with its ς_j
    loss: float = 0.0  #: probability that a message is lost
    burst: float = 0.0  #: mean burst length (messages) of Gilbert–Elliott losses; 0: none
    range_cut: bool = False  #: no delivery while the true distance is ≥ R_ij
    key: int = 0  #: the run's generator key (`rng.seed_key` of ``run.seed``)
    continuous: bool = False  #: delayed continuous links (``comms.period = 0``), not sampled
    tick: float = 0.0  #: the length of a tick, run.dt (s)
    #: [n] ticks (sampled links): agent j sends message k at tick k · every + phase[j]
    #: (seeded under ``comms.phase``, else zeros)
    phase: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    @property
    def viewed(self) -> bool:
        """Whether agents act on their own views φ̃_ij instead of their neighbours' φ_j."""
        return self.every > 0

    @property
    def sampled(self) -> bool:
        """Whether the views are messages, sent and received at instants (held between)."""
        return self.viewed and not self.continuous

    @property
    def taichi_form(self) -> str:
        """The engine's form of these links (`links_ti`)."""
        name = "ExactLinksForm"
        if self.continuous:
            name = "ContinuousLinksForm"
        elif self.sampled:
            name = "FirstHoldLinksForm" if self.hold == "first" else "ZeroHoldLinksForm"
        return f"engine.model.links_ti:{name}"

    @property
    def ring(self) -> int:
        """K, the sends each agent keeps. Sampled: message k is read at its arrival, at most
        ⌊max delay / every⌋ sends later. Continuous: the view at t interpolates the entries
        ⌊(t − τ)/T⌋ and the next one while the newest is ⌊t/T⌋ at most, so ⌈max delay / T⌉
        + 2 entries, and one more for a stage time on an entry's boundary."""
        most = int(self.delay.max(initial=0))
        if self.continuous:
            return -(-most // self.every) + 3
        return most // max(self.every, 1) + 1

    @cached_property
    def delay_groups(self) -> tuple[tuple[float, np.ndarray], ...]:
        """The distinct delays τ = delay · tick (s), ascending, each with the [2l] mask of
        the directed edges it holds on (a continuous link's view reads the past once per
        delay, `links.delayed_views`)."""
        return tuple((float(ticks * self.tick), self.delay == ticks)
                     for ticks in np.unique(self.delay))

    @property
    def bad_to_good(self) -> float:
        """Gilbert–Elliott: P(bad → good) per message, 1 / burst."""
        return 1.0 / self.burst if self.burst > 0 else 1.0

    @property
    def good_to_bad(self) -> float:
        """Gilbert–Elliott: P(good → bad) per message, so that the stationary loss is
        ``loss``: loss · P(b→g) / (1 − loss)."""
        return self.loss * self.bad_to_good / (1.0 - self.loss)


class Parameters(Protocol):
    """What the equations read: n and the parts above (a `Problem` is one)."""

    @property
    def n(self) -> int: ...
    @property
    def dims(self) -> Dims: ...
    @property
    def edges(self) -> EdgeArrays: ...
    @property
    def generator(self) -> GeneratorParams: ...
    @property
    def arms(self) -> ArmParams: ...
    @property
    def observer(self) -> ObserverGains: ...
    @property
    def controller(self) -> ControllerParams: ...
    @property
    def sensing(self) -> SensingParams: ...
    @property
    def links(self) -> LinkParams: ...
    @property
    def actuation(self) -> ActuationParams: ...
