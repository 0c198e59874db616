"""A robustness study's folder (`robustness.study`): what it writes and how it merges.

`write` puts ``robustness.json`` (every run), ``README.md`` (the table, `table`) and one
plot per item (every claim's margin against the level, `plot`) into a folder it owns
(`OwnedFolder`). A study of some items can replace those items of an earlier study in the
same folder (`earlier_study`, ``--merge``): the folder then says which command made which
items (`Made`).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..errors import RunFileError
from ..io.paths import OwnedFolder
from .robustness import (
    CLAIMS,
    FAILS,
    ITEM_NAMES,
    MARGINS,
    MODULE_I_MARGINS,
    Evaluation,
    ItemResult,
    probe,
)
from .tasks import Pool


def _level(v: float | None, unit: str) -> str:
    return "none on the grid" if v is None else f"{v:.4g} {unit}".strip()


def table(results: list[ItemResult]) -> list[str]:
    """Markdown lines: per item and claim, the most severe level that keeps it."""
    claims = list(CLAIMS)
    lines = ["| item | " + " | ".join(claims) + " | how the first failing run stops | "
             "reference at the binding bracket |", "|---" * (len(claims) + 3) + "|"]
    for r in results:
        cells = []
        for c in claims:
            held, failed, monotone = r.brackets[c]
            if failed is None:
                text = f"all on the grid (to {_level(r.evaluations[-1].level, r.unit)})"
            else:
                how = "fails" if r.at(failed).outcomes[c][0] == FAILS else "the run stops"
                text = f"{_level(held, r.unit)} ({how} at {_level(failed, r.unit)})"
            cells.append(text + ("" if monotone else ", not monotone"))
        conf = r.confirmed
        if conf is None:
            ref = "not run"
        elif not conf:
            ref = "no claim fails on the grid"
        else:
            ends = []
            for e in ("holds", "fails"):
                if e in conf:
                    said = conf[e]["verdict"]
                    seed = conf[e].get("seed", 0)  # a study before seeds were recorded: 0
                    ends.append(f"{e}{f' (seed {seed})' if seed else ''}: "
                                f"{said.upper() if said == 'disagrees' else said}"
                                + (f" (it stops: {conf[e]['failure']})"
                                   if said == "undecided" else ""))
            ref = f"{conf['claim']}: " + ", ".join(ends)
        stops = next((f"at {_level(e.level, r.unit)}: {e.failure}" for e in r.evaluations
                      if e.failure), "no run stopped")
        lines.append(f"| {r.item} (`{r.key}`) | " + " | ".join(cells)
                     + f" | {stops.replace('|', '/')} | {ref} |")
    return lines


def plot(result: ItemResult, q_unit: str):
    """One figure: every margin of `MARGINS` against the item's level (``q_unit``: the
    unit of the plants' q, `Plant.units`, in which the observer's error is)."""
    from .mpl import pyplot

    plt = pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5), sharex=True)
    levels = np.array([e.level for e in result.evaluations])
    for ax, (name, (what, _)) in zip(axes.ravel(), MARGINS.items(), strict=True):
        values = np.array([e.margins[name] for e in result.evaluations])
        stopped = np.array([bool(e.module_i_failure if name in MODULE_I_MARGINS
                                 else e.failure) for e in result.evaluations])
        ax.plot(levels[~stopped], values[~stopped], "o-", ms=3, label="to the horizon")
        ax.plot(levels[stopped], values[stopped], "x", color="C3",
                label="run stopped (its margin to the stop)")
        if name not in ("observer", "formation"):
            ax.axhline(0.0, color="k", lw=0.6)
        ax.set_title(what.format(q=q_unit), fontsize=9)
        if np.all(levels > 0):
            ax.set_xscale("log")
            if levels.max() < 10 * levels.min():  # under a decade: its minor labels collide
                _label_levels(ax, levels)
        if len(levels) > 1 and levels[0] > levels[-1]:  # severity grows to the right
            ax.invert_xaxis()
        if stopped.any():
            ax.legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel(f"{result.key} ({result.unit})" if result.unit else result.key)
    fig.suptitle(f"Margins against {result.item}", fontsize=11)
    fig.tight_layout()
    return fig


def _label_levels(ax, levels: np.ndarray) -> None:
    """Ticks at the levels run, labelled as numbers, on a log axis spanning under a decade
    (where matplotlib labels its minor ticks, which then overlap)."""
    from matplotlib import ticker

    ax.xaxis.set_major_locator(ticker.FixedLocator(np.unique(levels)))
    ax.xaxis.set_major_formatter(ticker.FormatStrFormatter("%g"))
    ax.xaxis.set_minor_formatter(ticker.NullFormatter())


def plot_name(item: str) -> str:
    """The file name of an item's plot: 'period (zero hold)' → 'period_zero_hold.png'."""
    return item.replace(" ", "_").replace("(", "").replace(")", "") + ".png"


def claim_outputs(out: str | Path, item_names: list[str],
                  earlier: tuple[list[ItemResult], list[Made]] | None = None) -> OwnedFolder:
    """The output folder, with every file `write` will write claimed (`OwnedFolder.claim`
    refuses a file the command did not write): call it before any compute. A merge into
    ``earlier`` (`earlier_study`) writes every item's plot again, its items' too."""
    folder = OwnedFolder(out, "robustness")
    if earlier is not None:
        item_names = [*item_names, *(r.item for r in earlier[0])]
    for name in ("robustness.json", "README.md", *map(plot_name, item_names)):
        folder.claim(name)
    return folder


def command(scenario: str, base: dict, seeds: int, out: str | Path, workers: int,
            names: list[str] | None = None, scheduler: str | None = None,
            merge: bool = False, reference: bool = True) -> str:
    """The ``ppc-swarm robustness`` command line that makes this study (``merge``: into the
    study already in ``out``; ``reference``: with the reference's confirmations), each
    ``--set`` value as TOML and quoted for a shell where it needs it."""
    import shlex

    from ..config.toml import toml_value

    words = ["ppc-swarm robustness", scenario,
             *[f"--set {shlex.quote(f'{k}={toml_value(v)}')}" for k, v in base.items()],
             f"--seeds {seeds}"]
    if names is not None and list(names) != list(ITEM_NAMES):
        words.append("--items " + " ".join(f"'{n}'" for n in names))
    if not reference:
        words.append("--no-reference")
    if merge:
        words.append("--merge")
    where = f"--scheduler {scheduler}" if scheduler else f"--workers {workers}"
    return " ".join([*words, where, f"--out {Path(out).name}"])


@dataclass(frozen=True)
class Made:
    """One ``ppc-swarm robustness`` run that made items of a study folder."""

    command: str  #: its command line (`command`)
    items: list[str]  #: the items it studied
    wall_s: float  #: its wall time (s)
    machine: str  #: where it ran (`engine.io.provenance.machine`)
    where: str  #: how its reference runs were spread (`tasks.Pool.where`)
    evaluations: int  #: its engine evaluations (levels)
    engine_s: float  #: the engine's runs (s, summed)
    reference_s: float  #: the reference's runs (s, summed)
    date: str = ""  #: the day it ended (ISO); "" where not recorded
    reference: bool = True  #: whether it ran the reference's confirmations

    def sentence(self, seeds: int) -> str:
        """What it ran, in one sentence's words (its split between the executors where it
        was recorded)."""
        said = (f"`{self.command}` in {self.wall_s / 60:.1f} min on {self.machine}"
                f"{f' ({self.date})' if self.date else ''}")
        if not self.evaluations:
            return said
        said = (f"{said}: {self.evaluations} engine evaluations ({self.engine_s / 60:.1f} min; "
                f"seeds 0–{seeds - 1} for the items that draw random numbers)")
        if not self.reference:
            return f"{said}, without the reference's confirmations"
        return (f"{said}, then the reference's confirmations ({self.reference_s / 60:.1f} min "
                f"of runs, {self.where})")


def _item_result(data: dict) -> ItemResult:
    """An `ItemResult` from its ``robustness.json`` form (`dataclasses.asdict`'s)."""
    def evaluation(e: dict) -> Evaluation:
        return Evaluation(**{**e, "outcomes": {c: (o[0], float(o[1]))
                                               for c, o in e["outcomes"].items()}})

    return ItemResult(data["item"], data["key"], data["unit"],
                      [evaluation(e) for e in data["evaluations"]],
                      {c: (b[0], b[1], bool(b[2])) for c, b in data["brackets"].items()},
                      data["confirmed"])


def _made_of(data: dict) -> list[Made]:
    """The runs that made a folder's ``robustness.json``: its ``made_by`` list, or for a
    study written before that list, the study's own run and its ``later`` one."""
    if "made_by" in data:
        return [Made(**m) for m in data["made_by"]]
    wall = data["run_wall_s"]
    names = [r["item"] for r in data["items"]]
    made = [Made(command(data["scenario"], data["base"], data["seeds"], "robustness",
                         data["workers"], names, data["scheduler"]), names, data["wall_s"],
                 data["machine"], Pool(data["workers"], data["scheduler"]).where(),
                 sum(len(r["evaluations"]) for r in data["items"]), wall["engine"],
                 wall["reference"])]
    if "later" in data:  # (written by hand: its split between the executors unknown)
        later = data["later"]
        made.append(Made(later["command"], later["items"], later["wall_s"], later["machine"],
                         "", 0, math.nan, math.nan))
    return made


def earlier_study(out: str | Path, scenario: str, base: dict, seeds: int
                  ) -> tuple[list[ItemResult], list[Made]]:
    """The items of the study in the folder ``out`` and the runs that made them, for a new
    run to replace some of them (``--merge``); refused (`RunFileError`) before any compute
    where there is none, or where it is another scenario's, other keys' or other seeds'
    (its margins would not be comparable)."""
    if Path(out).exists() and not Path(out).is_dir():
        raise RunFileError(f"{out}: exists and is not a folder; --out names a folder here")
    path = Path(out) / "robustness.json"
    try:
        data = json.loads(path.read_text())
        results = [_item_result(r) for r in data["items"]]
        made = _made_of(data)
        mine = (data["scenario"], data["base"], data["seeds"])
    except FileNotFoundError:
        raise RunFileError(f"{path}: no study to merge into; run without --merge") from None
    except (OSError, ValueError, KeyError, TypeError, IndexError) as err:
        raise RunFileError(f"{path}: not a robustness study ({type(err).__name__}: {err})"
                           ) from None
    unknown = [r.item for r in results if r.item not in ITEM_NAMES]
    if unknown:
        raise RunFileError(f"{path}: items {unknown} are not the study's; expected some of "
                           f"{list(ITEM_NAMES)}")
    if mine != (scenario, base, seeds):
        raise RunFileError(f"{path}: a study of {mine[0]} with {mine[1]} on {mine[2]} seeds; "
                           f"expected {scenario} with {base} on {seeds} seeds to merge into")
    return results, made


def merged(earlier: tuple[list[ItemResult], list[Made]], results: list[ItemResult],
           made: Made) -> tuple[list[ItemResult], list[Made]]:
    """An earlier study with ``results`` (made by ``made``) in place of its runs of the same
    items, the items in `ITEM_NAMES` order; the runs that made none of what is left are
    dropped."""
    new = {r.item: r for r in results}
    items = {**{r.item: r for r in earlier[0]}, **new}
    order = sorted(items, key=lambda name: ITEM_NAMES.index(name))
    kept = [m for m in earlier[1] if set(m.items) - set(new)]
    return [items[name] for name in order], [*kept, made]


def write(results: list[ItemResult], out: str | Path, scenario: str, base: dict,
          seeds: int, machine: str, wall_s: float, workers: int = 1,
          scheduler: str | None = None,
          earlier: tuple[list[ItemResult], list[Made]] | None = None) -> Path:
    """Write a study's ``robustness.json``, ``README.md`` and one plot per item.

    Parameters
    ----------
    results : list of ItemResult
        What `robustness.study` found, one per item.
    out : str or Path
        The folder (made if missing; a folder another command owns is refused, `OwnedFolder`).
    scenario, base, seeds
        What the study ran: the scenario, its ``--set`` keys and the number of seeds (the
        README's command line is made from them, `command`).
    machine : str
        Where it ran (`engine.io.provenance.machine`).
    wall_s : float
        Its wall time (s).
    workers, scheduler
        How its runs were spread (`tasks.Pool`).
    earlier : tuple, optional
        `earlier_study`'s: the folder's earlier study, written with ``results`` in place of
        its runs of the same items (`merged`).

    Returns
    -------
    Path
        The folder.
    """
    import datetime

    from .figures import save

    names = [r.item for r in results]
    wall = {"engine": sum(e.wall_s for r in results for e in r.evaluations),
            "reference": sum(c[end]["wall_s"] for r in results if (c := r.confirmed)
                             for end in ("holds", "fails") if end in c)}
    reference = any(r.confirmed is not None for r in results)
    this = Made(command(scenario, base, seeds, out, workers, names, scheduler,
                        earlier is not None, reference),
                names,
                wall_s, machine, Pool(workers, scheduler).where(),
                sum(len(r.evaluations) for r in results), wall["engine"], wall["reference"],
                datetime.date.today().isoformat(), reference)
    results, made = merged(earlier, results, this) if earlier is not None else (results, [this])
    folder = claim_outputs(out, [r.item for r in results])
    plots = {r.item: plot_name(r.item)[:-4] for r in results}
    data = {"scenario": scenario, "base": base, "seeds": seeds,
            "made_by": [asdict(m) for m in made], "items": [asdict(r) for r in results]}
    folder.write_text("robustness.json", json.dumps(data, indent=1, default=str) + "\n")
    q_unit = probe(scenario, base).arms.plant.units[0]
    save({plots[r.item]: plot(r, q_unit) for r in results}, folder)
    later = [f"The item{'s' if len(m.items) > 1 else ''} "
             f"{', '.join(repr(i) for i in m.items)} {'are' if len(m.items) > 1 else 'is'} "
             f"from a later run, {m.sentence(seeds)}, which replaced the earlier runs of "
             f"{'them' if len(m.items) > 1 else 'it'}." for m in made[1:]]
    text = "\n".join([
        f"# The margins each claim keeps: `{scenario}`", "",
        " ".join([f"Made by {made[0].sentence(seeds)}.", *later]), "",
        "Each item alone, on its grid (`engine/analysis/robustness.py`, `items`): the most "
        "severe level found under which the claim holds over the whole horizon (bisection on "
        "the engine), and the mildest found where it does not. A claim holds when the run "
        "reaches the horizon and the claim never fails on the true quantities. It fails "
        "where it fails on them, or where the run stops on the claim's own guard (5.1's "
        "generator funnel, 5.3's tracking funnel); a run that stops first on anything else "
        "leaves it undecided (\"the run stops\"), which is not holding. Claims 5.1 and 5.2 "
        "are on Module I, which the agents never feed back into: where a run stops on the "
        "tracking funnel, they are decided on Module I alone, the same run with the "
        "tracking funnel widened to 10⁶ so that Module II cannot stop it (Module I's values "
        "are the run's, bit for bit, up to its stop). The last column "
        "runs the reference at both ends of the bracket of the first claim to fail (at the "
        "mildest level, a failing claim before one the run stops short of, then the "
        "earliest), the failing end on the seed whose engine run failed it (named where it "
        "is not seed 0), the holding end on seed 0: it agrees, disagrees, or is undecided "
        "where its own run stops first.",
        "", *table(results), "",
        "Claims 5.4 and 5.6 (observer settling, convergence) are not bisected, on any "
        "scenario: they do not hold even in the paper's own case under the default "
        "tolerances. The plots show their final errors instead.", "",
        *[f"![{r.item}]({plots[r.item]}.png)" for r in results], ""])
    folder.write_text("README.md", text)
    return folder.path
