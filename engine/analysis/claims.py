"""The paper's claims (docs/model.md §5) judged from a run's metrics: statement, metric, verdict.

Nothing here is typed in by hand: every number comes from `engine.metrics.Metrics` of the
run (or from its failure), so a perturbed run gives a different table. Verdicts are
``holds``, ``does not hold`` or ``not reached`` (the run stopped before the claim could
be judged).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import Failure
from ..metrics import Metrics
from ..problem import Problem

HOLDS, FAILS, NOT_REACHED = "holds", "does not hold", "not reached"
#: The claims a run's guards stand for: section → the stop (`Failure.kind`) of its guard. A
#: run that stops there fails that claim, at the stop, which falls between samples.
GUARDS = {"5.1": "generator funnel", "5.3": "tracking funnel"}


@dataclass(frozen=True)
class Claim:
    """One row of the claims table."""

    section: str  #: "5.1" …
    statement: str  #: the paper's claim, as docs/model.md §5 words it
    metric: str  #: how it is measured (the metric's definition)
    measured: str  #: the number(s)
    verdict: str  #: HOLDS, FAILS or NOT_REACHED
    margin: float = np.nan  #: the deciding number (> 0 holds), NaN where none
    #: for a claim on the tracking errors: PAPER (the paper's e_1 = x̂_1 − φ, built on the
    #: observer's estimate [D7]) or TRUE (the plant's own q − φ); "" for the other claims
    definition: str = ""
    #: a short name for a terminal table ("generator funnel", "tracking funnel, true (q)" …)
    label: str = ""


PAPER, TRUE = "paper's (x̂)", "true (q)"


def observer_units(q_unit: str) -> tuple[str, str, str]:
    """The units of x̂_1, x̂_2, x̂_3 from that of q ("rad": rad, rad/s, rad/s²; "(rad or
    m)/s" for a swarm of mixed units)."""
    per = f"({q_unit})" if " or " in q_unit else q_unit
    return q_unit, f"{per}/s", f"{per}/s²"


def _coordinate(prob: Problem, agent: float) -> str:
    """What an entry of ``agent``'s q is called (`ArmParams.coordinate`); the swarm's word
    (`Plant.coordinates`) where no sample named an agent (−1)."""
    return (prob.arms.coordinate(int(agent)) if 0 <= agent < prob.n
            else prob.arms.plant.coordinates)


def _never(row: np.ndarray) -> int:
    return int(np.isnan(row).sum())


def evaluate(prob: Problem, m: Metrics, failure: Failure | None = None) -> list[Claim]:
    """Every claim of docs/model.md §5 for one run (``failure``: how it stopped, if it did)."""
    mc = prob.metrics_config
    q_unit, tau_unit = prob.arms.plant.units
    stopped = failure is not None
    end = f"t = {m.t_last:.4g} s" + (f", stopped: {failure.describe()}" if stopped else "")
    out: list[Claim] = []

    def verdict(ok: bool, relevant_failure: str | None = None) -> str:
        if stopped and relevant_failure is not None and failure.kind == relevant_failure:
            return FAILS
        return HOLDS if ok else FAILS

    t_g, e_g = m.generator_margin_at
    out.append(Claim(
        "5.1", "generator edges stay inside their funnel −h̲ϱ < ϖ < h̄ϱ for all t (Fig. 3)",
        "min over samples and edges of min((Λ+h̲)/h̲, (h̄−Λ)/h̄), Λ = ϖ/ϱ_ij (1 = centre, "
        "0 = boundary)" + prob.generator.law.claim_note,
        f"{m.generator_margin:.4g} (edge {int(e_g)}, t = {t_g:.4g} s)",
        verdict(m.generator_margin > 0, GUARDS["5.1"]), m.generator_margin,
        label="generator funnel"))
    out.append(Claim(
        "5.2", "no collision on an edge: ‖φ_i − φ_j‖ > r_ij for all t (Fig. 2)",
        "min over samples and edges of ‖φ_i − φ_j‖ − r_ij (m)",
        f"{m.collision_clearance:.4g} m (edge lengths {m.distance_min:.4g} … "
        f"{m.distance_max:.4g} m)", verdict(m.collision_clearance > 0), m.collision_clearance,
        label="no collision on edges"))
    out.append(Claim(
        "5.2", "no disconnection: ‖φ_i − φ_j‖ < R_ij for all t (Fig. 2)",
        "min over samples and edges of R_ij − ‖φ_i − φ_j‖ (m)",
        f"{m.connectivity_clearance:.4g} m", verdict(m.connectivity_clearance > 0),
        m.connectivity_clearance, label="no disconnection"))
    if np.isfinite(m.pair_clearance):
        t_p, pi, pj = m.pair_clearance_at
        out.append(Claim(
            "5.2*", "collision avoidance between every pair (the paper's wording; its proof "
            "covers edges only)", "min over samples and all pairs of ‖φ_i − φ_j‖ − (r_i + r_j) (m)",
            f"{m.pair_clearance:.4g} m (agents {int(pi)}-{int(pj)}, t = {t_p:.4g} s)",
            verdict(m.pair_clearance > 0), m.pair_clearance, label="no collision, all pairs"))
    t_t, a_t, j_t = m.tracking_margin_at
    out.append(Claim(
        "5.3", "tracking surfaces stay inside |s_i| < ϱ_i for all t (Fig. 6): s of the paper's "
        "errors, s = (x̂_2 − ς) + λ (x̂_1 − φ), what the controller sees",
        "min over samples, agents and joints of 1 − |s|/ϱ",
        f"{m.tracking_margin:.4g} (agent {int(a_t)} {_coordinate(prob, a_t)} {int(j_t)}, "
        f"t = {t_t:.4g} s)",
        verdict(m.tracking_margin > 0, GUARDS["5.3"]), m.tracking_margin, PAPER,
        label=f"tracking funnel, {PAPER}"))
    t_t, a_t, j_t = m.true_tracking_margin_at
    out.append(Claim(
        "5.3", "tracking surfaces stay inside |s_i| < ϱ_i for all t: s of the true errors, "
        "(q̇ − ς) + λ (q − φ)", "min over samples, agents and joints of 1 − |s_true|/ϱ",
        f"{m.true_tracking_margin:.4g} (agent {int(a_t)} {_coordinate(prob, a_t)} {int(j_t)}, "
        f"t = {t_t:.4g} s)",
        NOT_REACHED if stopped and m.true_tracking_margin > 0 else
        verdict(m.true_tracking_margin > 0), m.true_tracking_margin, TRUE,
        label=f"tracking funnel, {TRUE}"))
    settle = m.observer_settle
    for k, unit in enumerate(observer_units(q_unit)):
        row = settle[k] if settle.size else np.zeros(0)
        never = _never(row)
        worst = float(np.nanmax(row)) if row.size and never < row.size else np.nan
        measured = (f"never settles for {never} of {row.size} agents; final max error "
                    f"{m.observer_error_final[k]:.3g} {unit}" if never else
                    f"all settle, worst agent at {worst:.4g} s")
        out.append(Claim(
            "5.4", f"observer error x̂_{k + 1} − x_{k + 1} shrinks quickly (Fig. 8)",
            f"time after which max over joints |x̂_{k + 1} − x_{k + 1}| stays below "
            f"{mc.observer_tol[k]:g} {unit} to {end}", measured,
            NOT_REACHED if stopped and never else (HOLDS if never == 0 else FAILS),
            -float(never) if never else m.t_last - worst, label=f"observer x̂_{k + 1} settles"))
    bounded = bool(np.isfinite(m.sigma_peak) and np.isfinite(m.tau_peak))
    out.append(Claim(
        "5.5", "bounded control signals ς_i, τ_i (Fig. 4, 9)",
        f"max ‖ς_i‖ (m/s) and max |τ_i| ({tau_unit}) over samples",
        f"{m.sigma_peak:.4g} m/s, {m.tau_peak:.4g} {tau_unit}", HOLDS if bounded else FAILS,
        label="bounded controls"))
    def converges(statement: str, metric: str, unit: str, final: float, settle: float,
                  tol: float, label: str, definition: str = "") -> Claim:
        settled = bool(np.isfinite(settle))
        return Claim(
            "5.6", statement, f"{metric} at {end}; time it stays below {tol:g} {unit}",
            f"{final:.4g} {unit}" + (f", settled at {settle:.4g} s" if settled
                                     else ", never settles"),
            NOT_REACHED if stopped and not settled else (HOLDS if settled else FAILS),
            tol - final, definition, label)

    out.append(converges("formation distance errors converge (Fig. 2–3)",
                         "max_e |‖φ_i − φ_j‖ − Δ_ij|", "m", m.formation_error_final,
                         m.formation_settle, mc.formation_tol, "formation converges"))
    out.append(converges("tracking errors converge (Fig. 6): the paper's e_1 = x̂_1 − φ_i",
                         "max |x̂_1 − φ_i|", q_unit, m.estimate_error_final, m.estimate_settle,
                         mc.tracking_tol, f"tracking converges, {PAPER}", PAPER))
    out.append(converges("tracking errors converge (Fig. 5, joints against references): the "
                         "true q_i − φ_i", "max |q_i − φ_i|", q_unit, m.tracking_error_final,
                         m.tracking_settle, mc.tracking_tol, f"tracking converges, {TRUE}", TRUE))
    return out


def definitions_differ(claims: list[Claim]) -> list[str]:
    """One line per claim whose verdict under the paper's error definition differs from the
    verdict under the true one (the estimate can converge where the arm does not)."""
    out = []
    for c in claims:
        if c.definition != PAPER:
            continue
        twin = next((t for t in claims if t.section == c.section and t.definition == TRUE), None)
        if twin is not None and twin.verdict != c.verdict:
            out.append(f"§{c.section}: {c.verdict} with the paper's x̂-based errors, "
                       f"{twin.verdict} with the true ones: the observer's estimate x̂_1 "
                       "follows φ, the plant's q " + ("does not" if twin.verdict == FAILS
                                                    else "does"))
    return out


def _mark(verdict: str) -> str:
    return {"holds": "**holds**", "does not hold": "**does not hold**"}.get(verdict, verdict)


def markdown_row(cells: tuple[str, ...]) -> str:
    """One Markdown table row, with any '|' in a cell escaped."""
    return "| " + " | ".join(x.replace("|", "\\|") for x in cells) + " |"


def markdown(claims: list[Claim]) -> str:
    """The claims as a Markdown table."""
    lines = ["| § | the paper's claim | metric | measured | verdict |",
             "|---|---|---|---|---|"]
    for c in claims:
        lines.append(markdown_row((c.section, c.statement, c.metric, c.measured, _mark(c.verdict))))
    return "\n".join(lines)


def markdown_side_by_side(tables: dict[str, list[Claim]]) -> str:
    """The claims of several runs (name → table, the same claims in the same order) as one
    Markdown table: the claim and its metric once, then measured and verdict per run."""
    names = list(tables)
    first = tables[names[0]]
    head = ["§", "the paper's claim", "metric"]
    for name in names:
        head += [f"`{name}`: measured", "verdict"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for k, c in enumerate(first):
        cells = [c.section, c.statement, c.metric]
        for name in names:
            other = tables[name][k]
            cells += [other.measured, _mark(other.verdict)]
        lines.append(markdown_row(tuple(cells)))
    return "\n".join(lines)
