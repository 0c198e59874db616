"""``ppc-swarm report``: the paper's case reproduced, as a folder with a README.

`write_report` runs the scenario on both executors (the reference only up to
`REFERENCE_MAX_N` agents), compares them, draws Figures 2–9 from the reference run, judges
the claims of docs/model.md §5 from the metrics (`engine.analysis.claims`), and runs two
studies on the
engine: the observer (FTESO β = 0.5 against LESO β = 1, and both in the bandwidth form,
with and without the disturbance, leader and broadcast modes) and the generator
(prescribed performance against the plain gradient law). Everything in the folder is
written by this module; nothing in the README is typed by hand except the prose around
the numbers; the decisions are cited from docs/model.md with the values the run used.

Layout of ``out``::

    README.md        claims, validation, studies, decisions
    figures/         fig2 … fig9 (.png, and .pdf on request)
    runs/            reference.h5, taichi.h5 (H5MD; `ppc-swarm inspect` / `plot` read them)
    studies.json     every number of the studies tables
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..config.loading import load_scenario
from ..io.paths import output_folder
from ..io.provenance import machine, versions
from ..io.reader import open_run
from ..model.generator import generator_margin
from ..problem import Problem, build_problem
from ..runner import RunResult, simulate
from . import claims, figures
from .compare import compare
from .metrics import describe_settle

#: Above this many agents the reference executor (scipy, one process) is skipped.
REFERENCE_MAX_N = 64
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


def _violations(res: RunResult) -> dict[str, int]:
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


def _status(res: RunResult) -> str:
    return "complete" if res.failure is None else f"stopped: {res.failure.describe()}"


def _fmt(x: float, unit: str = "") -> str:
    return "–" if not np.isfinite(x) else f"{x:.4g}{unit}"


# ---------------------------------------------------------------------- studies


def _run_variant(scenario: str, base: dict[str, Any], label: str, extra: dict[str, Any]
                 ) -> Variant:
    prob = build_problem(load_scenario(scenario, {**base, **extra}))
    res = simulate(prob, "taichi", keep_frames=True)
    var = Variant(label, extra, res, _violations(res))
    res.frames = None  # the counts are taken; drop the frames
    return var


def observer_study(scenario: str, base: dict[str, Any]) -> list[Variant]:
    """FTESO vs LESO (and the bandwidth form) × disturbance on/off × leader/broadcast."""
    sc = load_scenario(scenario, base)
    dist_on = sc.disturbance.model if sc.disturbance.model != "none" else "sine"
    out = []
    for mode in MODES:
        for dist in (dist_on, "none"):
            for label, ov in OBSERVERS.items():
                extra = {"generator.velocity_mode": mode, "disturbance.model": dist, **ov}
                out.append(_run_variant(scenario, base, f"{mode} / d={dist} / {label}", extra))
    return out


def generator_study(scenario: str, base: dict[str, Any]) -> list[Variant]:
    """Prescribed performance vs the plain gradient law, leader and broadcast."""
    out = []
    for mode in MODES:
        for law in ("ppc", "gradient"):
            extra = {"generator.velocity_mode": mode, "generator.law": law}
            out.append(_run_variant(scenario, base, f"{mode} / {law}", extra))
    return out


def _observer_table(rows: list[Variant]) -> list[str]:
    lines = ["| velocity mode / disturbance / observer | x̂_1 settles | x̂_2 settles | "
             "x̂_3 settles | final max \\|x̂_3 − x_3\\| | final max \\|q − φ\\| (rad) | "
             "min tracking margin | peak \\|τ\\| (N·m) | run |",
             "|---|---|---|---|---|---|---|---|---|"]
    for v in rows:
        m = v.result.metrics
        s = m.observer_settle
        lines.append(
            f"| {v.label} | {describe_settle(s[0])} | {describe_settle(s[1])} | "
            f"{describe_settle(s[2])} | "
            f"{m.observer_error_final[2]:.3g} | {_fmt(m.tracking_error_final)} | "
            f"{_fmt(m.tracking_margin)} | {_fmt(m.tau_peak)} | {_status(v.result)} |")
    return lines


def _generator_table(rows: list[Variant]) -> list[str]:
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
            f"| {v.label} | {_fmt(m.distance_min)} | {_fmt(m.collision_clearance)} | "
            f"{_fmt(m.connectivity_clearance)} | {_fmt(m.generator_margin)} | "
            f"{c['funnel_samples']} / {c['samples']} | {c['collision_edge_samples']} | "
            f"{settle} | {_fmt(m.formation_error_final)} | {_fmt(m.sigma_peak)} | "
            f"{_status(v.result)} |")
    return lines


# ---------------------------------------------------------------------- decisions


def decisions(prob: Problem) -> list[str]:
    """The [D#] decisions of docs/model.md this run depends on, each with its section and the
    values the run used (the decision itself and its reason are in docs/model.md)."""
    g, c, a, o = prob.generator, prob.controller, prob.arms, prob.observer
    gp, tp, d = g.performance, c.performance, a.disturbance
    raised = np.argwhere(c.rho0_raised)
    raised_txt = ", ".join(f"agent {i} joint {j}: ϱ_0 = {c.rho0[i, j]:.4g}"
                           for i, j in raised) or "none raised"
    same_inertia = bool(np.array_equal(a.theta, a.theta_hat))
    phi0 = ("; ".join(f"φ_{i}(0) = ({x:.4g}, {y:.4g})" for i, (x, y) in
                      enumerate(prob.initial.phi)) if prob.n <= 8 else f"{prob.n} agents")
    return [
        f"**[D1]** (§2) generator funnel: {gp.form}, ϱ_∞ = {gp.rho_inf:g}, l_g = {gp.decay:g}",
        f"**[D2]** (§2) velocity mode `{g.velocity_mode}`"
        + (f", leader agent {g.leader}" if g.velocity_mode == "leader" else ""),
        f"**[D3]** (§3.1) G1 with a4, g = {a.g:g}",
        "**[D4]** (§3.1) τ = M̂ u with " + ("θ̂ = θ" if same_inertia else "a nominal θ̂ ≠ θ"),
        f"**[D5]** (§3.1) disturbance `{d.model}`, A = {d.amplitude:g} N·m, ω = {d.omega:g} "
        "rad/s" + (f", step at {d.step_time:g} s" if d.model == "step" else ""),
        f"**[D6]** (§3.2) α = ({', '.join(f'{x:g}' for x in o.alpha)}), β = {o.beta:g}",
        "**[D7]** (§3.3) e1 = x̂_1 − φ, e2 = x̂_2 − ς",
        f"**[D8]** (§3.3) tracking funnel: {tp.form}, l_t = {tp.decay:g}, ϱ_∞ = {tp.rho_inf:g}",
        f"**[D9]** (§3.3) ϱ_i0 raised: {raised_txt}",
        f"**[D10]** (§4) initial positions: {phi0}",
    ]


# ---------------------------------------------------------------------- the report


def _one(prob: Problem, backend: str, path: Path, keep: bool) -> RunResult:
    # the report owns its --out folder: a rerun replaces the run files it wrote before
    return simulate(prob, backend, out=path, keep_frames=keep, overwrite=True)


def write_report(scenario: str, out: Path, overrides: dict[str, Any] | None = None,
                 pdf: bool = False, studies: bool = True) -> dict[str, Any]:
    """Run everything and write ``out`` (see the module docstring); returns the numbers."""
    overrides = dict(overrides or {})
    prob = build_problem(load_scenario(scenario, overrides))
    output_folder(out)
    small = prob.n <= REFERENCE_MAX_N
    t0 = time.perf_counter()
    eng = _one(prob, "taichi", out / "runs" / "taichi.h5", keep=small)
    ref = _one(prob, "reference", out / "runs" / "reference.h5", keep=True) if small else None
    primary = ref if ref is not None else eng
    with open_run(primary.out) as run:
        figs = figures.draw(run)
        fig_paths = figures.save(figs, out / "figures", ("png", "pdf") if pdf else ("png",))
    table = claims.evaluate(prob, primary.metrics, primary.failure)
    eng_claims = claims.evaluate(prob, eng.metrics, eng.failure)
    diffs = compare(ref.frames, eng.frames) if ref is not None else []
    obs_rows = observer_study(scenario, overrides) if studies else []
    gen_rows = generator_study(scenario, overrides) if studies else []
    wall = time.perf_counter() - t0
    numbers = {
        "claims": [c.__dict__ for c in table],
        "engine_claims": [c.__dict__ for c in eng_claims],
        "validation": [d.__dict__ for d in diffs],
        "observer_study": [{"label": v.label, "overrides": v.overrides, "status":
                            _status(v.result), "metrics": v.result.metrics.as_dict()}
                           for v in obs_rows],
        "generator_study": [{"label": v.label, "overrides": v.overrides, "status":
                             _status(v.result), "violations": v.violations,
                             "metrics": v.result.metrics.as_dict()} for v in gen_rows],
    }
    (out / "studies.json").write_text(json.dumps(numbers, indent=1, default=_jsonable) + "\n")
    text = _readme(scenario, overrides, prob, eng, ref, table, eng_claims, diffs, obs_rows,
                   gen_rows, fig_paths, out, wall)
    (out / "README.md").write_text(text)
    return numbers


def _jsonable(x: object) -> object:
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return str(x)


def _run_line(res: RunResult) -> str:
    return (f"| {res.backend} | {_status(res)} | {res.stats.describe()} | {res.wall_s:.1f} s | "
            f"`runs/{res.out.name}` |")


def _readme(scenario: str, overrides: dict, prob: Problem, eng: RunResult,
            ref: RunResult | None, table: list[claims.Claim], eng_claims: list[claims.Claim],
            diffs: list, obs_rows: list[Variant], gen_rows: list[Variant],
            fig_paths: list[Path], out: Path, wall: float) -> str:
    sets = " ".join(f"--set {k}={json.dumps(v)}" for k, v in overrides.items())
    cmd = f"ppc-swarm report {scenario} --out {out.as_posix()}" + (f" {sets}" if sets else "")
    held = sum(c.verdict == claims.HOLDS for c in table)
    L = [f"# {prob.name}: the paper's case reproduced" if scenario == "paper"
         else f"# {prob.name}: report", "",
         f"Made by `{cmd}` (every number below is computed by that command; {wall:.0f} s "
         f"in all). Machine: {machine()}; scipy {versions()['scipy']}, ppc-swarm "
         f"{__version__}.", "",
         f"Scenario `{prob.name}`: n = {prob.n} agents, l = {prob.l} edges, t ∈ [0, "
         f"{prob.time.t_end:g}] s, samples every {prob.run.sample_dt:g} s. Ids are 0-based "
         "(agent 0 is the paper's agent 1).", "",
         "## Runs", "", "| executor | status | how | wall | file |", "|---|---|---|---|---|",
         _run_line(eng)]
    if ref is not None:
        L.append(_run_line(ref))
    else:
        L += ["", f"The reference executor was skipped: n = {prob.n} > {REFERENCE_MAX_N}."]
    if diffs:
        L += ["", "## Engine against reference", "",
              "Max |engine − reference| over every common sample, agent and component, and "
              "the scaled RMS error with rtol = atol = 1e-6 (< 1: agreement).", "",
              "| quantity | max \\|Δ\\| | scaled RMS |", "|---|---|---|"]
        L += [f"| {d.name} | {d.max_abs:.3e} | {d.scaled:.3e} |" for d in diffs]
        loose = [d.name for d in diffs if not d.scaled <= 1.0]
        state = [d.name for d in diffs if d.held and not d.scaled <= 1.0]
        if loose:
            ctl = prob.controller
            gain = ctl.k / ctl.performance.rho_inf**2
            L += ["", f"Above 1: {', '.join(loose)}. " + (
                "These are derived signals, not state: u = −(k/ϱ) r ξ(s/ϱ) multiplies a "
                f"difference in s by about k/ϱ_∞² = {gain:.3g} once ϱ has decayed (and τ = "
                "M̂ u inherits it), so the state's ~1e-7 agreement shows up as the max |Δ| "
                "above." if not state else
                f"State quantities ({', '.join(state)}) disagree beyond the tolerance: the "
                "engine and the reference do not agree on this run.")]
    src = "reference" if ref is not None else "engine"
    L += ["", f"## Claims of docs/model.md §5 ({src} run)", "",
          f"{held} of {len(table)} rows hold. Each verdict is computed from the run's metrics "
          "(`engine/analysis/claims.py`); the margin of a claim that holds is its measured "
          "number.", "",
          claims.markdown(table)]
    if ref is not None:
        same = all(a.verdict == b.verdict for a, b in zip(table, eng_claims, strict=True))
        L += ["", "The engine's run gives " + ("the same verdict on every row." if same else
              "different verdicts: " + "; ".join(
                  f"{a.section} {a.verdict} vs {b.verdict}"
                  for a, b in zip(table, eng_claims, strict=True) if a.verdict != b.verdict))]
    L += ["", "## Figures", "", f"Drawn by `ppc-swarm plot runs/{(ref or eng).out.name} "
          "--out figures` (the paper's figure numbers):", ""]
    for path in fig_paths:
        if path.suffix == ".png":
            num, title = figures.FIGURES[path.stem]
            what = f"Fig. {num}" if num else "Summary"
            L.append(f"- {what}, {title}: ![{path.stem}](figures/{path.name})")
    if obs_rows:
        L += ["", "## Observer: FTESO against LESO", "",
              "Engine runs, the scenario's gains unless the row says otherwise. Settling: "
              f"time after which max over joints |x̂_k − x_k| stays below "
              f"{tuple(prob.metrics_config.observer_tol)} (k = 1, 2, 3) to the end, worst agent; "
              "`never (m of n agents)`: m of n agents never settle. ω_o = 20 replaces α by "
              "(3ω_o, 3ω_o², ω_o³).", ""]
        L += _observer_table(obs_rows)
    if gen_rows:
        L += ["", "## Generator: prescribed performance against the plain gradient law", "",
              "`gradient` drops the log transform: ς_i = v_i − Σ_j k ϖ_ij (φ_i − φ_j), same "
              "k. The funnel is then not enforced (no guard); its margin is still measured. "
              f"Formation tolerance {prob.metrics_config.formation_tol:g} m.", ""]
        L += _generator_table(gen_rows)
    L += ["", "## Decisions these results depend on", "",
          "Each [D#] is stated with its reason in docs/model.md (section in brackets); here "
          "with the values this run used.", ""]
    L += [f"- {line}" for line in decisions(prob)]
    L.append("")
    return "\n".join(L)
