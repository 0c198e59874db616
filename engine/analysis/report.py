"""``ppc-swarm report``: the paper's case reproduced, as a folder with a README.

`write_report` runs the scenario and its `COMPANIONS` on both executors (the reference
only up to `REFERENCE_MAX_N` agents), compares them, draws Figures 2–9 from the reference
run, and judges the claims of docs/model.md §5 from the metrics (`engine.analysis.claims`),
in one table for all of them. On the engine it then finds what each failing claim needs
(`engine.analysis.readings`), the longest control period (`engine.analysis.digital`),
runs the two studies of `engine.analysis.studies`, and the margins each claim keeps under
each imperfection alone (`engine.analysis.robustness`, engine only). Everything in the
folder is written by this module; nothing in the README is typed by hand except the prose
around the numbers; the decisions are cited from docs/model.md with the values the run
used.

Layout of ``out``::

    README.md        claims, validation, needs, control period, studies, margins, decisions
    figures/         fig2 … fig9 (.png, and .pdf on request)
    runs/            reference.h5, taichi.h5, <companion>-reference.h5, … (H5MD;
                     `ppc-swarm inspect` / `plot` / `animate` read them)
    studies.json     every number of the tables
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..config.loading import load_scenario
from ..io.paths import OwnedFolder
from ..io.provenance import machine, versions
from ..io.reader import open_run
from ..model.performance import performance
from ..problem import Problem, build_problem
from ..runner import RunResult, simulate
from . import claims, figures, readings, robustness, robustness_folder
from .compare import compare
from .digital import PeriodSearch, longest_period
from .studies import (
    Tick,
    Variant,
    generator_study,
    generator_table,
    observer_study,
    observer_table,
    quiet,
    status,
)

#: Above this many agents the reference executor (scipy, one process) is skipped.
REFERENCE_MAX_N = 64
#: Scenarios a report runs beside its own, in the same claims table: the paper's case and
#: its first reading of [D10], which folds the square (docs/model.md §4).
COMPANIONS: dict[str, tuple[str, ...]] = {"paper": ("paper_folded",)}
#: Seeds of the robustness study's items that draw random numbers (`robustness.study`).
ROBUSTNESS_SEEDS = 2
#: Grid (s) of the control-period search (docs/model.md §3.4), and its longest period.
PERIOD_RESOLUTION = 1e-5
PERIOD_MAX = 0.05


# ---------------------------------------------------------------------- decisions


def decisions(prob: Problem) -> list[str]:
    """The [D#] decisions of docs/model.md this run depends on, each with its section and the
    values the run used (the decision itself and its reason are in docs/model.md)."""
    g, c, a, o = prob.generator, prob.controller, prob.arms, prob.observer
    gp, tp, d = g.performance, c.performance, a.disturbance
    raised = np.argwhere(c.rho0_raised)
    raised_txt = ", ".join(f"agent {i} {a.coordinate(i)} {j}: ϱ_0 = {c.rho0[i, j]:.4g}"
                           for i, j in raised) or "none raised"
    same_inertia = bool(np.array_equal(a.theta, a.theta_hat))
    phi0 = ("; ".join(f"φ_{i}(0) = ({', '.join(f'{x:.4g}' for x in p)})" for i, p in
                      enumerate(prob.initial.phi)) if prob.n <= 8 else f"{prob.n} agents")
    return [
        f"**[D1]** (§2) generator funnel: {gp.form}, ϱ_∞ = {gp.rho_inf:g}, l_g = {gp.decay:g}",
        f"**[D2]** (§2) velocity mode `{g.velocity_mode}`"
        + (f", leader agent {g.leader}" if g.velocity_mode == "leader" else ""),
        f"**[D3]** (§3.1) G1 with a4, g = {a.g:g}" if "two_link" in a.plant.models else
        f"**[D3]** (§3.1) not used: no two-link arm (plants: {', '.join(a.plant.models)}; "
        f"g = {a.g:g})",
        "**[D4]** (§3.1) τ = M̂ u with " + ("θ̂ = θ" if same_inertia else "a nominal θ̂ ≠ θ"),
        f"**[D5]** (§3.1) disturbance `{d.model}`, A = {d.amplitude:g} {a.plant.units[1]}, "
        f"ω = {d.omega:g} "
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


@dataclass
class Case:
    """One scenario of the report on both executors (the reference up to `REFERENCE_MAX_N`)."""

    scenario: str
    prob: Problem
    eng: RunResult
    ref: RunResult | None
    table: list[claims.Claim]  #: claims of the reference run (the engine's above its limit)
    eng_table: list[claims.Claim]
    diffs: list  #: `compare` of the two runs' frames

    @property
    def primary(self) -> RunResult:
        return self.ref if self.ref is not None else self.eng


def run_case(scenario: str, overrides: dict[str, Any], runs: Path, prefix: str = "",
             tick: Tick = quiet) -> Case:
    """Run ``scenario`` on both executors into ``runs/<prefix>taichi.h5`` and
    ``…reference.h5``, compare them and judge the claims."""
    prob = build_problem(load_scenario(scenario, overrides))
    small = prob.n <= REFERENCE_MAX_N
    tick(f"{scenario}: engine")
    eng = _one(prob, "taichi", runs / f"{prefix}taichi.h5", keep=small)
    if small:
        tick(f"{scenario}: reference")
    ref = _one(prob, "reference", runs / f"{prefix}reference.h5", keep=True) if small else None
    primary = ref if ref is not None else eng
    table = claims.evaluate(prob, primary.metrics, primary.failure)
    eng_table = claims.evaluate(prob, eng.metrics, eng.failure)
    diffs = compare(ref.frames, eng.frames) if ref is not None else []
    for res in (eng, ref):
        if res is not None:
            res.frames = None  # compared; the figures read the files
    return Case(scenario, prob, eng, ref, table, eng_table, diffs)


def _engine(scenario: str, base: dict[str, Any], tick: Tick = quiet):
    """``run(extra)`` → (problem, metrics, failure) of an engine run of ``scenario``."""
    def run(extra: dict[str, Any]):
        prob = build_problem(load_scenario(scenario, {**base, **extra}))
        res = simulate(prob, "taichi")
        tick(f"needs: {' '.join(f'{k}={v}' for k, v in extra.items())}")
        return prob, res.metrics, res.failure
    return run


def claim_needs(case: Case, overrides: dict[str, Any], tick: Tick = quiet
                ) -> tuple[list[readings.Need], int]:
    """`readings.search` on the engine for the claims that fail on ``case``, each found
    reading confirmed on the reference (when the scenario is small enough for it)."""
    needs, runs = readings.search(case.prob, _engine(case.scenario, overrides, tick),
                                  case.table)
    confirmed: dict[str, list[claims.Claim]] = {}
    for need in needs:
        if need.found is None or case.ref is None:
            continue
        label = need.found.reading.label
        if label not in confirmed:
            prob = build_problem(load_scenario(case.scenario, {
                **overrides, **need.found.reading.overrides}))
            res = simulate(prob, "reference")
            tick(f"needs, on the reference: {label}")
            confirmed[label] = claims.evaluate(prob, res.metrics, res.failure)
        need.confirmed = confirmed[label][need.index]
    return needs, runs


@dataclass
class DigitalFinding:
    """The longest control period of a scenario (docs/model.md §3.4), engine and reference."""

    search: PeriodSearch
    bound: float  #: the linearised hold's bound 2 ϱ_∞²/k (s)
    reference: dict[float, str]  #: period (s) → how the reference run at it ended


def digital_finding(case: Case, overrides: dict[str, Any], tick: Tick = quiet
                    ) -> DigitalFinding:
    """Search the longest period on the engine; run both ends of the bracket on the
    reference."""
    base = {**overrides, "run.dt": PERIOD_RESOLUTION}

    def prob_at(period: float) -> Problem:
        return build_problem(load_scenario(case.scenario, {
            **base, "controller.sample_period": period}))

    def engine(period: float):
        tick(f"control period {period * 1e3:.4g} ms")
        return simulate(prob_at(period), "taichi").failure

    found = longest_period(engine, PERIOD_RESOLUTION, PERIOD_MAX)
    ref: dict[float, str] = {}
    if case.ref is not None:
        for period in (found.holds, found.fails):
            if 0 < period < np.inf:
                tick(f"control period {period * 1e3:.4g} ms, on the reference")
                res = simulate(prob_at(period), "reference")
                ref[period] = status(res)
    ctl = case.prob.controller
    return DigitalFinding(found, 2.0 * ctl.performance.rho_inf**2 / ctl.k, ref)


def write_report(scenario: str, out: Path, overrides: dict[str, Any] | None = None,
                 pdf: bool = False, studies: bool = True, progress: Tick | None = None
                 ) -> dict[str, Any]:
    """Run the whole reproduction of a scenario and write it into a folder.

    Both executors on the scenario (and, for ``paper``, on ``paper_folded``), the figures, the
    claims table for both, and (with ``studies``) what each failing claim needs, the longest
    digital control period, FTESO against LESO, PPC against the gradient law, and the margins
    each claim keeps under each imperfection of docs/model.md §9 alone.

    Parameters
    ----------
    scenario : str
        A built-in name or a TOML path.
    out : Path
        The folder; only files its manifest says it wrote are ever replaced.
    overrides : dict, optional
        ``"section.key"`` → value for every run.
    pdf : bool
        Figures as PDF too.
    studies : bool
        Run the studies after the claims.
    progress : callable, optional
        ``progress(note)`` as each run starts or ends.

    Returns
    -------
    dict
        The numbers the report states (also in its ``report.json``).
    """
    tick = progress or quiet
    overrides = dict(overrides or {})
    folder = OwnedFolder(out, "report")
    for name in ("README.md", "studies.json", *(f"figures/{fig}.{fmt}" for fig in figures.DRAW
                                                for fmt in ("png", "pdf"))):
        folder.claim(name)  # a user's own file there is refused before any compute
    t0 = time.perf_counter()
    main = run_case(scenario, overrides, out / "runs", tick=tick)
    others = [run_case(name, overrides, out / "runs", f"{name}-", tick)
              for name in COMPANIONS.get(scenario, ())]
    with open_run(main.primary.out) as run:
        figs = figures.draw(run)
        fig_paths = figures.save(figs, folder, ("png", "pdf") if pdf else ("png",),
                                 under="figures")
    needs, reading_runs = claim_needs(main, overrides, tick) if studies else ([], 0)
    digital = digital_finding(main, overrides, tick) if studies else None
    obs_rows = observer_study(scenario, overrides, tick) if studies else []
    gen_rows = generator_study(scenario, overrides, tick) if studies else []
    margins = robustness.study(scenario, overrides, seeds=ROBUSTNESS_SEEDS, reference=False,
                               progress=tick) if studies else []
    wall = time.perf_counter() - t0
    numbers = {
        "claims": [c.__dict__ for c in main.table],
        "engine_claims": [c.__dict__ for c in main.eng_table],
        "validation": [d.__dict__ for d in main.diffs],
        "companions": {c.scenario: {"claims": [r.__dict__ for r in c.table],
                                    "validation": [d.__dict__ for d in c.diffs]}
                       for c in others},
        "needs": [{"claim": n.claim.__dict__, "reading": n.found.reading.label if n.found
                   else None, "overrides": n.found.reading.overrides if n.found else None,
                   "engine": n.found.table[n.index].__dict__ if n.found else None,
                   "reference": n.confirmed.__dict__ if n.confirmed else None,
                   "best": n.best.__dict__ if n.best and not n.found else None}
                  for n in needs],
        "reading_runs": reading_runs,
        "digital": None if digital is None else {
            "holds_s": digital.search.holds, "fails_s": digital.search.fails,
            "resolution_s": digital.search.resolution, "bound_s": digital.bound,
            "failure": digital.search.failure.describe() if digital.search.failure else None,
            "runs": digital.search.runs,
            "reference": {f"{k:g}": v for k, v in digital.reference.items()}},
        "observer_study": [{"label": v.label, "overrides": v.overrides, "status":
                            status(v.result), "metrics": v.result.metrics.as_dict()}
                           for v in obs_rows],
        "generator_study": [{"label": v.label, "overrides": v.overrides, "status":
                             status(v.result), "violations": v.violations,
                             "metrics": v.result.metrics.as_dict()} for v in gen_rows],
        "robustness": [asdict(r) for r in margins],
    }
    folder.write_text("studies.json", json.dumps(numbers, indent=1, default=_jsonable) + "\n")
    text = _readme(scenario, overrides, main, others, needs, reading_runs, digital, obs_rows,
                   gen_rows, margins, fig_paths, out, wall)
    folder.write_text("README.md", text)
    return numbers


def _jsonable(x: object) -> object:
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return str(x)


def _run_line(scenario: str, res: RunResult) -> str:
    rel = res.out.relative_to(res.out.parent.parent).as_posix()
    return (f"| `{scenario}` | {res.backend} | {status(res)} | {res.stats.describe()} | "
            f"{res.wall_s:.1f} s | `{rel}` |")


def _validation(case: Case) -> list[str]:
    """The engine-against-reference table of one case, and what a row above 1 means."""
    prob, diffs = case.prob, case.diffs
    L = ["| quantity | max \\|Δ\\| | scaled RMS |", "|---|---|---|"]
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
    return L


def _same_verdicts(case: Case) -> str:
    pairs = list(zip(case.table, case.eng_table, strict=True))
    if all(a.verdict == b.verdict for a, b in pairs):
        return f"`{case.scenario}`: the engine's run gives the same verdict on every row."
    return f"`{case.scenario}`: the engine's run gives different verdicts: " + "; ".join(
        f"{a.section} {a.verdict} vs {b.verdict}" for a, b in pairs if a.verdict != b.verdict)


def _needs_table(needs: list[readings.Need], confirmed_on: str) -> list[str]:
    L = ["| § | claim | smallest reading under which it holds | measured (engine) | verdict "
         f"(engine) | {confirmed_on} |", "|---|---|---|---|---|---|"]
    for n in needs:
        c = n.claim
        name = c.statement + (f" [{c.definition}]" if c.definition else "")
        if n.found is None:
            best = n.best.measured if n.best is not None else "–"
            L.append(claims.markdown_row((c.section, name, "none of the readings", f"best: {best}",
                                  "does not hold", "–")))
            continue
        row = n.found.table[n.index]
        conf = (f"{n.confirmed.verdict}: {n.confirmed.measured}" if n.confirmed is not None
                else "–")
        L.append(claims.markdown_row((c.section, name, n.found.reading.label, row.measured,
                              f"**{row.verdict}**", conf)))
    return L


def _digital(d: DigitalFinding, prob: Problem) -> list[str]:
    s = d.search
    ctl = prob.controller
    gain = ctl.k / ctl.performance.rho_inf**2
    L = [f"Longest `controller.sample_period` that keeps every funnel over {prob.time.t_end:g} "
         f"s with the scenario's gains (engine, {s.resolution * 1e3:g} ms grid, doubling then "
         f"bisection, {s.runs} runs): {s.describe()}."]
    if 0 < s.holds < np.inf:
        L[0] += f" That is a control rate of at least {1.0 / s.holds / 1e3:.3g} kHz."
    rho_end = float(np.min(performance(prob.time.t_end, ctl.performance, ctl.rho0)))
    L += ["", "The linearised hold bounds it. Near Λ = 0 the tracking law is u ≈ −(k/ϱ²) s, and "
          "holding u for T maps s to (1 − kT/ϱ²) s per period, which shrinks only for "
          f"T < 2ϱ²/k. Once ϱ = ϱ_∞, k/ϱ_∞² = {gain:.4g} s⁻¹ and the bound is 2ϱ_∞²/k = "
          f"{d.bound * 1e3:.4g} ms: the funnel's floor, not the plant, sets the rate a digital "
          f"controller needs. At this run's horizon the narrowest funnel is ϱ = {rho_end:.4g}, "
          f"where the bound is {2 * rho_end**2 / ctl.k * 1e3:.4g} ms."]
    if d.reference:
        L += ["", "Both ends on the reference executor: " + "; ".join(
            f"{T * 1e3:.4g} ms: {how}" for T, how in d.reference.items()) + "."]
    return L


def _readme(scenario: str, overrides: dict, main: Case, others: list[Case],
            needs: list[readings.Need], reading_runs: int, digital: DigitalFinding | None,
            obs_rows: list[Variant], gen_rows: list[Variant],
            margins: list[robustness.ItemResult], fig_paths: list[Path], out: Path,
            wall: float) -> str:
    prob, ref = main.prob, main.ref
    sets = " ".join(f"--set {k}={json.dumps(v)}" for k, v in overrides.items())
    cmd = f"ppc-swarm report {scenario} --out {out.as_posix()}" + (f" {sets}" if sets else "")
    cases = [main, *others]
    L = [f"# {prob.name}: the paper's case reproduced" if scenario == "paper"
         else f"# {prob.name}: report", "",
         f"Made by `{cmd}` (every number below is computed by that command; {wall:.0f} s "
         f"in all). Machine: {machine()}; scipy {versions()['scipy']}, ppc-swarm "
         f"{__version__}.", "",
         f"Scenario `{prob.name}`: n = {prob.n} agents, l = {prob.l} edges, t ∈ [0, "
         f"{prob.time.t_end:g}] s, samples every {prob.run.sample_dt:g} s. Ids are 0-based "
         "(agent 0 is the paper's agent 1)."]
    if others:
        L += ["", "Beside it, with the same overrides: " + ", ".join(
            f"`{c.scenario}` ({c.prob.scenario.description})" for c in others) + "."]
    L += ["", "## Runs", "", "| scenario | executor | status | how | wall | file |",
          "|---|---|---|---|---|---|"]
    for c in cases:
        L.append(_run_line(c.scenario, c.eng))
        if c.ref is not None:
            L.append(_run_line(c.scenario, c.ref))
    if ref is None:
        L += ["", f"The reference executor was skipped: n = {prob.n} > {REFERENCE_MAX_N}."]
    for c in cases:
        if c.diffs:
            L += ["", f"## Engine against reference: `{c.scenario}`", "",
                  "Max |engine − reference| over every common sample, agent and component, and "
                  "the scaled RMS error with rtol = atol = 1e-6 (< 1: agreement).", ""]
            L += _validation(c)
    src = "reference" if ref is not None else "engine"
    tables = {c.scenario: c.table for c in cases}
    L += ["", f"## Claims of docs/model.md §5 ({src} runs)", "",
          "; ".join(f"`{c.scenario}`: {sum(r.verdict == claims.HOLDS for r in c.table)} of "
                    f"{len(c.table)} rows hold" for c in cases) + ". Each verdict is computed "
          "from the run's metrics (`engine/analysis/claims.py`); the margin of a claim that "
          "holds is its measured number.", "",
          "The tracking claims appear twice. *paper's (x̂)* is the paper's own definition, "
          "e_1 = x̂_1 − φ (§3.2.2, [D7]), built on the observer's estimate. It is what the "
          "controller sees and what the paper's Fig. 6 shows. *true (q)* is the plant's own error "
          "q − φ, what the paper's Fig. 5 (joints against references) shows.", "",
          claims.markdown_side_by_side(tables)]
    differ = [f"`{c.scenario}` {line}" for c in cases for line in claims.definitions_differ(
        c.table)]
    if differ:
        L += ["", "Where the two definitions disagree:", "", *[f"- {d}" for d in differ]]
    if ref is not None:
        L += ["", *[f"- {_same_verdicts(c)}" for c in cases if c.ref is not None]]
    if needs:
        L += ["", "## What each claim needs", "",
              f"For each claim that does not hold on `{scenario}`, the smallest change under "
              "which it does, among the readings `engine/analysis/readings.py` lists. These are "
              "the velocity injection [D2], the disturbance [D5], the feedforward [D4], the "
              "observer gains (α scaled by c as (α1 c, α2 c², α3 c³), or the bandwidth form "
              "ω_o; FTESO and LESO) and the tracking funnel's floor ϱ_∞ and decay [D8]. "
              "\"Smallest\" means that one-group changes come before two-group ones; within "
              "each, the listed order runs nearest the paper first. "
              f"The search ran {reading_runs} engine runs. Each reading it found was rerun on "
              "the reference executor (last column).", ""]
        L += _needs_table(needs, "reference: verdict, measured")
    if digital is not None:
        L += ["", "## A digital controller", "", *_digital(digital, prob)]
    L += ["", "## Figures", "", f"Drawn by `ppc-swarm plot runs/{main.primary.out.name} "
          "--out figures` (the paper's figure numbers):", ""]
    for path in fig_paths:
        if path.suffix == ".png":
            num, title = figures.FIGURES[path.stem]
            what = f"Fig. {num}" if num else "Summary"
            L.append(f"- {what}, {title}: ![{path.stem}](figures/{path.name})")
    if obs_rows:
        L += ["", "## Observer: FTESO against LESO", "",
              "Engine runs, the scenario's gains unless the row says otherwise. Settling: "
              "time after which max over joints |x̂_k − x_k| stays below "
              + ", ".join(f"{tol:g} {unit}" for tol, unit in zip(
                  prob.metrics_config.observer_tol,
                  claims.observer_units(prob.arms.plant.units[0]), strict=True))
              + " (k = 1, 2, 3) to the end, worst agent; "
              "`never (m of n agents)`: m of n agents never settle. ω_o = 20 replaces α by "
              "(3ω_o, 3ω_o², ω_o³).", ""]
        L += observer_table(obs_rows)
    if gen_rows:
        L += ["", "## Generator: prescribed performance against the plain gradient law", "",
              "`gradient` drops the log transform: ς_i = v_i − Σ_j k ϖ_ij (φ_i − φ_j), same "
              "k. The funnel is then not enforced (no guard); its margin is still measured. "
              f"Formation tolerance {prob.metrics_config.formation_tol:g} m.", ""]
        L += generator_table(gen_rows)
    if margins:
        L += ["", "## The margins each claim keeps in an imperfect world", "",
              "Each imperfection of docs/model.md §9 alone, on its stated grid "
              "(`engine/analysis/robustness.py`): the most severe level under which each "
              "claim holds over the whole horizon, found by bisection on the engine over "
              f"seeds 0–{ROBUSTNESS_SEEDS - 1} for the items that draw random numbers, at "
              f"the run's own steps (run.dt_max = {prob.run.dt_max:g} s). Where a run stops "
              "in an explicit step, the margin is partly that step's: a smaller "
              "run.dt_max (or run.arm_scheme = \"ars443\") can move it. "
              f"`ppc-swarm robustness {scenario} --out DIR{f' {sets}' if sets else ''}` adds "
              "a plot per item and "
              "confirms each binding bracket on the reference.", ""]
        L += robustness_folder.table(margins)
    L += ["", "## Decisions these results depend on", "",
          "Each [D#] is stated with its reason in docs/model.md (section in brackets); here "
          "with the values this run used.", ""]
    L += [f"- {line}" for line in decisions(prob)]
    L.append("")
    return "\n".join(L)
