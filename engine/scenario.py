"""Scenarios: TOML files validated into frozen dataclasses.

A scenario has the sections ``[graph]``, ``[generator]``, ``[observer]``, ``[controller]``,
``[arms]``, ``[disturbance]``, ``[run]`` and ``[metrics]`` (plus top-level ``name`` and
``description``). Every key has a type, a default (SPEC.md numbers) and a range; an
unknown key, a wrong type, a non-finite number or an out-of-range value raises
`ScenarioError` naming the key, the value and what is allowed.

Agent and edge indices in a scenario are 0-based (the paper's agent 1 is agent 0).
Cross-field checks (array lengths against ``graph.n``, distances against the safety and
communication radii, funnels at t = 0) happen when the scenario becomes a `Problem`.
"""

from __future__ import annotations

import json
import math
import tomllib
import types
import typing
from dataclasses import asdict, dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any, Literal, Union, get_args, get_origin

from .errors import ScenarioError

Vec2 = tuple[float, float]
Theta = tuple[float, float, float, float, float]

#: The four arm parameter sets of the paper (SPEC §3.1), a1..a5.
PAPER_THETA: tuple[Theta, ...] = (
    (0.64, 1.10, 0.08, 0.64, 0.32),
    (0.76, 1.17, 0.14, 0.96, 0.44),
    (0.91, 1.26, 0.22, 1.27, 0.58),
    (1.10, 1.36, 0.32, 1.67, 0.73),
)


def _c(**limits: float) -> dict[str, Any]:
    """Field metadata: numeric limits ``gt``, ``ge``, ``lt``, ``le`` and a ``doc``."""
    return dict(limits)


@dataclass(frozen=True)
class GraphConfig:
    """The desired formation F* = (G*, φ*) and the virtual agents' start (SPEC §1, §4)."""

    family: Literal["explicit", "strip", "sheet", "random"] = field(
        default="explicit", metadata={"doc": "explicit edges, or a Henneberg family"}
    )
    n: int = field(default=4, metadata=_c(ge=2, doc="number of agents"))
    edges: tuple[tuple[int, int], ...] = field(
        default=(), metadata={"doc": "[l, 2] 0-based agent pairs"}
    )
    distances: tuple[float, ...] = field(
        default=(), metadata=_c(gt=0, doc="[l] desired distances Δ_ij (m); empty: from target")
    )
    target: tuple[Vec2, ...] = field(
        default=(), metadata={"doc": "[n, 2] desired positions φ* (m), used for certification"}
    )
    initial: tuple[Vec2, ...] = field(
        default=(), metadata={"doc": "[n, 2] initial virtual positions φ(0) (m)"}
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
        default=20000, metadata=_c(ge=0, doc="run the pebble game and R Rᵀ eigenvalue up to this n")
    )


@dataclass(frozen=True)
class GeneratorConfig:
    """Module I, the prescribed-performance signal generator (SPEC §2)."""

    gain: float = field(default=0.2, metadata=_c(gt=0, doc="k_ij"))
    safety_radius: float | tuple[float, ...] = field(
        default=0.2, metadata=_c(gt=0, doc="r_i (m), scalar or [n]")
    )
    comm_radius: float | tuple[float, ...] = field(
        default=5.0, metadata=_c(gt=0, doc="R_i (m), scalar or [n]")
    )
    rho_inf: float = field(default=0.03, metadata=_c(gt=0, lt=1, doc="ϱ_∞ of ϱ_ij (ϱ_ij(0) = 1)"))
    decay: float = field(default=1.0, metadata=_c(gt=0, doc="l_g (1/s) [D1]"))
    form: Literal["exponential", "finite_time"] = "exponential"
    t_f: float = field(default=5.0, metadata=_c(gt=0, doc="T_f (s) of the finite-time form"))
    #: "ppc": ς = v − Σ k p ξ (φ_i − φ_j) (SPEC §2); "gradient": the same gains without the
    #: log transform, ς = v − Σ k ϖ_ij (φ_i − φ_j), for comparison (no funnel guard then).
    law: Literal["ppc", "gradient"] = "ppc"
    kappa: float = field(default=2.0, metadata=_c(gt=1, doc="κ of the finite-time form"))
    velocity_mode: Literal["leader", "broadcast"] = "leader"
    leader: int = field(default=0, metadata=_c(ge=0, doc="0-based leader id [D2]"))
    velocity_amplitude: float = field(default=1.0, metadata=_c(ge=0, doc="|v0| (m/s)"))
    velocity_frequency: float = field(default=0.5, metadata=_c(ge=0, doc="v0 = A[sin ωt, cos ωt]"))


@dataclass(frozen=True)
class ObserverConfig:
    """The finite-time extended state observer, per joint (SPEC §3.2)."""

    alpha: tuple[float, float, float] = field(
        default=(7.0, 15.0, 10.0), metadata=_c(gt=0, doc="α1, α2, α3 [D6]")
    )
    beta: float = field(default=0.5, metadata=_c(gt=0, le=1, doc="0<β<1 FTESO, β=1 LESO"))
    bandwidth: float | None = field(
        default=None, metadata=_c(gt=0, doc="ω_o: when set, α = (3ω_o, 3ω_o², ω_o³)")
    )


@dataclass(frozen=True)
class ControllerConfig:
    """The prescribed-performance tracking controller, per joint (SPEC §3.3)."""

    k: float = field(default=5.0, metadata=_c(gt=0, doc="k_i"))
    lam: float = field(default=5.0, metadata=_c(gt=0, doc="λ of s = e2 + λ e1"))
    rho0: float = field(default=6.0, metadata=_c(gt=0, doc="ϱ_0 of the tracking funnel"))
    rho_inf: float = field(default=0.03, metadata=_c(gt=0, doc="ϱ_∞ of the tracking funnel"))
    decay: float = field(default=1.0, metadata=_c(gt=0, doc="l_t (1/s) [D8]"))
    form: Literal["exponential", "finite_time"] = "exponential"
    t_f: float = field(default=5.0, metadata=_c(gt=0, doc="T_f (s) of the finite-time form"))
    kappa: float = field(default=2.0, metadata=_c(gt=1, doc="κ of the finite-time form"))
    rho0_rule: Literal["auto", "fixed"] = "auto"
    rho0_margin: float = field(
        default=1.25, metadata=_c(gt=1, doc="auto rule: ϱ_i0 = max(ϱ_0, margin·|s_i(0)|) [D9]")
    )


@dataclass(frozen=True)
class ArmsConfig:
    """Module II plants: two-link arms (SPEC §3.1)."""

    theta: tuple[Theta, ...] = field(
        default=PAPER_THETA, metadata=_c(gt=0, doc="parameter sets a1..a5, cycled over agents")
    )
    nominal: tuple[Theta, ...] = field(
        default=(), metadata=_c(gt=0, doc="controller's θ̂ sets, cycled; empty: θ̂ = θ [D4]")
    )
    q0: tuple[Vec2, ...] = field(default=(), metadata={"doc": "[n, 2] initial joint angles (rad)"})
    dq0: tuple[Vec2, ...] = field(
        default=(), metadata={"doc": "[n, 2] initial joint rates (rad/s); empty: zero"}
    )
    g: float = field(default=9.81, metadata=_c(ge=0, doc="gravity (m/s²)"))
    theta_band: float = field(
        default=0.0, metadata=_c(ge=0, lt=1, doc="θ_i = cycled set · (1 + U(−band, band))")
    )
    q0_offset: float = field(
        default=0.1, metadata=_c(ge=0, doc="empty q0: q(0) = φ(0) + U(−offset, offset) (rad)")
    )


@dataclass(frozen=True)
class DisturbanceConfig:
    """External torque disturbance d_i(t) [D5]."""

    model: Literal["sine", "step", "none"] = "sine"
    amplitude: float = field(default=0.5, metadata=_c(ge=0, doc="A (N·m)"))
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
        default=1e-4, metadata=_c(gt=0, doc="fixed RK4 step (s) of the engine, or 'auto'")
    )
    sample_dt: float = field(default=0.01, metadata=_c(gt=0, doc="recording interval (s)"))
    backend: Literal["taichi", "reference"] = "taichi"
    precision: Literal["f64", "f32"] = "f64"
    threads: int = field(default=0, metadata=_c(ge=0, doc="CPU threads of the engine; 0: all"))
    seed: int = field(default=0, metadata=_c(ge=0, doc="seed of every random choice"))
    method: Literal["DOP853", "RK45", "RK23", "Radau", "BDF", "LSODA"] = "DOP853"
    rtol: float = field(default=1e-10, metadata=_c(gt=0, lt=1, doc="reference solver rtol"))
    atol: float = field(default=1e-12, metadata=_c(gt=0, doc="reference solver atol"))
    engine_mode: Literal["auto", "serial", "parallel"] = "auto"


@dataclass(frozen=True)
class MetricsConfig:
    """Tolerances of the SPEC §5 metrics."""

    observer_tol: tuple[float, float, float] = field(
        default=(1e-3, 1e-2, 1e-1),
        metadata=_c(gt=0, doc="settling tolerance of |x̂_k − x_k| for k = 1, 2, 3"),
    )
    formation_tol: float = field(default=1e-2, metadata=_c(gt=0, doc="|‖φ_i−φ_j‖ − Δ_ij| (m)"))
    pair_limit: int = field(
        default=20000, metadata=_c(ge=0, doc="all-pairs clearance computed up to this n")
    )
    tracking_tol: float = field(default=1e-2, metadata=_c(gt=0, doc="|q_i − φ_i| (rad)"))


@dataclass(frozen=True)
class RecordConfig:
    """What the HDF5 writer stores, and how."""

    agents: Literal["all", "none"] | int = field(
        default="all", metadata=_c(ge=1, doc="per-agent series: all, none, or N seeded ids")
    )
    edges: Literal["all", "none"] | int = field(
        default="all", metadata=_c(ge=1, doc="per-edge series: all, none, or N seeded ids")
    )
    compression: Literal["lzf", "gzip", "none"] = "lzf"
    gzip_level: int = field(default=4, metadata=_c(ge=1, le=9, doc="gzip level"))
    buffer_mb: float = field(default=16.0, metadata=_c(gt=0, doc="frames buffered before a write"))
    checkpoint_every: float = field(
        default=0.0, metadata=_c(ge=0, doc="simulated seconds between checkpoints; 0: none")
    )


@dataclass(frozen=True)
class Scenario:
    """A complete, validated scenario."""

    name: str = "custom"
    description: str = ""
    graph: GraphConfig = GraphConfig()
    generator: GeneratorConfig = GeneratorConfig()
    observer: ObserverConfig = ObserverConfig()
    controller: ControllerConfig = ControllerConfig()
    arms: ArmsConfig = ArmsConfig()
    disturbance: DisturbanceConfig = DisturbanceConfig()
    run: RunConfig = RunConfig()
    metrics: MetricsConfig = MetricsConfig()
    record: RecordConfig = RecordConfig()

    def to_toml(self) -> str:
        """The fully resolved scenario as TOML text (every key, defaults included)."""
        return dump_toml(self)

    def with_overrides(self, overrides: dict[str, Any]) -> Scenario:
        """A new scenario with ``{"section.key": value}`` applied and re-validated."""
        data = asdict(self)
        for dotted, value in overrides.items():
            _set_dotted(data, dotted, value)
        return scenario_from_dict(data)


SECTIONS: dict[str, type] = {
    name: tp
    for name, tp in typing.get_type_hints(Scenario).items()
    if name not in ("name", "description")
}


# --------------------------------------------------------------------------- loading


def builtin_names() -> list[str]:
    """Names of the scenarios shipped as package data."""
    root = resources.files("engine") / "scenarios"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def load_scenario(name_or_path: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """Load a built-in scenario by name, or a user's TOML file by path.

    ``overrides`` maps ``"section.key"`` to a value (already parsed) and is applied before
    validation, so an override is checked like a key in the file.
    """
    text, source = _read_source(name_or_path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(str(source), "<file>", f"is not valid TOML: {exc}") from None
    for dotted, value in (overrides or {}).items():
        _set_dotted(data, dotted, value)
    return scenario_from_dict(data)


def _read_source(name_or_path: str | Path) -> tuple[str, str]:
    path = Path(name_or_path)
    if str(name_or_path) in builtin_names() and not path.suffix:
        res = resources.files("engine") / "scenarios" / f"{name_or_path}.toml"
        return res.read_text(encoding="utf-8"), f"scenario {name_or_path!s}"
    if path.is_file():
        return path.read_text(encoding="utf-8"), str(path)
    raise ScenarioError(
        "scenario",
        str(name_or_path),
        f"is neither a built-in scenario ({', '.join(builtin_names())}) nor a TOML file",
    )


def parse_override(text: str) -> tuple[str, Any]:
    """Parse one ``--set section.key=value``; the value is TOML, else a bare string."""
    if "=" not in text:
        raise ScenarioError("--set", text, "expected section.key=value")
    key, raw = (part.strip() for part in text.split("=", 1))
    if not key:
        raise ScenarioError("--set", text, "expected section.key=value")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def _set_dotted(data: dict[str, Any], dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    if len(parts) == 1 and parts[0] in ("name", "description"):
        data[parts[0]] = value
        return
    if len(parts) != 2 or parts[0] not in SECTIONS:
        raise ScenarioError(
            dotted, value, f"expected section.key with section one of {', '.join(SECTIONS)}"
        )
    section = data.setdefault(parts[0], {})
    if not isinstance(section, dict):
        raise ScenarioError(parts[0], section, "expected a table")
    section[parts[1]] = value


def scenario_from_dict(data: dict[str, Any]) -> Scenario:
    """Validate a plain dict (as from TOML) into a `Scenario`."""
    if not isinstance(data, dict):
        raise ScenarioError("scenario", data, "expected a table")
    known = {f.name for f in fields(Scenario)}
    for key in data:
        if key not in known:
            raise ScenarioError(key, data[key], f"unknown key; allowed: {', '.join(sorted(known))}")
    kwargs: dict[str, Any] = {}
    for key in ("name", "description"):
        if key in data:
            if not isinstance(data[key], str):
                raise ScenarioError(key, data[key], "expected a string")
            kwargs[key] = data[key]
    for section, cls in SECTIONS.items():
        if section in data:
            kwargs[section] = _build_section(section, cls, data[section])
    return Scenario(**kwargs)


def _build_section(section: str, cls: type, table: Any) -> Any:
    if not isinstance(table, dict):
        raise ScenarioError(section, table, "expected a table")
    hints = typing.get_type_hints(cls)
    by_name = {f.name: f for f in fields(cls)}
    for key in table:
        if key not in by_name:
            raise ScenarioError(
                f"{section}.{key}", table[key], f"unknown key; allowed: {', '.join(by_name)}"
            )
    kwargs = {}
    for name, value in table.items():
        path = f"{section}.{name}"
        kwargs[name] = _coerce(value, hints[name], path, by_name[name].metadata)
    return cls(**kwargs)


def _describe(tp: Any) -> str:
    origin = get_origin(tp)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(tp))
    if origin in (Union, types.UnionType):
        return " or ".join(_describe(a) for a in get_args(tp) if a is not type(None))
    if origin is tuple:
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of ({_describe(args[0])})"
        return f"a list of {len(args)} ({_describe(args[0])})"
    return {float: "a finite number", int: "an integer", str: "a string", bool: "true/false"}.get(
        tp, str(tp)
    )


def _coerce(value: Any, tp: Any, path: str, meta: Any) -> Any:
    """Check ``value`` against type ``tp`` and the numeric limits in ``meta``."""
    origin = get_origin(tp)
    if origin is Literal:
        if value not in get_args(tp) or isinstance(value, bool):
            raise ScenarioError(path, value, f"expected {_describe(tp)}")
        return value
    if origin in (Union, types.UnionType):
        options = get_args(tp)
        if value is None and type(None) in options:
            return None
        errors = []
        for option in options:
            if option is type(None):
                continue
            try:
                return _coerce(value, option, path, meta)
            except ScenarioError as exc:
                errors.append(exc)
        # Report the range error of a matching type rather than a type mismatch.
        for exc in errors:
            if not exc.expected.startswith("expected"):
                raise exc
        raise ScenarioError(path, value, f"expected {_describe(tp)}")
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ScenarioError(path, value, f"expected {_describe(tp)}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], f"{path}[{i}]", meta) for i, v in enumerate(value))
        if len(value) != len(args):
            raise ScenarioError(path, value, f"expected {_describe(tp)}, got {len(value)}")
        return tuple(
            _coerce(v, a, f"{path}[{i}]", meta)
            for i, (v, a) in enumerate(zip(value, args, strict=True))
        )
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(path, value, "expected a finite number")
        value = float(value)
        if not math.isfinite(value):
            raise ScenarioError(path, value, "expected a finite number")
        _check_limits(value, path, meta)
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(path, value, "expected an integer")
        _check_limits(value, path, meta)
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ScenarioError(path, value, "expected a string")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ScenarioError(path, value, "expected true or false")
        return value
    raise TypeError(f"unsupported field type {tp!r} at {path}")  # programming error


def _check_limits(value: float, path: str, meta: Any) -> None:
    checks = (
        ("gt", lambda v, b: v > b, ">"),
        ("ge", lambda v, b: v >= b, ">="),
        ("lt", lambda v, b: v < b, "<"),
        ("le", lambda v, b: v <= b, "<="),
    )
    for key, ok, _sym in checks:
        if key in meta and not ok(value, meta[key]):
            bounds = [f"{s} {meta[k]:g}" for k, _, s in checks if k in meta]
            raise ScenarioError(path, value, "must be " + " and ".join(bounds))


# --------------------------------------------------------------------------- writing


def dump_toml(scenario: Scenario) -> str:
    """Resolved TOML text of ``scenario``; `load_scenario` of it gives it back."""
    data = asdict(scenario)
    lines = [f"{key} = {_toml_value(data[key])}" for key in ("name", "description")]
    for section in SECTIONS:
        lines += ["", f"[{section}]"]
        for key, value in data[section].items():
            if value is not None:  # an unset optional key (e.g. observer.bandwidth)
                lines.append(f"{key} = {_toml_value(value)}")
    return "\n".join(lines) + "\n"


def _toml_value(value: Any) -> str:
    """One TOML value: string, bool, int, float or (nested) list of those."""
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} as TOML")


__all__ = [
    "ArmsConfig",
    "ControllerConfig",
    "DisturbanceConfig",
    "GeneratorConfig",
    "GraphConfig",
    "MetricsConfig",
    "ObserverConfig",
    "RecordConfig",
    "RunConfig",
    "Scenario",
    "builtin_names",
    "dump_toml",
    "load_scenario",
    "parse_override",
    "scenario_from_dict",
]
