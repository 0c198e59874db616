"""`ppc-swarm robustness` (engine/analysis/robustness.py): the bisection finds the boundary
of a monotone verdict with few runs, the table says what was found, and the command writes
its folder (and refuses a file it did not write there)."""

from __future__ import annotations

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.analysis.robustness import CLAIMS, bracket, items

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


def test_the_command_writes_its_table_json_and_plots(tmp_path):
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
    # the line that made it is the command, with every key set and the seeds
    made = text.split("Made by `")[1].split("`")[0]
    assert made.startswith("ppc-swarm robustness paper --set run.t_end=0.7 --seeds 1 ")
    assert "--items 'saturation'" in made and made.endswith("--out rob")
    assert (out / "saturation.png").stat().st_size > 1000
    # a file the command did not write is refused, before any compute
    (out / "notes.md").write_text("mine")
    (out / "README.md").unlink()
    (out / ".ppc-swarm-owned.json").unlink()
    proc = run_cli("robustness", "paper", "--items", "saturation", "--t-end", "0.7",
                   "--out", str(out), "--quiet")
    assert proc.returncode != 0 and "was not written by ppc-swarm" in proc.stderr
    assert (out / "notes.md").read_text() == "mine"


@pytest.mark.parametrize("args", [["--items", "telepathy"], ["--seeds", "0"]])
def test_bad_options_are_refused_in_one_line(tmp_path, args):
    proc = run_cli("robustness", "paper", "--out", str(tmp_path / "r"), *args)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1


def test_the_parsers_item_names_are_the_studys():
    from engine.analysis.robustness import ITEM_NAMES
    from engine.cli import ROBUSTNESS_ITEMS

    assert ROBUSTNESS_ITEMS == ITEM_NAMES


def test_the_references_confirmation_is_the_same_for_any_number_of_workers():
    # two ends of a saturation bracket on the reference (0.7 s, where 68 N·m stops at
    # 0.69 s and 100 N·m holds) and an item with no failing claim, run inline and in two
    # spawned processes: the same verdicts, failures and levels
    from engine.analysis.robustness import ItemResult, confirm_all

    grid = items(1e-4)
    sat, noise = grid["saturation"], grid["noise"]
    held, failed = sat.levels[6], sat.levels[7]
    assert (round(held), round(failed)) == (100, 68)
    base = {"run.t_end": 0.7, "run.sample_dt": 0.1}

    def pairs():
        return [(sat, ItemResult(sat.name, sat.key, sat.unit, [],
                                 dict.fromkeys(CLAIMS, (held, failed, True)))),
                (noise, ItemResult(noise.name, noise.key, noise.unit, [],
                                   dict.fromkeys(CLAIMS, (1.0, None, True))))]

    outcomes = []
    for workers in (1, 2):
        runs = pairs()
        confirm_all("paper", base, runs, workers=workers)
        outcomes.append([r.confirmed for _i, r in runs])
    for (sat_conf, noise_conf) in outcomes:
        assert noise_conf == {}
        assert sat_conf["claim"] == "5.1 generator funnel"
        assert sat_conf["holds"]["agrees"] and sat_conf["fails"]["agrees"]
        assert "t = 0.688" in sat_conf["fails"]["failure"]  # where the funnel is left
        for end in ("holds", "fails"):
            del sat_conf[end]["wall_s"]
    assert outcomes[0] == outcomes[1]
