"""The margins each claim keeps in an imperfect world (docs/model.md §9, §5).

For each item alone (`items`: a sensor's noise and rounding, saturated torques, sampled
links' period, delay and loss, a continuous link's delay), `study` finds on a stated grid
of levels, by bisection on the engine, the most severe level under which each claim of §5
still holds over the scenario's horizon, for every seed of the items that draw random
numbers, and (`confirm_all`) runs the reference at the bracket of the first claim to fail,
where the verdict is closest, several runs at a time in their own processes. With a Dask
scheduler, every run goes there as a task (`tasks.Pool`): the items side by side, a level's
seeds at once, then the reference's runs.

A claim holds at a level when the run reaches the horizon and the claim never fails on the
true quantities (`engine.metrics`: ``generator_fails_at`` … ``tracking_fails_at`` are NaN);
it fails where it fails on them or where the run stops on its own guard (`STOP_FAILS`), and
a run that stops first on anything else leaves it undecided (`outcome`), which is not
holding. Claims 5.1 and 5.2 are on Module I alone, which the agents never feed back into
(docs/model.md §2): where a run stops on Module II's guard, they are decided on Module I
alone (`MODULE_I_ALONE`), run to the horizon once per seed and set of the keys Module I reads
(`ModuleIRuns`).
Bisection assumes that a claim which fails at one level fails at every more severe one; the
runs it made are all kept, and a claim that holds above a level where it failed is reported
as not monotone. Claims 5.4 and 5.6 (observer settling, convergence) do not hold in the
paper's own case under the default tolerances (results/paper), so they are shown as curves
of their final errors, not as margins.

`robustness_folder` writes a study's results into a folder and reads them back to merge.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from ..config.loading import load_scenario
from ..errors import ScenarioError
from ..problem import Problem, build_problem
from ..runner import RunResult, simulate
from .claims import GUARDS
from .tasks import Pool


def section_of(label: str) -> str:
    """The section of docs/model.md §5 that a claim's name or a margin's description starts
    with ("5.2 no collision" → "5.2")."""
    return label.split()[0]


#: The claims whose margins the study finds: name → the first time (s) a run's result fails
#: it on the true quantities (`engine.metrics`), NaN when it never does.
CLAIMS: dict[str, Callable[[RunResult], float]] = {
    "5.1 generator funnel": lambda r: r.metrics.generator_fails_at,
    "5.2 no collision": lambda r: r.metrics.collision_at,
    "5.2 connectivity": lambda r: r.metrics.disconnection_at,
    "5.3 tracking funnel": lambda r: r.metrics.tracking_fails_at,
}
#: The claim whose guard a stop is (`Failure.kind` → claim, from `claims.GUARDS`): the run
#: fails that claim at the stop. Any other stop (an own view's funnel [D12], a non-finite
#: state, the reference's solver) fails no claim.
STOP_FAILS = {kind: name for section, kind in GUARDS.items() for name in CLAIMS
              if section_of(name) == section}
#: The sections of docs/model.md §5 whose claims are on Module I's φ alone, and those claims
#: (their margins: `MODULE_I_MARGINS`).
MODULE_I_SECTIONS = ("5.1", "5.2")
MODULE_I_CLAIMS = tuple(c for c in CLAIMS if section_of(c) in MODULE_I_SECTIONS)
#: Module I alone: the keys that widen Module II's tracking funnel to a constant 10⁶ (from
#: 10⁶ to 0.99·10⁶), where no tracking error the agents reach can stop the run. Module I is
#: autonomous, so its values are those of the run it stands beside, bit for bit where the
#: executor's steps are the same (tests/test_robustness.py); only Module II's change.
MODULE_I_ALONE = {"controller.rho0": 1e6, "controller.rho_inf": 0.99e6,
                  "controller.rho0_rule": "fixed"}
#: The scenario's sections that only Module II reads (the sensor [D13], the actuators and
#: what the observer is fed [D14]): Module I alone runs without their keys, so an item
#: there (noise, quantum, saturation) has one Module I alone per seed at all its levels
#: (`module_i_keys`, `ModuleIRuns`).
MODULE_II_SECTIONS = ("sensing", "actuation", "observer")
#: The stop of Module II's guard, past which Module I alone decides 5.1 and 5.2.
MODULE_II_STOP = GUARDS["5.3"]
#: A claim's outcome on a run: it holds to the horizon, fails, or the run stops before it
#: does either (undecided, so it does not hold).
HOLDS, FAILS, STOPS = "holds", "fails", "stops"


def outcome(result: RunResult, claim: str) -> tuple[str, float]:
    """The outcome of ``claim`` on ``result`` (`HOLDS`, `FAILS` or `STOPS`) and its time
    (s): when it first fails, when the run stopped, or NaN when it holds."""
    at = float(CLAIMS[claim](result))
    stop = result.failure
    if stop is not None and STOP_FAILS.get(stop.kind) == claim:
        at = stop.time if math.isnan(at) else min(at, stop.time)
    if not math.isnan(at):
        return FAILS, at
    return (HOLDS, math.nan) if stop is None else (STOPS, stop.time)


#: Each run's margins (the curves): name → (what it is, the value from a result). "{q}" in
#: what it is stands for the plants' unit of q (`plot` fills it in).
MARGINS: dict[str, tuple[str, Callable[[RunResult], float]]] = {
    "generator": ("5.1 min relative generator margin", lambda r: r.metrics.generator_margin),
    "collision": ("5.2 min edge clearance d − r (m)", lambda r: r.metrics.collision_clearance),
    "connectivity": ("5.2 min R − d (m)", lambda r: r.metrics.connectivity_clearance),
    "tracking": ("5.3 min 1 − |s|/ϱ", lambda r: r.metrics.tracking_margin),
    "observer": ("5.4 final max |x̂_1 − x_1| ({q})",
                 lambda r: float(r.metrics.observer_error_final[0])),
    "formation": ("5.6 final max |d − Δ| (m)", lambda r: r.metrics.formation_error_final),
}
#: The margins of the claims on Module I alone (`MODULE_I_SECTIONS`), each named by its
#: section first.
MODULE_I_MARGINS = tuple(name for name, (what, _value) in MARGINS.items()
                         if section_of(what) in MODULE_I_SECTIONS)


@dataclass(frozen=True)
class Item:
    """One imperfection: the key its level sets, its grid (ascending severity) and the
    keys it needs beside it."""

    name: str
    key: str
    unit: str
    levels: tuple[float, ...]  #: the grid, mildest first
    base: dict = field(default_factory=dict)  #: other keys the item sets
    seeded: bool = False  #: its draws depend on run.seed

    def overrides(self, level: float) -> dict:
        """The scenario keys of this item at ``level``."""
        return {**self.base, self.key: level}


def _ticks(dt: float, most: float) -> tuple[float, ...]:
    """Periods or delays on the tick grid: k · dt for k = 1, 2, 3, 4, 5, 6, 8, 10, … (about
    8 per decade) up to ``most`` (s)."""
    ks = sorted({round(10 ** (e / 8)) for e in range(0, 64)})
    return tuple(k * dt for k in ks if k * dt <= most * (1 + 1e-9))


def items(dt: float, units: tuple[str, str] = ("rad", "N·m")) -> dict[str, Item]:
    """The study's items for a grid tick ``dt`` (s) and the plant's ``units`` of q and of τ
    (`Plant.units`: the sensor's noise and quantum are in q's, the clip in τ's; a point
    mass's are m and N). Links' delay and loss ride on sampled
    links of a 1 ms period with the first-order hold, the period the paper's case keeps with
    that hold; the zero-order hold has no such period (docs/model.md §9.4). The continuous
    link's delay (no period, §9.5) runs from two ticks, its shortest, to 1 s."""
    q_unit, tau_unit = units
    geo = tuple(float(v) for v in np.geomspace(1e-5, 1.0, 31))
    carrier = {"comms.period": max(dt, round(1e-3 / dt) * dt), "comms.hold": "first"}
    return {
        "noise": Item("noise", "sensing.noise", q_unit, geo, seeded=True),
        "quantum": Item("quantum", "sensing.quantum", q_unit, geo),
        "saturation": Item("saturation", "actuation.tau_max", tau_unit,
                           tuple(float(v) for v in np.geomspace(1e3, 1e-1, 25))),
        "period (zero hold)": Item("period (zero hold)", "comms.period", "s",
                                   _ticks(dt, 0.1)),
        "period (first-order hold)": Item("period (first-order hold)", "comms.period", "s",
                                          _ticks(dt, 0.1), {"comms.hold": "first"}),
        "delay": Item("delay", "comms.delay", "s", _ticks(dt, 0.1), carrier),
        "delay (continuous)": Item("delay (continuous)", "comms.delay", "s",
                                   tuple(v for v in _ticks(dt, 1.0) if v > 1.5 * dt)),
        "loss": Item("loss", "comms.loss", "", (0.01, 0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4,
                                                0.5, 0.6, 0.7, 0.8, 0.9), carrier, True),
    }


#: The items of `items`, in the order the study runs them.
ITEM_NAMES = tuple(items(1e-4))


@dataclass
class Evaluation:
    """One item's level over every seed: the claims' verdicts and the worst margins."""

    level: float
    #: claim → its `outcome` over every seed, the worst first: `FAILS` when a seed fails it,
    #: else `STOPS` when a run stopped, else `HOLDS`; with the earliest such time (s)
    outcomes: dict[str, tuple[str, float]]
    margins: dict[str, float]
    failure: str  #: how the first stopped run stopped ("" when every run completed)
    wall_s: float
    #: how the first run that decided 5.1 and 5.2 stopped: the run's own failure, or that of
    #: Module I alone where the run stopped on Module II's guard ("" when every such run
    #: reached the horizon)
    module_i_failure: str = ""
    #: claim → the seed whose run gave its outcome (the first of the worst); the seed the
    #: reference confirms a failure on (`confirm_all`)
    seeds: dict[str, int] = field(default_factory=dict)

    def holds(self, claim: str) -> bool:
        """Whether ``claim`` holds over the horizon on every seed."""
        return self.outcomes[claim][0] == HOLDS


def _worse(a: tuple[str, float], b: tuple[str, float]) -> tuple[str, float]:
    """The worse of two outcomes: `FAILS` before `STOPS` before `HOLDS`, then earlier."""
    rank = {FAILS: 0, STOPS: 1, HOLDS: 2}
    return min(a, b, key=lambda o: (rank[o[0]], math.inf if math.isnan(o[1]) else o[1]))


@dataclass
class ItemResult:
    """An item's study: every evaluation, and per claim its bracket."""

    item: str
    key: str
    unit: str
    evaluations: list[Evaluation]
    #: claim → (most severe level found holding or None, mildest level found failing or
    #: None, monotone on the evaluated levels)
    brackets: dict[str, tuple[float | None, float | None, bool]]
    #: the reference at the binding bracket (`confirm`); None: not run
    confirmed: dict | None = None

    def at(self, level: float) -> Evaluation:
        """The evaluation at ``level`` (one of the evaluated levels)."""
        return next(e for e in self.evaluations if e.level == level)


@dataclass
class SeedRun:
    """One seed's run of an item at a level (Module I alone's, past a stop on Module II's
    guard, for 5.1 and 5.2): each claim's `outcome`, each margin, how the runs stopped."""

    outcomes: dict[str, tuple[str, float]]
    margins: dict[str, float]
    failure: str  #: how the run stopped ("" when it reached the horizon)
    module_i_failure: str  #: how the run that decided 5.1 and 5.2 stopped ("" likewise)
    wall_s: float
    seed: int = 0  #: its ``run.seed``
    #: the run stopped on Module II's guard (`MODULE_II_STOP`), and 5.1 and 5.2 are still
    #: the run's own: Module I alone is to decide them (`with_module_i`)
    needs_module_i: bool = False

    def with_module_i(self, alone: ModuleIRun, wall_s: float) -> SeedRun:
        """This run with 5.1 and 5.2, their margins and how the run deciding them stopped
        taken from Module I alone's ``alone``, and ``wall_s`` (s) more spent."""
        return replace(self, outcomes={**self.outcomes, **alone.outcomes},
                       margins={**self.margins, **alone.margins},
                       module_i_failure=alone.failure, wall_s=self.wall_s + wall_s,
                       needs_module_i=False)


@dataclass(frozen=True)
class ModuleIRun:
    """Module I alone's run (`module_i_keys`): the outcomes of `MODULE_I_CLAIMS`, the
    `MODULE_I_MARGINS`, how it stopped ("" when it reached the horizon), its wall time."""

    outcomes: dict[str, tuple[str, float]]
    margins: dict[str, float]
    failure: str
    wall_s: float


def how_stopped(res: RunResult) -> str:
    """How ``res`` stopped, in words ("" when it reached the horizon)."""
    return res.failure.describe() if res.failure is not None else ""


def module_i_keys(keys: dict) -> dict:
    """The keys of Module I alone beside a run of ``keys``: `MODULE_I_ALONE` over them, less
    those of `MODULE_II_SECTIONS`, which Module I never reads."""
    return {**{k: v for k, v in keys.items() if k.split(".")[0] not in MODULE_II_SECTIONS},
            **MODULE_I_ALONE}


def run_module_i(scenario: str, keys: dict, backend: str) -> ModuleIRun:
    """Run Module I alone beside a run of ``scenario`` with ``keys`` on ``backend``."""
    t0 = time.perf_counter()
    res = simulate(build_problem(load_scenario(scenario, module_i_keys(keys))), backend)
    return ModuleIRun({c: outcome(res, c) for c in MODULE_I_CLAIMS},
                      {name: float(MARGINS[name][1](res)) for name in MODULE_I_MARGINS},
                      how_stopped(res), time.perf_counter() - t0)


def run_seed(scenario: str, keys: dict, backend: str, module_i_alone: bool) -> SeedRun:
    """Run ``scenario`` with ``keys`` on ``backend``; where it stops on Module II's guard, and
    ``module_i_alone``, run Module I alone (`run_module_i`) to decide 5.1 and 5.2 (else the
    run is left `SeedRun.needs_module_i`, for `ModuleIRuns` to complete)."""
    t0 = time.perf_counter()
    res = simulate(build_problem(load_scenario(scenario, keys)), backend)
    stop, how = res.failure, how_stopped(res)
    run = SeedRun({c: outcome(res, c) for c in CLAIMS},
                  {name: float(value(res)) for name, (_what, value) in MARGINS.items()},
                  how, how, time.perf_counter() - t0, int(keys.get("run.seed", 0)),
                  stop is not None and stop.kind == MODULE_II_STOP)
    if module_i_alone and run.needs_module_i:
        alone = run_module_i(scenario, keys, backend)
        run = run.with_module_i(alone, alone.wall_s)
    return run


class ModuleIRuns:
    """Module I alone's runs of a study, by the scenario, keys (`module_i_keys`) and backend
    they ran: a level of an item Module I never reads repeats another's."""

    def __init__(self) -> None:
        self._runs: dict[tuple, ModuleIRun] = {}

    def __len__(self) -> int:
        """The runs kept."""
        return len(self._runs)

    @staticmethod
    def _key(call: tuple) -> tuple:
        scenario, keys, backend, _module_i_alone = call
        return scenario, backend, tuple(sorted((k, repr(v))
                                               for k, v in module_i_keys(keys).items()))

    def complete(self, calls: list[tuple], runs: list[SeedRun], pool: Pool) -> list[SeedRun]:
        """``runs`` (of ``calls``, `seed_call`'s arguments, in order) with every run that
        `SeedRun.needs_module_i` completed by Module I alone, each new one run by ``pool``
        (its wall time counted on the first run it completes) and kept."""
        keys = [self._key(call) if run.needs_module_i else None
                for call, run in zip(calls, runs, strict=True)]
        new = [key for key in dict.fromkeys(keys) if key is not None and key not in self._runs]
        for j, alone in pool.completed(run_module_i, [calls[keys.index(key)][:3] for key in new]):
            self._runs[new[j]] = alone
        out, unpaid = [], set(new)  # the new runs whose wall time no run has counted yet
        for run, key in zip(runs, keys, strict=True):
            if key is not None:
                alone = self._runs[key]
                run = run.with_module_i(alone, alone.wall_s if key in unpaid else 0.0)
                unpaid.discard(key)
            out.append(run)
        return out


def seed_call(scenario: str, base: dict, item: Item, level: float, seed: int,
              backend: str = "taichi", module_i_alone: bool = True) -> tuple:
    """The arguments of `run_seed` for ``item`` at ``level`` on seed ``seed``."""
    return (scenario, {**base, **item.overrides(level), "run.seed": seed}, backend,
            module_i_alone)


def seed_calls(scenario: str, base: dict, item: Item, level: float, seeds: int,
               backend: str = "taichi", module_i_alone: bool = True) -> list[tuple]:
    """The arguments of `run_seed` for ``item`` at ``level``: one call per seed (seeds
    0 … ``seeds`` − 1 if the item draws random numbers, else seed 0)."""
    return [seed_call(scenario, base, item, level, seed, backend, module_i_alone)
            for seed in range(seeds if item.seeded else 1)]


def combine(level: float, runs: list[SeedRun]) -> Evaluation:
    """One level's `Evaluation` from its seeds' runs, in seed order: per claim the worst
    outcome and the seed that gave it (`SeedRun.seed`; the first run's where every run held),
    per margin the worst value, the first seed's stop that is any."""
    outcomes = dict.fromkeys(CLAIMS, (HOLDS, math.nan))
    seeds = dict.fromkeys(CLAIMS, runs[0].seed if runs else 0)
    margins = {name: math.inf for name in MARGINS}
    for run in runs:
        for claim in CLAIMS:
            worst = _worse(outcomes[claim], run.outcomes[claim])  # the first on a tie
            if worst is not outcomes[claim]:
                outcomes[claim], seeds[claim] = worst, run.seed
        for name, v in run.margins.items():
            worse = max if name in ("observer", "formation") else min
            margins[name] = v if math.isinf(margins[name]) else worse(margins[name], v)
    return Evaluation(level, outcomes, margins, next((r.failure for r in runs if r.failure), ""),
                      sum(r.wall_s for r in runs),
                      next((r.module_i_failure for r in runs if r.module_i_failure), ""), seeds)


def evaluate(scenario: str, base: dict, item: Item, level: float, seeds: int,
             backend: str = "taichi", module_i_alone: bool = True,
             pool: Pool | None = None, module_i: ModuleIRuns | None = None) -> Evaluation:
    """Run ``item`` at ``level`` (every seed if seeded) on ``backend``, the seeds spread by
    ``pool`` (inline when None); 5.1 and 5.2 on Module I alone past a stop on Module II's
    guard, if ``module_i_alone``, from ``module_i``'s runs where it has them (a new
    `ModuleIRuns` when None)."""
    pool = pool or Pool()
    calls = seed_calls(scenario, base, item, level, seeds, backend, False)
    runs = pool.map(run_seed, calls)
    if module_i_alone:
        runs = (ModuleIRuns() if module_i is None else module_i).complete(calls, runs, pool)
    return combine(level, runs)


def bracket(holds: Callable[[int], bool], n: int) -> tuple[int, int]:
    """(the last index that holds or −1, the first that fails or n) on a grid of n levels of
    ascending severity, by bisection (assuming a claim fails at every level past its first
    failure)."""
    lo, hi = -1, n
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if holds(mid):
            lo = mid
        else:
            hi = mid
    return lo, hi


def study_item(scenario: str, base: dict, item: Item, seeds: int,
               progress: Callable[[str], None] | None = None,
               pool: Pool | None = None, module_i: ModuleIRuns | None = None) -> ItemResult:
    """Bracket every claim of ``item`` on its grid, sharing the runs between claims, each
    level's seeds spread by ``pool`` (inline when None), and Module I alone's runs kept in
    ``module_i`` (a new `ModuleIRuns` when None)."""
    cache: dict[int, Evaluation] = {}
    module_i = ModuleIRuns() if module_i is None else module_i

    def at(k: int) -> Evaluation:
        if k not in cache:
            cache[k] = evaluate(scenario, base, item, item.levels[k], seeds, pool=pool,
                                module_i=module_i)
            if progress is not None:
                ev = cache[k]
                progress(f"{item.name} = {ev.level:.4g} {item.unit}: "
                         f"{sum(map(ev.holds, CLAIMS))}/{len(CLAIMS)} claims hold")
        return cache[k]

    n = len(item.levels)
    brackets = {}
    for claim in CLAIMS:
        lo, hi = bracket(lambda k, c=claim: at(k).holds(c), n)
        seen = sorted(cache)
        monotone = not any(not cache[a].holds(claim) and cache[b].holds(claim)
                           for a in seen for b in seen if a < b)
        brackets[claim] = (item.levels[lo] if lo >= 0 else None,
                           item.levels[hi] if hi < n else None, monotone)
    evals = [cache[k] for k in sorted(cache)]
    return ItemResult(item.name, item.key, item.unit, evals, brackets)


def binding_bracket(item: Item, result: ItemResult) -> tuple[str, dict[str, float]] | None:
    """The claim of ``result`` that fails first on the item's grid and the ends of its
    bracket to run on the reference ({"holds": level, "fails": level}, an end without a
    level left out); None when no claim fails on the grid. At the mildest failing level, a
    claim the run fails comes before one it stops short of, then the earliest to fail."""
    failing = [(c, b) for c, b in result.brackets.items() if b[1] is not None]
    if not failing:
        return None
    index = {lv: k for k, lv in enumerate(item.levels)}

    def first(cb: tuple[str, tuple]) -> tuple[int, bool, float]:
        claim, (_held, failed, _monotone) = cb
        kind, t = result.at(failed).outcomes[claim]
        return index[failed], kind != FAILS, t

    claim, (held, failed, _) = min(failing, key=first)
    return claim, {end: level for end, level in (("holds", held), ("fails", failed))
                   if level is not None}


def verdict(engine: str, reference: str) -> str:
    """How the reference's outcome of a claim at a level meets the engine's: "agrees"
    when they are the same, or the engine stops short and the reference fails the claim;
    "undecided" when the reference stops before it decides; else "disagrees"."""
    if engine == reference:
        return "agrees"
    if reference == STOPS:
        return "undecided"
    return "disagrees" if HOLDS in (engine, reference) else "agrees"


def confirmed(claim: str, engine: ItemResult,
              runs: dict[str, tuple[float, int, Evaluation]]) -> dict:
    """`ItemResult.confirmed` from the reference's evaluation at each end of the bracket
    (``runs``: end → (level, seed, evaluation)) and the engine's (``engine``): both outcomes
    of ``claim`` there and their `verdict`, and the seed the reference ran."""
    out: dict = {"claim": claim}
    for end, (level, seed, ev) in runs.items():
        mine, theirs = engine.at(level).outcomes[claim], ev.outcomes[claim]
        out[end] = {"level": level, "seed": seed, "engine": mine, "reference": theirs,
                    "verdict": verdict(mine[0], theirs[0]), "failure": ev.failure,
                    "wall_s": ev.wall_s}
    return out


def confirm_all(scenario: str, base: dict, pairs: list[tuple[Item, ItemResult]],
                pool: Pool | None = None, progress: Callable[[str], None] | None = None
                ) -> None:
    """Run the reference at the binding bracket of every item (`binding_bracket`), the runs
    spread by ``pool`` (inline when None), and set each result's ``confirmed`` ({} where no
    claim fails). The failing end runs on the seed whose engine run failed the claim
    (`Evaluation.seeds`), so that both executors decide the same realisation; the holding
    end, where every seed held, on seed 0. Module I alone runs past a Module II stop only
    where the claim confirmed is on Module I. The runs are independent and the reference is
    deterministic, so the outcome does not depend on where they ran; only the wall time
    does.
    """
    jobs: list[tuple[int, str, float, int]] = []
    calls: list[tuple] = []
    claims: dict[int, str] = {}
    for k, (item, result) in enumerate(pairs):
        found = binding_bracket(item, result)
        result.confirmed = {}
        if found is not None:
            claims[k] = found[0]
            for end, level in found[1].items():
                seed = result.at(level).seeds.get(found[0], 0) if end == "fails" else 0
                jobs.append((k, end, level, seed))
                calls.append(seed_call(scenario, base, item, level, seed, "reference",
                                       found[0] in MODULE_I_CLAIMS))
    runs: dict[int, dict[str, tuple[float, int, Evaluation]]] = {k: {} for k in claims}
    for j, run in (pool or Pool()).completed(run_seed, calls):
        k, end, level, seed = jobs[j]
        ev = combine(level, [run])  # one run, on the job's seed
        runs[k][end] = (level, seed, ev)
        if progress is not None:
            mine = pairs[k][1].at(level).outcomes[claims[k]]
            said = verdict(mine[0], ev.outcomes[claims[k]][0])
            progress(f"reference: {pairs[k][0].name} = {level:.4g} {pairs[k][0].unit} "
                     f"({end}, seed {seed}): {said}")
    for k, claim in claims.items():
        order = [end for end in ("holds", "fails") if end in runs[k]]
        result = pairs[k][1]
        result.confirmed = confirmed(claim, result, {end: runs[k][end] for end in order})


def probe(scenario: str, base: dict) -> Problem:
    """``scenario`` with ``base`` built over one millisecond: its grid tick and plants."""
    return build_problem(load_scenario(scenario, {**base, "run.t_end": 1e-3,
                                                  "run.sample_dt": 1e-3}))


def chosen_items(scenario: str, base: dict, names: list[str] | None = None) -> list[Item]:
    """The `items` named (default all, in `ITEM_NAMES` order) on the grid tick of
    ``scenario`` with ``base``, in its plants' units."""
    prob = probe(scenario, base)
    table = items(prob.time.dt, prob.arms.plant.units)
    return [table[name] for name in names or table]


def check_items(scenario: str, base: dict, chosen: list[Item], reference: bool) -> None:
    """Refuse (`ScenarioError`, naming the item) what a run of the study would refuse, before
    any run: every item's keys at both ends of its grid with ``base``, through the scenario's
    checks and each executor's `check` (a study refused at its third item would have spent
    the first two's runs)."""
    from ..executors import executor_class

    backends = ("taichi", "reference") if reference else ("taichi",)
    for item in chosen:
        for level in (item.levels[0], item.levels[-1]):
            try:
                prob = build_problem(load_scenario(scenario, {**base, **item.overrides(level)}))
                for name in backends:
                    executor_class(name).check(prob)
            except ScenarioError as err:
                raise ScenarioError(f"{err.key} (the item {item.name!r} at {level:.4g})",
                                    err.value, err.expected) from None


def study(scenario: str, base: dict | None = None, names: list[str] | None = None,
          seeds: int = 3, reference: bool = True, workers: int = 1,
          scheduler: str | None = None,
          progress: Callable[[str], None] | None = None) -> list[ItemResult]:
    """The margins each claim keeps under each imperfection alone (docs/model.md §9).

    For each item (noise, quantum, saturation, link periods, delay, loss) the most severe
    level on the item's stated grid under which each claim of docs/model.md §5 holds, found
    by bisection on the engine over ``seeds`` seeds.

    Parameters
    ----------
    scenario : str
        A built-in name or a TOML path.
    base : dict, optional
        ``"section.key"`` → value for every run.
    names : list of str, optional
        The items to study; default all.
    seeds : int
        Seeds each level runs on; a level holds when it holds on all.
    reference : bool
        Confirm each item's binding bracket on the reference (`confirm_all`), once every
        item's bisection is done.
    workers : int
        Reference runs at a time, each in its own process (without ``scheduler``; the
        engine's runs use every core in this process).
    scheduler : str, optional
        A Dask scheduler's address (``tcp://HOST:PORT``, the ``sweep`` extra): every run
        goes there instead, the items' bisections side by side, each level's seeds at once,
        then the reference's runs.
    progress : callable, optional
        ``progress(note)`` as each run ends.

    Returns
    -------
    list of ItemResult
        Per item, the brackets of each claim and the runs that decided them.
    """
    base = dict(base or {})
    chosen = chosen_items(scenario, base, names)
    check_items(scenario, base, chosen, reference)
    module_i = ModuleIRuns()  # one for all the items: noise, quantum and saturation share it
    with Pool(scheduler=scheduler) as engine:
        def one(item: Item) -> tuple[Item, ItemResult]:
            return item, study_item(scenario, base, item, seeds, progress, engine, module_i)

        if scheduler:  # the items' bisections side by side, each submitting its own levels
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(len(chosen)) as threads:
                pairs = list(threads.map(one, chosen))
        else:
            pairs = [one(item) for item in chosen]
        if reference:
            with Pool(workers, scheduler) as runs:
                confirm_all(scenario, base, pairs, runs, progress)
    return [result for _item, result in pairs]
