"""The scenario schema: frozen dataclasses, one per section, with defaults and ranges.

A scenario has the sections ``[graph]``, ``[generator]``, ``[observer]``, ``[controller]``,
``[arms]``, ``[disturbance]``, ``[comms]``, ``[sensing]``, ``[actuation]``, ``[run]``,
``[metrics]`` and ``[record]`` (plus top-level ``name`` and ``description``). Every key has
a type, a default (the numbers of docs/model.md) and numeric limits in its field metadata;
`engine.config.validation` checks plain data against them. Agent and edge indices are
0-based (the paper's agent 1 is agent 0).
"""

from __future__ import annotations

import math
import typing
from dataclasses import dataclass, field
from typing import Any, Literal

from .toml import dump_toml

Vec2 = tuple[float, float]
#: Rows of numbers whose width a later stage checks (a plant's parameters, [n, m] angles).
Rows = tuple[tuple[float, ...], ...]
#: The plants ``arms.model`` names (`engine.model.plants.PLANTS`).
PlantName = Literal["two_link", "serial", "point_mass"]


def _c(**limits: float) -> dict[str, Any]:
    """Field metadata: numeric limits ``gt``, ``ge``, ``lt``, ``le`` and a ``doc``."""
    return dict(limits)


@dataclass(frozen=True)
class GraphConfig:
    """The desired formation F* = (G*, φ*) and the virtual agents' start (docs/model.md §1, §4)."""

    family: Literal["explicit", "strip", "sheet", "random", "tetrahelix", "lattice3d",
                    "random3d"] = field(
        default="explicit", metadata={"doc": "explicit edges, or a Henneberg family (strip, "
                                      "sheet, random in the plane; tetrahelix, lattice3d, "
                                      "random3d in space)"}
    )
    n: int = field(default=4, metadata=_c(ge=2, doc="number of agents"))
    edges: tuple[tuple[int, int], ...] = field(
        default=(), metadata={"doc": "[l, 2] 0-based agent pairs"}
    )
    distances: tuple[float, ...] = field(
        default=(), metadata=_c(gt=0, doc="[l] desired distances Δ_ij (m); empty: from target")
    )
    target: Rows = field(
        default=(), metadata={"doc": "[n, d] desired positions φ* (m), used for certification; "
                              "d = 2 (the plane) or 3 (space)"}
    )
    initial: Rows = field(
        default=(), metadata={"doc": "[n, d] initial virtual positions φ(0) (m)"}
    )
    perturbation: float = field(
        default=0.1, metadata=_c(ge=0, doc="families: φ(0) = φ* + U(−p, p) per coordinate (m)")
    )
    rotation: float = field(
        default=0.0, metadata={"doc": "families: φ(0) rotated about the centroid (rad)"}
    )
    translation: Vec2 = field(default=(0.0, 0.0), metadata={"doc": "families: φ(0) shift (m)"})
    jitter: float = field(
        default=0.15, metadata=_c(ge=0, lt=0.5, doc="random family: lattice jitter (m)")
    )
    certify_limit: int = field(
        default=20000,
        metadata=_c(ge=0, doc="families: pebble game and rank of R up to this n; explicit "
                    "graphs: the numerical rank (when the peel does not certify) up to it"),
    )
    distance_tol: float = field(
        default=1e-3,
        metadata=_c(ge=0, doc="explicit graphs: largest relative |‖φ*_i − φ*_j‖ − Δ_ij| / Δ_ij "
                    "when both distances and target are given"),
    )
    rigidity_tol: float = field(
        default=1e-12,
        metadata=_c(gt=0, lt=1, doc="rank R counts σ > tol·σ_max; a peeled triangle's aspect "
                    "must exceed it"),
    )


@dataclass(frozen=True)
class GeneratorConfig:
    """Module I, the prescribed-performance signal generator (docs/model.md §2)."""

    gain: float = field(default=0.2, metadata=_c(gt=0, doc="k_ij"))
    safety_radius: float | tuple[float, ...] = field(
        default=0.2, metadata=_c(gt=0, doc="r_i (m), scalar or [n]")
    )
    comm_radius: float | tuple[float, ...] = field(
        default=5.0, metadata=_c(gt=0, doc="R_i (m), scalar or [n]")
    )
    rho_inf: float = field(default=0.03, metadata=_c(gt=0, lt=1, doc="ϱ_∞ of ϱ_ij (ϱ_ij(0) = 1)"))
    decay: float = field(default=1.0, metadata=_c(gt=0, doc="l_g (1/s) [D1]"))
    form: Literal["exponential", "finite_time"] = field(
        default="exponential", metadata={"doc": "the funnel ϱ_ij(t): exponential decay [D1] or "
                                         "the finite-time form reaching ϱ_∞ at T_f"})
    t_f: float = field(default=5.0, metadata=_c(gt=0, doc="T_f (s) of the finite-time form"))
    law: Literal["ppc", "gradient"] = field(
        default="ppc", metadata={"doc": "ppc: ς = v − Σ k p ξ (φ_i − φ_j) (docs/model.md §2); "
                                 "gradient: the same gains without the log transform, ς = v − "
                                 "Σ k ϖ_ij (φ_i − φ_j), for comparison (no funnel guard then)"})
    kappa: float = field(default=2.0, metadata=_c(gt=1, doc="κ of the finite-time form"))
    velocity_mode: Literal["leader", "broadcast"] = field(
        default="leader", metadata={"doc": "the reference velocity v_i(t): the leader's alone, "
                                    "n·v0 [D2], or v0 to every agent"})
    leader: int = field(default=0, metadata=_c(ge=0, doc="0-based leader id [D2]"))
    velocity_amplitude: float = field(default=1.0, metadata=_c(ge=0, doc="|v0| (m/s)"))
    velocity_frequency: float = field(default=0.5, metadata=_c(ge=0, doc="v0 = A[sin ωt, cos ωt]"))


@dataclass(frozen=True)
class ObserverConfig:
    """The finite-time extended state observer, per joint (docs/model.md §3.2)."""

    alpha: tuple[float, float, float] = field(
        default=(7.0, 15.0, 10.0), metadata=_c(gt=0, doc="α1, α2, α3 [D6]")
    )
    beta: float = field(default=0.5, metadata=_c(gt=0, le=1, doc="0<β<1 FTESO, β=1 LESO"))
    bandwidth: float | None = field(
        default=None, metadata=_c(gt=0, doc="ω_o: when set, α = (3ω_o, 3ω_o², ω_o³)")
    )
    scale: float = field(
        default=1.0, metadata=_c(gt=0, doc="c: the gains become (α1 c, α2 c², α3 c³), the "
                                 "observer's time scale divided by c")
    )
    input: Literal["applied", "commanded"] = field(
        default="applied", metadata={"doc": "what drives the observer's x̂_2 [D14]: the input "
                                     "the actuators applied, M̂⁻¹(τ − feedforward) (the usual "
                                     "ADRC practice), or the commanded u (the paper's form)"})


@dataclass(frozen=True)
class ControllerConfig:
    """The prescribed-performance tracking controller, per joint (docs/model.md §3.3)."""

    k: float = field(default=5.0, metadata=_c(gt=0, doc="k_i"))
    lam: float = field(default=5.0, metadata=_c(gt=0, doc="λ of s = e2 + λ e1"))
    rho0: float = field(default=6.0, metadata=_c(gt=0, doc="ϱ_0 of the tracking funnel"))
    rho_inf: float = field(default=0.03, metadata=_c(gt=0, doc="ϱ_∞ of the tracking funnel"))
    decay: float = field(default=1.0, metadata=_c(gt=0, doc="l_t (1/s) [D8]"))
    form: Literal["exponential", "finite_time"] = field(
        default="exponential", metadata={"doc": "the funnel ϱ_i(t): exponential decay [D8] or "
                                         "the finite-time form reaching ϱ_∞ at T_f"})
    t_f: float = field(default=5.0, metadata=_c(gt=0, doc="T_f (s) of the finite-time form"))
    kappa: float = field(default=2.0, metadata=_c(gt=1, doc="κ of the finite-time form"))
    rho0_rule: Literal["auto", "fixed"] = field(
        default="auto", metadata={"doc": "ϱ_i0: raised where |s_i(0)| would start outside the "
                                  "funnel (auto) [D9], or rho0 as given (fixed)"})
    rho0_margin: float = field(
        default=1.25, metadata=_c(gt=1, doc="auto rule: ϱ_i0 = max(ϱ_0, margin·|s_i(0)|) [D9]")
    )
    feedforward: Literal["none", "gravity", "model"] = field(
        default="none", metadata={"doc": "τ = M̂ u (none, the paper's eq.), τ = M̂ u + Ĝ(q) "
                                  "(gravity), or τ = M̂ u + Ĉ(q, q̇) q̇ + Ĝ(q) (model), with the "
                                  "nominal θ̂ (docs/model.md §3.3)"})
    sample_period: float = field(
        default=0.0,
        metadata=_c(ge=0, doc="digital controller: u and τ computed at every multiple of this "
                    "period (s) and held between (zero-order hold); 0: continuous"),
    )


@dataclass(frozen=True)
class SensingConfig:
    """The observer's measured position y_i = Q(q_i + n_i), sampled and held [D13]; off
    (the paper's exact q) unless a key is set."""

    noise: float = field(
        default=0.0, metadata=_c(ge=0, doc="standard deviation of the Gaussian n_i per joint "
                                 "(rad; m for point masses), drawn at every sensor instant")
    )
    period: float = field(
        default=0.0, metadata=_c(ge=0, doc="sensor period (s), a whole multiple of run.dt; "
                                 "0: the control period of a digital controller, else 1 ms "
                                 "(when noise or quantum is set)")
    )
    quantum: float = field(
        default=0.0, metadata=_c(ge=0, doc="Q rounds to this step (rad; m for point masses); "
                                 "0: no rounding")
    )


@dataclass(frozen=True)
class ActuationConfig:
    """The actuators' limits [D14]."""

    tau_max: float | None = field(
        default=None, metadata=_c(gt=0, doc="τ clipped to ±tau_max per joint (N·m; N for point "
                                  "masses); unset: no saturation")
    )


@dataclass(frozen=True)
class CommsConfig:
    """What an agent has received of its neighbours' φ_j [D12]; off (the paper's exact,
    instant, continuous exchange) unless ``period`` is set."""

    period: float = field(
        default=0.0, metadata=_c(ge=0, doc="sampled links: every agent sends φ_j and ς_j at "
                                 "each multiple of this period (s), a whole multiple of "
                                 "run.dt; 0: continuous links, exact or delayed by delay")
    )
    delay: float | tuple[float, ...] = field(
        default=0.0, metadata=_c(ge=0, doc="τ (s) from send to arrival, whole multiples of "
                                 "run.dt: one number, or [l] one per edge")
    )
    delay_max: float = field(
        default=0.0, metadata=_c(ge=0, doc="when above delay: τ of each directed edge seeded "
                                 "uniform in [delay, delay_max], rounded to run.dt")
    )
    hold: Literal["zero", "first"] = field(
        default="zero", metadata={"doc": "what agent i uses between messages: the newest φ_j "
                                  "it holds (zero), or that φ_j extrapolated with the ς_j sent "
                                  "beside it (first)"})
    loss: float = field(
        default=0.0, metadata=_c(ge=0, lt=1, doc="probability that a message is lost (the "
                                 "mean over bursts)")
    )
    burst: float = field(
        default=0.0, metadata=_c(ge=0, doc="Gilbert–Elliott bursts: mean burst length in "
                                 "messages (>= 1); 0: independent losses")
    )
    range_cut: bool = field(
        default=False, metadata={"doc": "a message is not delivered while the true distance "
                                 "is at least R_ij"}
    )
    phase: bool = field(
        default=False, metadata={"doc": "sampled links: agent j sends at k period + p_j, p_j "
                                 "seeded uniform on the ticks of [0, period) (stream "
                                 "'phase'); false: every agent at k period"}
    )


@dataclass(frozen=True)
class ArmsConfig:
    """Module II plants (docs/model.md §3.1, §8): the model, its parameters and start."""

    model: PlantName | tuple[PlantName, ...] = field(
        default="two_link", metadata={"doc": "the plant of every agent: the paper's two-link "
                                      "arm, a revolute chain from a link table, or a point mass "
                                      "(a double integrator per coordinate); a list: one plant "
                                      "per agent group, all with the same m (docs/model.md §8.3)"})
    group: tuple[int, ...] = field(
        default=(), metadata=_c(ge=0, doc="with a list of models: agent i is in group "
                                "group[i mod len] (a 0-based index into arms.model); empty: "
                                "group i mod len(arms.model)"))
    theta: Rows = field(
        default=(), metadata={"doc": "parameter sets, cycled over agents: two_link a1..a5, "
                              "point_mass (mass,), serial 16 numbers per link (docs/model.md "
                              "§3.1); empty: the model's defaults (two_link: the paper's four); "
                              "with a list of models: one set per group, in its model's layout"}
    )
    nominal: Rows = field(
        default=(), metadata={"doc": "controller's θ̂ sets (layout of theta), cycled (with a "
                              "list of models: one per group); empty: θ̂ = θ [D4]"}
    )
    q0: Rows = field(default=(), metadata={"doc": "[n, m] initial q (rad; m for point "
                                               "masses); empty: φ(0) + U(−q0_offset, "
                                               "q0_offset)"})
    dq0: Rows = field(
        default=(), metadata={"doc": "[n, m] initial q̇ (rad/s; m/s for point masses); empty: zero"}
    )
    g: float = field(default=9.81, metadata=_c(ge=0, doc="gravity (m/s²)"))
    gravity_direction: tuple[float, float, float] = field(
        default=(0.0, -1.0, 0.0),
        metadata={"doc": "serial: direction of gravity in the base frame (normalised)"},
    )
    theta_band: float = field(
        default=0.0, metadata=_c(ge=0, lt=1, doc="θ_i = cycled set · (1 + U(−band, band))")
    )
    q0_offset: float = field(
        default=0.1, metadata=_c(ge=0, doc="empty q0: q(0) = φ(0) + U(−offset, offset) "
                                 "(rad; m for point masses)")
    )


@dataclass(frozen=True)
class DisturbanceConfig:
    """External torque disturbance d_i(t) [D5]."""

    model: Literal["sine", "step", "none"] = field(
        default="sine", metadata={"doc": "d_i(t): A sin(ωt + ψ_i), a step of A at step_time, "
                                  "or none [D5]"})
    amplitude: float = field(default=0.5, metadata=_c(ge=0, doc="A (N·m; N for point masses)"))
    omega: float = field(default=1.0, metadata=_c(ge=0, doc="ω (rad/s) of the sine model"))
    phase_step: float = field(
        default=math.pi / 4, metadata={"doc": "ψ_i = i·phase_step (rad), 0-based i"}
    )
    step_time: float = field(default=1.0, metadata=_c(ge=0, doc="onset (s) of the step model"))


@dataclass(frozen=True)
class RunConfig:
    """Time grid, executor and numerics."""

    t_end: float = field(default=20.0, metadata=_c(gt=0, doc="horizon (s)"))
    dt: float | Literal["auto"] = field(
        default=1e-4,
        metadata=_c(gt=0, doc="tick of the time grid (samples, control, sensor and link instants "
                    "lie on it; the engine's step under step_policy = fixed) (s), or "
                    "'auto' (a quarter of RK4's stability bound)"),
    )
    sample_dt: float = field(default=0.01, metadata=_c(gt=0, doc="recording interval (s)"))
    backend: Literal["taichi", "reference"] = field(
        default="taichi", metadata={"doc": "executor: the Taichi engine, or the numpy/scipy "
                                    "reference"})
    precision: Literal["f64", "f32"] = field(
        default="f64", metadata={"doc": "the engine's float (the reference is always f64)"})
    threads: int = field(default=0, metadata=_c(ge=0, doc="CPU threads of the engine; 0: all"))
    seed: int = field(default=0, metadata=_c(ge=0, doc="seed of every random choice"))
    method: Literal["DOP853", "RK45", "RK23", "Radau", "BDF", "LSODA"] = field(
        default="DOP853", metadata={"doc": "the reference's scipy solve_ivp method"})
    rtol: float = field(default=1e-10, metadata=_c(gt=0, lt=1, doc="reference solver rtol"))
    atol: float = field(default=1e-12, metadata=_c(gt=0, doc="reference solver atol"))
    engine_mode: Literal["auto", "serial", "parallel"] = field(
        default="auto", metadata={"doc": "the engine's loops: serial (one launch per batch of "
                                  "samples, for small n), parallel, or chosen by n (auto)"})
    integrator: Literal["cascade", "rk4"] = field(
        default="cascade",
        metadata={"doc": "engine: 'cascade' (Module I by RK4, Module II per agent in registers "
                  "by run.arm_scheme, docs/model.md §7.2) or 'rk4' (one RK4 of the whole loop)"},
    )
    arm_scheme: Literal["rk4", "ars443", "ars222"] = field(
        default="rk4",
        metadata={"doc": "cascade: Module II's scheme, RK4 (on substeps of Module I's own "
                  "step, or on its stages with a shared step), or the funnel-preserving IMEX "
                  "ARS(4,4,3) (order 3) or ARS(2,2,2) (order 2)"},
    )
    step_policy: Literal["stiffness", "fixed"] = field(
        default="stiffness",
        metadata={"doc": "engine: 'stiffness' (dt(t) from the known rates, docs/model.md §7.3) "
                  "or 'fixed' (run.dt every step)"},
    )
    step_safety: float = field(
        default=0.7, metadata=_c(gt=0, le=1, doc="'stiffness' steps: fraction of the explicit "
                                 "parts' stability bound at t")
    )
    dt_max: float = field(
        default=3.5e-4, metadata=_c(gt=0, doc="'stiffness' steps: largest step (s), for accuracy "
                                    "(unused under engine_rtol)")
    )
    engine_rtol: float = field(
        default=0.0, metadata=_c(ge=0, le=1e-2, doc="'stiffness' steps: the engine's stated "
                                 "accuracy, the largest error over every sample relative to "
                                 "each quantity's largest magnitude (φ, q, x̂); the step caps "
                                 "come from measured error models (docs/model.md §7.4) instead "
                                 "of dt_max and generator_dt_max; 0: those caps")
    )
    generator_step: Literal["own", "shared"] = field(
        default="own",
        metadata={"doc": "cascade with Module II by RK4: 'own' (Module I on steps from its own "
                  "stability bound, Module II on substeps of each, docs/model.md §7.2) or "
                  "'shared' (one step for both)"},
    )
    generator_safety: float = field(
        default=0.7, metadata=_c(gt=0, le=1, doc="'own' generator steps: fraction of Module I's "
                                 "stability bound at t")
    )
    generator_substeps: int = field(
        default=0, metadata=_c(ge=0, le=32, doc="'own' generator steps: Module II's steps per "
                               "step of Module I; 0: the most within its bound and "
                               "generator_dt_max")
    )
    generator_dt_max: float = field(
        default=7e-4, metadata=_c(gt=0, doc="'own' generator steps: largest step (s), for the "
                                  "accuracy of the φ and ς Module II reads (unused under "
                                  "engine_rtol)")
    )


@dataclass(frozen=True)
class MetricsConfig:
    """Tolerances of the docs/model.md §5 metrics."""

    observer_tol: tuple[float, float, float] = field(
        default=(1e-3, 1e-2, 1e-1),
        metadata=_c(gt=0, doc="settling tolerance of |x̂_k − x_k| for k = 1, 2, 3"),
    )
    formation_tol: float = field(default=1e-2, metadata=_c(gt=0, doc="|‖φ_i−φ_j‖ − Δ_ij| (m)"))
    pair_limit: int = field(
        default=20000, metadata=_c(ge=0, doc="all-pairs clearance computed up to this n")
    )
    tracking_tol: float = field(default=1e-2,
                                metadata=_c(gt=0, doc="|q_i − φ_i| (rad; m for point masses)"))


@dataclass(frozen=True)
class RecordConfig:
    """What the HDF5 writer stores, and how."""

    agents: Literal["all", "none"] | int = field(
        default="all", metadata=_c(ge=1, doc="per-agent series: all, none, or N seeded ids")
    )
    edges: Literal["all", "none"] | int = field(
        default="all", metadata=_c(ge=1, doc="per-edge series: all, none, or N seeded ids")
    )
    compression: Literal["gzip", "lzf", "none"] = field(
        default="gzip", metadata={"doc": "gzip (deflate) is decoded by every HDF5 tool; LZF only "
                                  "by h5py (or a loaded plugin)"})
    gzip_level: int = field(default=1, metadata=_c(ge=1, le=9, doc="gzip level"))
    buffer_mb: float = field(default=16.0, metadata=_c(gt=0, doc="frames buffered before a write"))
    checkpoint_every: float = field(
        default=0.0, metadata=_c(ge=0, doc="simulated seconds between checkpoints; 0: none")
    )


@dataclass(frozen=True)
class Scenario:
    """A complete, validated scenario: one frozen dataclass per TOML section.

    Made by `load_scenario` (which validates every key and names a bad one);
    ``ppc-swarm scenario new`` writes one as a TOML file with every key documented.

    Parameters
    ----------
    name, description : str
        The scenario's name (a file's default is its stem) and a line about it.
    graph : GraphConfig
        The desired formation: a family or explicit edges, n, the target and start (§1, §4).
    generator : GeneratorConfig
        Module I: gains, radii, the edge funnels, the reference velocity (§2).
    observer : ObserverConfig
        The finite-time extended state observer (§3.2).
    controller : ControllerConfig
        The tracking controller and its funnel (§3.3–3.4).
    arms : ArmsConfig
        The plants: model, parameters, initial joint angles (§3.1, §8).
    disturbance : DisturbanceConfig
        The external torque d_i(t) [D5].
    comms, sensing, actuation : CommsConfig, SensingConfig, ActuationConfig
        An imperfect world: sampled, delayed, lossy links; the sensor; the torque limit (§9).
    run : RunConfig
        Horizon, time grid, executor, precision, threads, seed, solver and step policy.
    metrics : MetricsConfig
        The tolerances of the metrics (§5).
    record : RecordConfig
        What the run file stores, compression, checkpoints.
    """

    name: str = "custom"
    description: str = ""
    graph: GraphConfig = GraphConfig()
    generator: GeneratorConfig = GeneratorConfig()
    observer: ObserverConfig = ObserverConfig()
    controller: ControllerConfig = ControllerConfig()
    arms: ArmsConfig = ArmsConfig()
    disturbance: DisturbanceConfig = DisturbanceConfig()
    comms: CommsConfig = CommsConfig()
    sensing: SensingConfig = SensingConfig()
    actuation: ActuationConfig = ActuationConfig()
    run: RunConfig = RunConfig()
    metrics: MetricsConfig = MetricsConfig()
    record: RecordConfig = RecordConfig()

    def to_toml(self, documented: bool = False) -> str:
        """The fully resolved scenario as TOML text (every key, defaults included);
        ``documented``: with every section's and key's meaning as comments."""
        return dump_toml(self, documented)


SECTIONS: dict[str, type] = {
    name: tp
    for name, tp in typing.get_type_hints(Scenario).items()
    if name not in ("name", "description")
}


__all__ = [
    "SECTIONS",
    "ActuationConfig",
    "ArmsConfig",
    "CommsConfig",
    "ControllerConfig",
    "DisturbanceConfig",
    "GeneratorConfig",
    "GraphConfig",
    "MetricsConfig",
    "ObserverConfig",
    "RecordConfig",
    "RunConfig",
    "Scenario",
    "SensingConfig",
]
