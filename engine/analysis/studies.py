"""The report's two studies on the engine, and their tables.

- the observer: FTESO (β = 0.5) against LESO (β = 1), each with the paper's α and in the
  bandwidth form, with and without the disturbance, in leader and broadcast mode;
- the generator: prescribed performance against the plain gradient law, leader and
  broadcast.

Each variant is one engine run of the scenario with the variant's overrides; its frames
are counted against the constraints (`violations`) and dropped.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config.loading import load_scenario
from ..metrics import describe_settle
from ..model.generator import generator_margin
from ..problem import build_problem
from ..runner import RunResult, simulate

#: A progress callback: called with a note as each run ends.
Tick = Callable[[str], None]


def quiet(_note: str) -> None:
    """The progress callback when none is given."""


#: Observer variants of the study: label → overrides.
OBSERVERS: dict[str, dict[str, Any]] = {
    "FTESO β=0.5 (paper α)": {"observer.beta": 0.5},
    "LESO β=1 (paper α)": {"observer.beta": 1.0},
    "FTESO β=0.5, ω_o=20": {"observer.beta": 0.5, "observer.bandwidth": 20.0},
    "LESO β=1, ω_o=20": {"observer.beta": 1.0, "observer.bandwidth": 20.0},
}
MODES = ("leader", "broadcast")


@dataclass
class Variant:
    """One engine run of a study and what the tables read from it."""

    label: str
    overrides: dict[str, Any]
    result: RunResult
    violations: dict[str, int]


def violations(res: RunResult) -> dict[str, int]:
    """Samples (and sample × edge pairs) outside the constraints, from the kept frames."""
    p = res.problem
    out = {"samples": 0, "funnel_samples": 0, "funnel_edge_samples": 0,
           "collision_edge_samples": 0, "disconnect_edge_samples": 0}
    for f in res.frames or []:
        funnel = ~(generator_margin(f.edge_varpi / f.rho_gen, p.edges) > 0)
        coll = f.edge_dist <= p.edges.r
        disc = f.edge_dist >= p.edges.R
        out["samples"] += 1
        out["funnel_samples"] += int(funnel.any())
        out["funnel_edge_samples"] += int(funnel.sum())
        out["collision_edge_samples"] += int(coll.sum())
        out["disconnect_edge_samples"] += int(disc.sum())
    return out


def status(res: RunResult) -> str:
    return "complete" if res.failure is None else f"stopped: {res.failure.describe()}"


def fmt(x: float, unit: str = "") -> str:
    return "–" if not np.isfinite(x) else f"{x:.4g}{unit}"


# ---------------------------------------------------------------------- studies


def _run_variant(scenario: str, base: dict[str, Any], label: str, extra: dict[str, Any],
                 tick: Tick = quiet) -> Variant:
    prob = build_problem(load_scenario(scenario, {**base, **extra}))
    res = simulate(prob, "taichi", keep_frames=True)
    tick(f"study: {label}")
    var = Variant(label, extra, res, violations(res))
    res.frames = None  # the counts are taken; drop the frames
    return var


def observer_study(scenario: str, base: dict[str, Any], tick: Tick = quiet) -> list[Variant]:
    """FTESO vs LESO (and the bandwidth form) × disturbance on/off × leader/broadcast."""
    sc = load_scenario(scenario, base)
    dist_on = sc.disturbance.model if sc.disturbance.model != "none" else "sine"
    out = []
    for mode in MODES:
        for dist in (dist_on, "none"):
            for label, ov in OBSERVERS.items():
                extra = {"generator.velocity_mode": mode, "disturbance.model": dist, **ov}
                out.append(_run_variant(scenario, base, f"{mode} / d={dist} / {label}", extra,
                                        tick))
    return out


def generator_study(scenario: str, base: dict[str, Any], tick: Tick = quiet
                    ) -> list[Variant]:
    """Prescribed performance vs the plain gradient law, leader and broadcast."""
    out = []
    for mode in MODES:
        for law in ("ppc", "gradient"):
            extra = {"generator.velocity_mode": mode, "generator.law": law}
            out.append(_run_variant(scenario, base, f"{mode} / {law}", extra, tick))
    return out


def observer_table(rows: list[Variant]) -> list[str]:
    q_unit, tau_unit = rows[0].result.problem.arms.plant.units  # the study's plants
    lines = ["| velocity mode / disturbance / observer | x̂_1 settles | x̂_2 settles | "
             f"x̂_3 settles | final max \\|x̂_3 − x_3\\| | final max \\|q − φ\\| ({q_unit}) | "
             f"min tracking margin | peak \\|τ\\| ({tau_unit}) | run |",
             "|---|---|---|---|---|---|---|---|---|"]
    for v in rows:
        m = v.result.metrics
        s = m.observer_settle
        lines.append(
            f"| {v.label} | {describe_settle(s[0])} | {describe_settle(s[1])} | "
            f"{describe_settle(s[2])} | "
            f"{m.observer_error_final[2]:.3g} | {fmt(m.tracking_error_final)} | "
            f"{fmt(m.tracking_margin)} | {fmt(m.tau_peak)} | {status(v.result)} |")
    return lines


def generator_table(rows: list[Variant]) -> list[str]:
    lines = ["| velocity mode / law | min edge distance (m) | min ‖φ_i−φ_j‖ − r_ij (m) | "
             "min R_ij − ‖φ_i−φ_j‖ (m) | min funnel margin | samples outside the funnel | "
             "edge-samples closer than r_ij | formation error settles (< tol) | "
             "final formation error (m) | peak ‖ς‖ (m/s) | run |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for v in rows:
        m, c = v.result.metrics, v.violations
        settle = (f"{m.formation_settle:.3g} s" if np.isfinite(m.formation_settle)
                  else "never")
        lines.append(
            f"| {v.label} | {fmt(m.distance_min)} | {fmt(m.collision_clearance)} | "
            f"{fmt(m.connectivity_clearance)} | {fmt(m.generator_margin)} | "
            f"{c['funnel_samples']} / {c['samples']} | {c['collision_edge_samples']} | "
            f"{settle} | {fmt(m.formation_error_final)} | {fmt(m.sigma_peak)} | "
            f"{status(v.result)} |")
    return lines
