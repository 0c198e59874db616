"""What each claim needs: the readings of the paper a reader would consider, searched on the
engine for the smallest one under which a claim that fails on the paper's numbers holds.

A *reading* is a set of scenario overrides, each one of the choices the paper leaves open
or a gain it prints (docs/model.md [D#] and §3.2–3.4): how the reference velocity is
injected, the disturbance, what the torque compensates, the observer's gains (scaled,
or in the bandwidth form; FTESO and LESO), and the tracking funnel's floor and decay.

"Smallest" is an order, stated so a reader can check it: readings that change one group
come before readings that change two, and within that, `single_readings` lists each group
nearest the paper's value first, groups in the order above. A claim's row is the first
reading in that order under which it holds; confirmed on the reference executor.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

from ..config.schema import Scenario
from ..errors import Failure
from ..metrics import Metrics
from ..problem import Problem
from . import claims

#: Observer scalings c of (α1 c, α2 c², α3 c³) and bandwidths ω_o (rad/s), nearest first.
SCALES = (2.0, 5.0, 10.0, 20.0, 50.0)
BANDWIDTHS = (5.0, 10.0, 20.0, 50.0, 100.0)
#: Tracking funnel floors ϱ_∞, as multiples of the scenario's, and decays l_t (1/s).
RHO_INF_FACTORS = (2.0, 10.0 / 3.0, 20.0 / 3.0)
DECAYS = (2.0, 0.5, 5.0)


@dataclass(frozen=True)
class Reading:
    """One reading: a label, the groups it changes and its overrides."""

    label: str
    groups: tuple[str, ...]
    overrides: dict[str, Any]

    def __add__(self, other: Reading) -> Reading:
        return Reading(f"{self.label} + {other.label}", self.groups + other.groups,
                       {**self.overrides, **other.overrides})


def single_readings(sc: Scenario) -> list[Reading]:
    """Every one-group reading of ``sc``, in the search order (module docstring)."""
    out: list[Reading] = []
    mode = sc.generator.velocity_mode
    other = "broadcast" if mode == "leader" else "leader"
    out.append(Reading(f"velocity injection `{other}` (not `{mode}`) [D2]", ("velocity",),
                       {"generator.velocity_mode": other}))
    for model in ("none", "step", "sine"):
        if model != sc.disturbance.model:
            out.append(Reading(f"disturbance `{model}` [D5]", ("disturbance",),
                               {"disturbance.model": model}))
    for ff in ("gravity", "model"):
        if ff != sc.controller.feedforward:
            out.append(Reading(f"feedforward `{ff}` [D4]", ("feedforward",),
                               {"controller.feedforward": ff}))
    beta = sc.observer.beta
    observers = [("FTESO" if beta < 1 else "LESO", beta)]
    if beta < 1:
        observers.append(("LESO", 1.0))
        out.append(Reading("LESO β = 1 (the paper's α)", ("observer",), {"observer.beta": 1.0}))
    for name, b in observers:
        for c in SCALES:
            out.append(Reading(f"{name}, α scaled by c = {c:g}", ("observer",),
                               {"observer.beta": b, "observer.scale": c}))
    for name, b in observers:
        for w in BANDWIDTHS:
            out.append(Reading(f"{name}, bandwidth ω_o = {w:g}", ("observer",),
                               {"observer.beta": b, "observer.bandwidth": w}))
    rho_inf = sc.controller.rho_inf
    for f in RHO_INF_FACTORS:
        value = round(rho_inf * f, 12)
        out.append(Reading(f"tracking floor ϱ_∞ = {value:g} (not {rho_inf:g})", ("funnel",),
                           {"controller.rho_inf": value}))
    for d in DECAYS:
        if d != sc.controller.decay:
            out.append(Reading(f"tracking decay l_t = {d:g} (not {sc.controller.decay:g}) [D8]",
                               ("funnel-decay",), {"controller.decay": d}))
    return out


def paired_readings(singles: list[Reading]) -> Iterator[Reading]:
    """Every two-group reading of ``singles``, in the search order."""
    for a, b in itertools.combinations(singles, 2):
        if not set(a.groups) & set(b.groups):
            yield a + b


@dataclass
class Outcome:
    """One reading's engine run: its claims table and how it ended."""

    reading: Reading
    table: list[claims.Claim]
    failure: Failure | None


@dataclass
class Need:
    """A claim that fails on the scenario, and the first reading under which it holds."""

    index: int  #: the claim's row in `claims.evaluate`'s table
    claim: claims.Claim  #: the claim on the scenario itself
    found: Outcome | None  #: the engine run that holds it; None when no reading does
    confirmed: claims.Claim | None = None  #: the same claim on the reference run of it
    best: claims.Claim | None = None  #: where none holds: the row with the largest margin


def search(prob: Problem, run: Callable[[dict[str, Any]], tuple[Problem, Metrics,
                                                                   Failure | None]],
           table: list[claims.Claim]) -> tuple[list[Need], int]:
    """For every claim of ``table`` (the scenario's) that does not hold, the first reading
    under which it holds. ``run(overrides)`` runs the engine; returns the needs and the
    number of readings run."""
    needs = {k: Need(k, c, None) for k, c in enumerate(table) if c.verdict != claims.HOLDS}
    runs = 0
    singles = single_readings(prob.scenario)
    for reading in itertools.chain(singles, paired_readings(singles)):
        unmet = [n for n in needs.values() if n.found is None]
        if not unmet:
            break
        variant, metrics, failure = run(reading.overrides)
        runs += 1
        rows = claims.evaluate(variant, metrics, failure)
        outcome = Outcome(reading, rows, failure)
        for need in unmet:
            row = rows[need.index]
            if row.verdict == claims.HOLDS:
                need.found = outcome
            elif need.best is None or (row.margin > need.best.margin):
                need.best = row
    return list(needs.values()), runs
