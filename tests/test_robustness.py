"""`ppc-swarm robustness` (engine/analysis/robustness.py, robustness_folder.py): the
bisection finds the boundary of a monotone verdict with few runs, a stop fails only the claim
whose guard it is, the table says what was found, and the command writes its folder (and
refuses a file it did not write there)."""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from types import SimpleNamespace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.analysis.robustness import CLAIMS, FAILS, HOLDS, STOPS, bracket, items, outcome, verdict
from engine.errors import Failure, RunFileError
from engine.metrics import Metrics

from .conftest import run_cli


@settings(max_examples=200, deadline=None)
@given(n=st.integers(1, 60), data=st.data())
def test_bisection_finds_the_boundary_of_a_monotone_verdict(n, data):
    first_fail = data.draw(st.integers(0, n))  # n: holds everywhere
    calls = []

    def holds(k: int) -> bool:
        calls.append(k)
        return k < first_fail

    lo, hi = bracket(holds, n)
    assert (lo, hi) == (first_fail - 1, first_fail)
    assert len(set(calls)) <= n.bit_length() + 1


#: Times (s). No subnormals: Taichi's runtime flushes them to zero in this process, and
#: hypothesis refuses to draw them there.
TIMES = st.floats(0.0, 20.0, allow_subnormal=False)


@settings(max_examples=100, deadline=None)
@given(fails=st.lists(st.one_of(st.just(math.nan), TIMES), min_size=4, max_size=4),
       stop=st.one_of(st.none(), st.tuples(
           st.sampled_from(["generator funnel", "own view funnel", "tracking funnel",
                            "non-finite state", "solver"]), TIMES)))
def test_a_stop_fails_only_the_claim_whose_guard_it_is(fails, stop):
    names = ("generator_fails_at", "collision_at", "disconnection_at", "tracking_fails_at")
    result = SimpleNamespace(metrics=Metrics(**dict(zip(names, fails, strict=True))),
                             failure=None if stop is None else Failure(stop[1], stop[0]))
    guards = {"generator funnel": "5.1 generator funnel",
              "tracking funnel": "5.3 tracking funnel"}
    for claim, seen in zip(CLAIMS, fails, strict=True):
        kind, at = outcome(result, claim)
        if stop is not None and guards.get(stop[0]) == claim:
            assert (kind, at) == (FAILS, stop[1] if math.isnan(seen) else min(seen, stop[1]))
        elif not math.isnan(seen):
            assert (kind, at) == (FAILS, seen)  # on the true quantities, before any stop
        elif stop is not None:
            assert (kind, at) == (STOPS, stop[1])  # undecided: the run did not get there
        else:
            assert kind == HOLDS and math.isnan(at)


def test_the_references_verdict_is_undecided_only_where_it_stops_first():
    said = {(e, r): verdict(e, r) for e in (HOLDS, FAILS, STOPS) for r in (HOLDS, FAILS, STOPS)}
    assert said == {(HOLDS, HOLDS): "agrees", (HOLDS, FAILS): "disagrees",
                    (HOLDS, STOPS): "undecided", (FAILS, HOLDS): "disagrees",
                    (FAILS, FAILS): "agrees", (FAILS, STOPS): "undecided",
                    (STOPS, HOLDS): "disagrees", (STOPS, FAILS): "agrees",
                    (STOPS, STOPS): "agrees"}


def test_the_grids_are_stated_and_on_the_tick():
    grid = items(1e-4)
    for item in grid.values():
        assert len(item.levels) >= 10
    for name in ("period (zero hold)", "period (first-order hold)", "delay",
                 "delay (continuous)"):
        ticks = [lv / 1e-4 for lv in grid[name].levels]
        assert all(abs(t - round(t)) < 1e-9 for t in ticks) and ticks == sorted(ticks)
    tau = grid["saturation"].levels
    assert list(tau) == sorted(tau, reverse=True)  # a smaller limit is more severe
    assert grid["delay"].base["comms.hold"] == "first" and grid["noise"].seeded
    assert grid["delay (continuous)"].levels[0] == 2e-4  # the shortest continuous delay
    assert "comms.period" not in grid["delay (continuous)"].base


def test_the_items_are_in_the_plants_units():
    """The sensor's noise and quantum in q's unit, the clip in τ's: rad and N·m for arms,
    m and N for point masses (a study of point masses once said rad and N·m)."""
    from engine.analysis.robustness import chosen_items

    for scenario, (q_unit, tau_unit) in (("paper", ("rad", "N·m")),
                                         ("paper_point_mass", ("m", "N"))):
        grid = {i.name: i for i in chosen_items(scenario, {})}
        assert grid["noise"].unit == grid["quantum"].unit == q_unit, scenario
        assert grid["saturation"].unit == tau_unit, scenario
        assert grid["delay"].unit == "s" and grid["loss"].unit == ""


def test_the_command_writes_its_table_json_and_plots(tmp_path, capsys):
    out = tmp_path / "rob"
    proc = run_cli("robustness", "paper", "--items", "saturation", "--t-end", "0.7",
                   "--seeds", "1", "--no-reference", "--quiet", "--out", str(out), check=True)
    assert "README.md" in proc.stdout
    data = json.loads((out / "robustness.json").read_text())
    (item,) = data["items"]
    assert item["item"] == "saturation" and set(item["brackets"]) == set(CLAIMS)
    held, failed, _ = item["brackets"]["5.3 tracking funnel"]
    assert failed is not None and (held is None or held > failed)  # clipping harder fails
    text = (out / "README.md").read_text()
    assert "| saturation (`actuation.tau_max`) |" in text and "not run" in text
    # the stop is the tracking funnel's: 5.3 fails there; 5.1 and 5.2, on Module I, which
    # no clip reaches, are decided on Module I alone and hold at every level
    row = next(line for line in text.splitlines() if line.startswith("| saturation"))
    cells = [c.strip() for c in row.split("|")[2:6]]
    assert cells[3].endswith("(fails at 68.13 N·m)")
    assert cells[:3] == ["all on the grid (to 0.1 N·m)"] * 3
    stopped = [e for e in item["evaluations"] if e["failure"]]
    assert stopped and not any(e["module_i_failure"] for e in stopped)
    # the line that made it is the command, with every key set and the seeds
    made = text.split("Made by `")[1].split("`")[0]
    assert made.startswith("ppc-swarm robustness paper --set run.t_end=0.7 --seeds 1 ")
    assert "--items 'saturation' --no-reference" in made and made.endswith("--out rob")
    assert (out / "saturation.png").stat().st_size > 1000
    # the folder reads back as it was written
    from engine.analysis.robustness_folder import earlier_study

    again, made = earlier_study(out, "paper", {"run.t_end": 0.7}, 1)
    assert json.dumps([asdict(r) for r in again]) == json.dumps(data["items"])
    assert [m.items for m in made] == [["saturation"]]
    # --merge: another item joins it, in the study's order, and the folder says who made what
    run_cli("robustness", "paper", "--items", "quantum", "--t-end", "0.7", "--seeds", "1",
            "--no-reference", "--quiet", "--merge", "--out", str(out), check=True)
    data = json.loads((out / "robustness.json").read_text())
    assert [i["item"] for i in data["items"]] == ["quantum", "saturation"]
    assert data["items"][1]["evaluations"] == item["evaluations"]  # kept as it was
    assert [m["items"] for m in data["made_by"]] == [["saturation"], ["quantum"]]
    assert "--items 'quantum' --no-reference --merge --workers" in data["made_by"][1]["command"]
    text = (out / "README.md").read_text()
    assert "| quantum (`sensing.quantum`) |" in text and "| saturation (`actuation" in text
    assert "The item 'quantum' is from a later run, `ppc-swarm robustness" in text
    assert (out / "quantum.png").exists() and (out / "saturation.png").exists()
    # a merge writes the earlier items' plots again: one the folder does not own (a copy of
    # the folder without its manifest's latest entries) is refused before any compute
    manifest = json.loads((out / ".ppc-swarm-owned.json").read_text())
    (out / ".ppc-swarm-owned.json").write_text(json.dumps(
        {**manifest, "files": [f for f in manifest["files"] if f != "saturation.png"]}))
    import engine.analysis.robustness as robustness
    from engine.cli import main

    def computed(*_args, **_kwargs):
        raise AssertionError("the study ran before the folder was checked")

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(robustness, "study", computed)
        code = main(["robustness", "paper", "--items", "quantum", "--t-end", "0.7", "--seeds",
                     "1", "--no-reference", "--quiet", "--merge", "--out", str(out)])
    assert code != 0
    assert "saturation.png: exists and was not written by ppc-swarm" in capsys.readouterr().err
    assert json.loads((out / "robustness.json").read_text()) == data
    (out / ".ppc-swarm-owned.json").write_text(json.dumps(manifest))
    # other seeds (or keys, or scenario) are another study: refused in one line, untouched
    proc = run_cli("robustness", "paper", "--items", "noise", "--t-end", "0.7", "--seeds", "2",
                   "--merge", "--out", str(out), "--quiet")
    assert proc.returncode != 0 and len(proc.stderr.strip().splitlines()) == 1
    assert "on 1 seeds; expected paper" in proc.stderr
    assert json.loads((out / "robustness.json").read_text()) == data
    proc = run_cli("robustness", "paper", "--items", "noise", "--merge", "--quiet", "--out",
                   str(tmp_path / "none"))
    assert proc.returncode != 0 and "no study to merge into" in proc.stderr
    assert not (tmp_path / "none").exists()
    # a file the command did not write is refused, before any compute
    (out / "notes.md").write_text("mine")
    (out / "README.md").unlink()
    (out / ".ppc-swarm-owned.json").unlink()
    proc = run_cli("robustness", "paper", "--items", "saturation", "--t-end", "0.7",
                   "--out", str(out), "--quiet")
    assert proc.returncode != 0 and "was not written by ppc-swarm" in proc.stderr
    assert (out / "notes.md").read_text() == "mine"


@pytest.mark.parametrize("args", [["--items", "telepathy"], ["--seeds", "0"],
                                  ["--scheduler", "nonsense", "--items", "noise"]])
def test_bad_options_are_refused_in_one_line(tmp_path, args):
    proc = run_cli("robustness", "paper", "--out", str(tmp_path / "r"), *args)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1


def test_an_item_no_run_could_make_is_refused_before_any_run(tmp_path):
    """The IMEX Module II cannot solve a clipped torque: the saturation item, third in
    the study, is refused by name before the first item's runs."""
    proc = run_cli("robustness", "paper", "--set", 'run.arm_scheme="ars443"', "--quiet",
                   "--out", str(tmp_path / "r"))
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "actuation.tau_max (the item 'saturation' at 1000) = 1000.0:" in proc.stderr
    assert not (tmp_path / "r").exists()


def test_the_parsers_item_names_are_the_studys():
    from engine.analysis.robustness import ITEM_NAMES
    from engine.cli import ROBUSTNESS_ITEMS

    assert ROBUSTNESS_ITEMS == ITEM_NAMES


def test_the_references_confirmation_is_the_same_for_any_number_of_workers():
    # two ends of a saturation bracket on the reference (0.7 s, where 68 N·m stops on the
    # tracking funnel at 0.69 s and 100 N·m holds) and an item with no failing claim, run
    # inline and in two spawned processes: the same verdicts, failures and levels; the
    # claim confirmed is the one the stop fails, not the first in the table
    from engine.analysis.robustness import ItemResult, confirm_all, evaluate
    from engine.analysis.tasks import Pool

    grid = items(1e-4)
    sat, noise = grid["saturation"], grid["noise"]
    held, failed = sat.levels[6], sat.levels[7]
    assert (round(held), round(failed)) == (100, 68)
    base = {"run.t_end": 0.7, "run.sample_dt": 0.1}
    engine = [evaluate("paper", base, sat, level, 1) for level in (held, failed)]
    assert engine[1].outcomes["5.1 generator funnel"][0] == HOLDS  # on Module I alone
    assert engine[1].outcomes["5.3 tracking funnel"][0] == FAILS

    def pairs():
        return [(sat, ItemResult(sat.name, sat.key, sat.unit, engine,
                                 dict.fromkeys(CLAIMS, (held, failed, True)))),
                (noise, ItemResult(noise.name, noise.key, noise.unit, [],
                                   dict.fromkeys(CLAIMS, (1.0, None, True))))]

    outcomes = []
    for workers in (1, 2):
        runs = pairs()
        with Pool(workers) as pool:
            confirm_all("paper", base, runs, pool)
        outcomes.append([r.confirmed for _i, r in runs])
    for (sat_conf, noise_conf) in outcomes:
        assert noise_conf == {}
        assert sat_conf["claim"] == "5.3 tracking funnel"
        assert sat_conf["holds"]["verdict"] == sat_conf["fails"]["verdict"] == "agrees"
        assert sat_conf["holds"]["reference"] == (HOLDS, pytest.approx(math.nan, nan_ok=True))
        assert sat_conf["fails"]["reference"][0] == FAILS
        # where the funnel is left: the reference's solver stops on its boundary there
        assert sat_conf["fails"]["failure"].startswith("tracking funnel at agent 1, joint 0 at "
                                                       "t = 0.688")
        assert "on the funnel's boundary within rtol" in sat_conf["fails"]["failure"]
        for end in ("holds", "fails"):
            del sat_conf[end]["wall_s"]
    assert json.dumps(outcomes[0]) == json.dumps(outcomes[1])  # NaN as NaN


def test_module_i_alone_reads_every_claim_and_margin_of_its_sections_and_no_other():
    # one list (MODULE_I_SECTIONS) decides both: a claim or margin added to 5.1 or 5.2 joins
    # Module I alone, one added elsewhere does not
    from engine.analysis.robustness import MARGINS, MODULE_I_CLAIMS, MODULE_I_MARGINS, section_of

    assert MODULE_I_CLAIMS == ("5.1 generator funnel", "5.2 no collision", "5.2 connectivity")
    assert MODULE_I_MARGINS == ("generator", "collision", "connectivity")
    sections = {section_of(c) for c in MODULE_I_CLAIMS}
    assert sections == {section_of(MARGINS[m][0]) for m in MODULE_I_MARGINS}
    assert all(section_of(MARGINS[m][0]) not in sections for m in MARGINS
               if m not in MODULE_I_MARGINS)


def test_module_i_alone_is_the_runs_module_i_bit_for_bit_and_decides_it_past_the_stop():
    # zero-hold links at 0.1 ms: Module I sees the item, and the run stops on the tracking
    # funnel at 6.90 s. Module I alone (the tracking funnel widened) has the run's φ at every
    # sample up to the stop, bit for bit, and reaches the horizon; 5.1 and 5.2 are read there
    from engine.analysis.robustness import MODULE_I_ALONE, MODULE_I_CLAIMS, MODULE_II_STOP, evaluate
    from engine.config.loading import load_scenario
    from engine.problem import build_problem
    from engine.runner import simulate

    keys = {"run.dt_max": 1e-4, "comms.period": 1e-4, "run.t_end": 7.5, "run.sample_dt": 0.01}
    run = simulate(build_problem(load_scenario("paper", keys)), keep_frames=True)
    alone = simulate(build_problem(load_scenario("paper", {**keys, **MODULE_I_ALONE})),
                     keep_frames=True)
    assert run.failure.kind == MODULE_II_STOP and 6.8 < run.failure.time < 7.0
    assert alone.failure is None and alone.frames[-1].time == pytest.approx(7.5)
    assert len(run.frames) > 600
    for a, b in zip(run.frames, alone.frames, strict=False):
        assert a.time == b.time and (a.phi == b.phi).all()
    assert not (run.frames[-1].q == alone.frames[len(run.frames) - 1].q).all()  # Module II's
    item = items(1e-4)["period (zero hold)"]
    ev = evaluate("paper", {k: v for k, v in keys.items() if k != "comms.period"}, item,
                  1e-4, 1)
    assert ev.failure.startswith("tracking funnel") and ev.module_i_failure == ""
    for claim in CLAIMS:
        assert ev.outcomes[claim][0] == (HOLDS if claim in MODULE_I_CLAIMS else FAILS)
    assert ev.margins["generator"] == alone.metrics.generator_margin
    assert ev.margins["tracking"] == run.metrics.tracking_margin


def test_module_i_alone_runs_once_per_seed_for_every_level_of_an_item_it_never_reads(
        monkeypatch):
    # noise and saturation at two levels each, on two seeds, every run stopping on Module
    # II's guard: one Module I alone per seed for both items (its keys drop the sensor's and
    # actuators' sections), its wall time counted once; a link's period reaches Module I,
    # so each of its levels has its own
    from engine.analysis import robustness as rb

    grid, made = items(1e-4), []

    def fake_run_seed(scenario, keys, backend, module_i_alone):
        assert not module_i_alone  # evaluate completes the runs itself
        run = _seed_run(FAILS, 1.0, "5.3 tracking funnel", keys["run.seed"])
        return rb.replace(run, needs_module_i=True, wall_s=1.0)

    def fake_run_module_i(scenario, keys, backend):
        made.append(rb.module_i_keys(keys))
        return rb.ModuleIRun(dict.fromkeys(rb.MODULE_I_CLAIMS, (HOLDS, math.nan)),
                             dict.fromkeys(rb.MODULE_I_MARGINS, 0.25), "", 10.0)

    monkeypatch.setattr(rb, "run_seed", fake_run_seed)
    monkeypatch.setattr(rb, "run_module_i", fake_run_module_i)
    module_i = rb.ModuleIRuns()
    noise = [rb.evaluate("paper", {}, grid["noise"], level, 2, module_i=module_i)
             for level in (0.1, 0.2)]
    sat = [rb.evaluate("paper", {}, grid["saturation"], level, 2, module_i=module_i)
           for level in (10.0, 1.0)]
    assert sorted(m["run.seed"] for m in made) == [0, 1]  # saturation's seed 0 is noise's
    assert all(not any(k.startswith(("sensing.", "actuation.")) for k in m) for m in made)
    assert [e.wall_s for e in noise + sat] == [22.0, 2.0, 1.0, 1.0]
    for ev in noise + sat:
        assert ev.outcomes["5.1 generator funnel"][0] == HOLDS  # Module I alone's
        assert ev.outcomes["5.3 tracking funnel"][0] == FAILS  # the run's own
        assert ev.margins["generator"] == 0.25 and ev.margins["tracking"] == 0.5
    made.clear()
    period = grid["period (zero hold)"]
    for level in period.levels[:2]:
        rb.evaluate("paper", {}, period, level, 1, module_i=module_i)
    assert [m["comms.period"] for m in made] == list(period.levels[:2])


def test_module_i_alone_kept_from_another_level_decides_as_its_own_run_would():
    # saturation at 68 and 46 N·m over 0.7 s: both stop on the tracking funnel; the second
    # level's 5.1 and 5.2 come from the first's Module I alone, and equal what run_seed,
    # running Module I alone itself, gives at that level
    from engine.analysis import robustness as rb

    sat = items(1e-4)["saturation"]
    base = {"run.t_end": 0.7, "run.sample_dt": 0.1}
    module_i = rb.ModuleIRuns()
    first, second = (rb.evaluate("paper", base, sat, sat.levels[k], 1, module_i=module_i)
                     for k in (7, 8))
    own = rb.combine(sat.levels[8], [rb.run_seed(*rb.seed_call("paper", base, sat,
                                                                sat.levels[8], 0))])
    assert second.failure.startswith("tracking funnel") and second.module_i_failure == ""
    for claim in CLAIMS:
        assert second.outcomes[claim] == pytest.approx(own.outcomes[claim], nan_ok=True)
    assert second.margins == own.margins
    assert first.margins["generator"] == second.margins["generator"]
    assert len(module_i) == 1


def _without_walls(results) -> str:
    from dataclasses import asdict

    data = [asdict(r) for r in results]
    for r in data:
        for e in r["evaluations"]:
            del e["wall_s"]
    return json.dumps(data)  # NaN as NaN


def test_a_study_on_a_dask_scheduler_is_the_study_here():
    # the engine's seeds of a level as tasks on two worker processes: the same outcomes,
    # margins and stops as inline, for a seeded item (noise, 2 seeds) and one whose stops
    # run Module I alone (saturation)
    distributed = pytest.importorskip("distributed")
    from engine.analysis.robustness import study

    base = {"run.t_end": 0.7, "run.sample_dt": 0.1}
    names = ["noise", "saturation"]
    here = study("paper", base, names, seeds=2, reference=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        there = study("paper", base, names, seeds=2, reference=False,
                      scheduler=cluster.scheduler_address)
    assert _without_walls(there) == _without_walls(here)
    assert any(e.module_i_failure == "" and e.failure for e in here[1].evaluations)


def _seed_run(worst: str, t: float = math.nan, only: str | None = None, seed: int = 0):
    """A `SeedRun` on ``seed`` whose every claim (or claim ``only``, the others holding) has
    outcome ``worst`` at time t."""
    from engine.analysis.robustness import MARGINS, SeedRun

    outcomes = {c: (worst, t) if only in (None, c) else (HOLDS, math.nan) for c in CLAIMS}
    return SeedRun(outcomes, dict.fromkeys(MARGINS, 0.5), "", "", 0.0, seed)


@settings(max_examples=100, deadline=None)
@given(kinds=st.lists(st.sampled_from([HOLDS, STOPS, FAILS]), min_size=1, max_size=5),
       times=st.lists(st.sampled_from([1.0, 2.0, 3.0]), min_size=5, max_size=5))
# (times has a time for every seed the kinds may have: zip stops at the kinds)
def test_a_levels_outcome_names_the_first_seed_that_gave_it(kinds, times):
    from engine.analysis.robustness import combine

    runs = [_seed_run(kind, math.nan if kind == HOLDS else t, seed=k)
            for k, (kind, t) in enumerate(zip(kinds, times, strict=False))]
    ev = combine(0.5, runs)
    rank = {FAILS: 0, STOPS: 1, HOLDS: 2}
    keys = [(rank[k], math.inf if k == HOLDS else t) for k, t in zip(kinds, times, strict=False)]
    first = keys.index(min(keys))
    for claim in CLAIMS:
        assert ev.seeds[claim] == first
        assert ev.outcomes[claim][0] == kinds[first]


def test_the_reference_confirms_a_failure_on_the_seed_that_failed(monkeypatch):
    """A seeded item whose failing level failed on seed 1 only (seed 0 held there): the
    reference runs that end on seed 1, the engine's failing realisation, and the holding end
    on seed 0; the verdicts compare those runs, and the table names the seed."""
    from engine.analysis import robustness as rb
    from engine.analysis.robustness_folder import table

    loss = items(1e-4)["loss"]
    held, failed = loss.levels[8], loss.levels[9]
    claim = "5.3 tracking funnel"
    engine = [rb.combine(held, [_seed_run(HOLDS), _seed_run(HOLDS, seed=1)]),
              rb.combine(failed, [_seed_run(HOLDS), _seed_run(FAILS, 11.45, claim, 1)])]
    assert engine[1].seeds[claim] == 1 and engine[1].seeds["5.1 generator funnel"] == 0
    brackets = {c: (held, failed, True) if c == claim else (failed, None, True) for c in CLAIMS}
    result = rb.ItemResult(loss.name, loss.key, loss.unit, engine, brackets)
    seen = []

    def fake_run_seed(scenario, keys, backend, module_i_alone):
        seen.append((keys[loss.key], keys["run.seed"], backend))
        return _seed_run(FAILS if keys["run.seed"] == 1 else HOLDS, 11.4, claim,
                         keys["run.seed"])

    monkeypatch.setattr(rb, "run_seed", fake_run_seed)
    rb.confirm_all("paper", {}, [(loss, result)])
    assert sorted(seen) == sorted([(held, 0, "reference"), (failed, 1, "reference")])
    conf = result.confirmed
    assert conf["claim"] == claim
    assert (conf["holds"]["seed"], conf["fails"]["seed"]) == (0, 1)
    assert conf["holds"]["verdict"] == conf["fails"]["verdict"] == "agrees"
    row = table([result])[-1]
    assert f"{claim}: holds: agrees, fails (seed 1): agrees" in row


def _result(name: str, level: float = 1.0):
    from engine.analysis.robustness import Evaluation, ItemResult

    ev = Evaluation(level, {c: (HOLDS, math.nan) for c in CLAIMS}, {"tracking": 0.5}, "", 1.0)
    return ItemResult(name, "k", "", [ev], {c: (level, None, True) for c in CLAIMS}, {})


def test_a_merge_keeps_every_item_it_does_not_redo_and_the_runs_that_made_them():
    from engine.analysis.robustness_folder import Made, merged

    def made(*names: str) -> Made:
        return Made("ppc-swarm robustness " + " ".join(names), list(names), 1.0, "m", "here",
                    1, 0.5, 0.5)

    first, second, third = made("noise", "loss"), made("loss"), made("loss", "quantum")
    items, runs = merged(([_result("loss"), _result("noise")], [first]), [_result("loss", 2.0)],
                         second)
    assert [r.item for r in items] == ["noise", "loss"] and items[1].evaluations[0].level == 2
    assert runs == [first, second]
    items, runs = merged((items, runs), [_result("loss", 3.0), _result("quantum")], third)
    assert [r.item for r in items] == ["noise", "quantum", "loss"]
    assert runs == [first, third]  # the second made nothing that is left


def test_a_run_without_the_reference_says_so_not_zero_minutes_of_its_runs():
    from engine.analysis.robustness_folder import Made

    def said(reference: bool) -> str:
        return Made("ppc-swarm robustness paper", ["noise"], 90.0, "m", "2 at a time", 4,
                    84.0, 0.0, "2026-12-23", reference).sentence(2)

    assert said(False).endswith("(1.4 min; seeds 0–1 for the items that draw random "
                                "numbers), without the reference's confirmations")
    assert said(True).endswith("then the reference's confirmations (0.0 min of runs, "
                               "2 at a time)")


def test_a_study_written_before_its_runs_were_listed_reads_them(tmp_path):
    from engine.analysis.robustness_folder import earlier_study

    old = {"scenario": "paper", "base": {"run.dt_max": 1e-4}, "seeds": 2, "machine": "m",
           "workers": 2, "scheduler": None, "wall_s": 600.0,
           "run_wall_s": {"engine": 60.0, "reference": 900.0},
           "items": [asdict(_result("noise"))],
           "later": {"items": ["noise"], "command": "ppc-swarm robustness paper --items "
                     "'noise'", "wall_s": 30.0, "machine": "m"}}
    (tmp_path / "robustness.json").write_text(json.dumps(old))
    items, made = earlier_study(tmp_path, "paper", {"run.dt_max": 1e-4}, 2)
    assert json.dumps([asdict(r) for r in items]) == json.dumps(old["items"])
    assert made[0].command == ("ppc-swarm robustness paper --set run.dt_max=0.0001 --seeds 2 "
                               "--items 'noise' --workers 2 --out robustness")
    assert (made[0].evaluations, made[0].engine_s, made[0].reference_s) == (1, 60.0, 900.0)
    assert made[1].sentence(2) == ("`ppc-swarm robustness paper --items 'noise'` in 0.5 min "
                                   "on m")
    (tmp_path / "robustness.json").write_text('{"scenario": "paper"')
    with pytest.raises(RunFileError, match="not a robustness study"):
        earlier_study(tmp_path, "paper", {}, 2)


def test_the_command_line_says_every_option_the_study_ran_with():
    import shlex

    from engine.analysis.robustness_folder import command

    line = command("paper", {"run.arm_scheme": "ars443", "run.dt_max": 1e-4}, 2, "out", 2,
                   ["loss"], reference=False)
    words = shlex.split(line)  # as a shell hands it to the CLI: each value as TOML
    assert words[words.index("--set") + 1] == 'run.arm_scheme="ars443"'
    assert "run.dt_max=0.0001" in words and "--no-reference" in words
    assert "--no-reference" not in command("paper", {}, 2, "out", 2)


@pytest.mark.parametrize(("levels", "labelled"), [((7e-4, 1e-3, 1.8e-3, 4.2e-3), True),
                                                   ((1e-4, 1e-3, 1e-1), False)])
def test_a_plot_under_a_decade_labels_the_levels_it_ran(levels, labelled):
    """On a log axis spanning less than a decade matplotlib labels its minor ticks, whose
    labels overlap (3×10⁻³4×10⁻³); such a plot labels the levels run instead."""
    from engine.analysis.robustness import MARGINS, Evaluation, ItemResult
    from engine.analysis.robustness_folder import plot

    evals = [Evaluation(lv, {c: (HOLDS, math.nan) for c in CLAIMS},
                        dict.fromkeys(MARGINS, 0.1), "", 1.0) for lv in levels]
    result = ItemResult("delay", "comms.delay", "s", evals,
                        {c: (levels[-1], None, True) for c in CLAIMS})
    fig = plot(result, "rad")
    fig.canvas.draw()
    ax = fig.axes[-1]
    minor = [t.get_text() for t in ax.get_xticklabels(minor=True) if t.get_text()]
    major = [t.get_text() for t in ax.get_xticklabels() if t.get_text()]
    if labelled:
        assert major == [f"{lv:g}" for lv in levels] and minor == [], (major, minor)
    else:
        assert "0.0001" not in major, major  # matplotlib's own decades, as before
