"""Smoke tests of the benchmark scripts at tiny sizes (they must keep running)."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from scaling import graphs, io
from scaling.common import ROOT

from .conftest import run_cli


def test_graph_benchmark_rows_and_tables(tmp_path):
    row = graphs.measure("sheet", 60, "shuffled", rank_limit=1000, pyrigi=False,
                         pyrigi_inf_max=0)
    assert row["l"] == 117 and row["laman"] is True and row["peel_certified"] is True
    assert row["rank_rigid"] is True and 0 < row["conditioning"] < 1
    assert row["max_degree"] <= 7 and row["construct_s"] >= 0
    assert graphs._write([row], [], tmp_path) == 0
    assert "| sheet | shuffled | 60 |" in (tmp_path / "graphs.md").read_text()


def test_graph_benchmark_in_space_beside_pyrigi(tmp_path):
    """A 3-D family's row: the construction's and the peel's verdicts, the rank, and PyRigi's
    two checks in dimension 3 on the same shuffled framework, all agreeing."""
    import pytest

    pytest.importorskip("pyrigi")
    row = graphs.measure("random3d", 8, "shuffled", rank_limit=1000, pyrigi=True,
                         pyrigi_inf_max=8, pyrigi_min3_max=8)
    assert row["l"] == 3 * 8 - 6 and "laman" not in row  # no pebble game in space
    assert row["construction_certifies"] and row["peel_certified"] and row["rank_rigid"]
    assert row["pyrigi_min_rigid"] is True and row["pyrigi_inf_rigid"] is True
    assert graphs._write([row], [row], tmp_path) == 0
    md = (tmp_path / "graphs.md").read_text()
    assert "| random3d | shuffled | 8 |" in md and "| random3d | 8 |" in md
    assert md.rstrip().endswith("| True |")  # the PyRigi table's last column: they agree


def test_io_benchmark_writes_its_tables(tmp_path):
    assert io.main(["--sizes", "300", "--frames", "2", "--out", str(tmp_path)]) == 0
    rows = json.loads((tmp_path / "io.json").read_text())
    assert [r["compression"] for r in rows] == ["none", "lzf", "gzip"]
    assert all(r["MB_per_s"] > 0 and r["file_MB"] > 0 for r in rows)
    assert "| 300 |" in (tmp_path / "io.md").read_text()


def test_throughput_benchmark_at_tiny_sizes(tmp_path):
    import h5py

    from scaling import throughput

    args = ["--sizes", "4", "100", "--families", "strip", "--repeats", "1",
            "--baseline-budget", "0.5", "--reference-span", "0.2", "--precisions", "f64",
            "--threads", "2", "--bandwidth-mb", "8", "--out", str(tmp_path)]
    assert throughput.main(args) == 0  # 2 threads: the time-to-solution table's rows
    md = (tmp_path / "throughput.md").read_text()
    assert "| paper | 4 |" in md and "| strip | 100 |" in md and "Errors" not in md
    assert "reference / engine wall" in md and "Taichi triad" in md
    with h5py.File(tmp_path / "throughput.h5") as f:
        kinds = [k.decode() for k in f["rows/kind"][()]]
        subs = [int(s) for k, s in zip(kinds, f["rows/sub"][()], strict=True) if k == "engine"]
        assert "machine" in f.attrs
    # each size at one substep, then at the other counts its 20 s schedule uses
    assert kinds.count("engine") == 4 and subs == [1, 2, 1, 2] and kinds.count("baseline") == 2
    assert {"init", "bandwidth", "span_engine", "span_reference"} <= set(kinds)
    assert (tmp_path / "throughput.png").stat().st_size > 10_000
    # one process per IR-pass setting; each times the sizes whose 20-s run chooses it (both
    # sizes here: the basic passes), and the start-up table lists only the one that did
    saved = json.loads((tmp_path / "throughput.json").read_text())
    inits = [r for r in saved["rows"] if r["kind"] == "init"]
    assert [r["advanced_optimization"] for r in inits] == [False, True]
    assert all(r["advanced_optimization"] is False for r in saved["rows"]
               if r["kind"] == "engine")
    assert "| f64 | 2 | basic | 4, 100 |" in md and "| advanced |" not in md
    # a pass without peers (--no-peers) says they were not measured, not "nan"
    saved["rows"] = [r for r in saved["rows"] if r["kind"] != "peer"]
    (tmp_path / "throughput.json").write_text(json.dumps(saved))
    assert throughput.main([*args, "--table-only"]) == 0
    solution = (tmp_path / "throughput.md").read_text().split("## Time to solution")[1]
    strip = next(line for line in solution.splitlines() if line.startswith("| strip | 100 |"))
    assert "nan" not in strip and strip.count("| – |") >= 3


def test_the_throughput_rows_take_the_ir_passes_of_their_own_20s_run():
    """The sheet's 20-s run (6·10⁴ Module II steps) takes Taichi's basic passes at
    n = 10⁴ and the advanced ones from n ≈ 1.7·10⁴ (`choose_optimization`), whatever the
    benchmark's fixed step; a process on the other passes builds it but does not time it."""
    from engine.taichi_runtime import ensure_runtime
    from scaling.throughput import TimedRun, advanced_20s, family_problem, schedule_20s

    small, large = family_problem("sheet", 10_000), family_problem("sheet", 20_000)
    assert sum(schedule_20s(small)["arm_steps_20s"].values()) == 60_000
    assert (advanced_20s(small), advanced_20s(large)) == (False, True)
    own = ensure_runtime("f64", 0).advanced_optimization
    other = TimedRun("sheet", 20_000 if not own else 10_000, "f64", 0, only_own_passes=True)
    assert other.skipped and not hasattr(other, "run")


def test_imperfection_cost_pairs_interleave_their_blocks(tmp_path):
    """scaling.imperfect's cost rows: each item beside its own 'off' run, the ratio the
    median over interleaved blocks (not two runs timed one after the other)."""
    import json

    from scaling import imperfect

    args = ["--n", "40", "--repeats", "3", "--skip-agreement", "--only", "saturation",
            "--out", str(tmp_path)]
    assert imperfect.main(args) == 0
    rows = json.loads((tmp_path / "cost.json").read_text())
    assert [(r["item"], r["pair"]) for r in rows] == [("off", "saturation"),
                                                      ("saturation", "saturation")]
    assert all(r["ok"] and r["repeats"] == 3 for r in rows)
    assert 0.2 < rows[1]["paired_ratio"] < 5.0
    md = (tmp_path / "cost.md").read_text()
    assert "ratio (interleaved)" in md and f"| saturation | {rows[1]['median_ns']:.1f} |" in md


def test_rounds_of_the_throughput_processes_keep_each_measurements_median_round(tmp_path):
    """scaling.throughput --rounds: per measurement the median round's row (the lower middle
    for an even count) with every round's time; untimed rows from the first round, every
    round's errors; the table says how far the rounds differed."""
    from scaling.throughput import main, merge_rounds, rounds_note

    def eng(ns: float, n: int = 100, sub: int = 1) -> dict:
        return {"kind": "engine", "family": "strip", "n": n, "precision": "f64", "threads": 2,
                "sub": sub, "median_ns": ns, "tag": ns}

    def numba(ns: float) -> dict:
        return {"kind": "peer", "peer": "numba", "family": "strip", "n": 100, "median_ns": ns}

    init = {"kind": "init", "precision": "f64", "threads": 2, "import_init_s": 1.0,
            "advanced_optimization": False}
    other = {**init, "advanced_optimization": True}  # a round's second engine process
    rounds = [[init, other, eng(300), eng(200, sub=2), numba(900),
               {"kind": "error", "error": "a"}],
              [{**init, "import_init_s": 2.0}, other, eng(100), eng(250, sub=2), numba(700)],
              [init, other, eng(200), eng(150, sub=2), numba(800),
               {"kind": "error", "error": "b"}]]
    rows = merge_rounds(rounds)
    assert [r["advanced_optimization"] for r in rows if r["kind"] == "init"] == [False, True]
    by = {(r["kind"], r.get("sub"), r.get("peer")): r for r in rows
          if r["kind"] != "error" and not r.get("advanced_optimization")}
    assert by["engine", 1, None]["tag"] == 200 and by["engine", 1, None]["round_ns"] == [
        300, 100, 200]
    assert by["engine", 2, None]["median_ns"] == 200 and by["peer", None, "numba"][
        "median_ns"] == 800
    assert by["init", None, None]["import_init_s"] == 1.0 and "round_ns" not in by[
        "init", None, None]
    assert [r["error"] for r in rows if r["kind"] == "error"] == ["a", "b"]
    two = merge_rounds([rounds[0], rounds[1]])
    assert next(r for r in two if r["kind"] == "engine")["median_ns"] == 100  # lower middle
    assert "ran 3 times" in rounds_note(rows) and "up to 3.00×" in rounds_note(rows)
    assert rounds_note(merge_rounds(rounds[:1])) == ""
    with pytest.raises(SystemExit) as refused:  # refused by argparse, before any compute
        main(["--rounds", "0", "--out", str(tmp_path)])
    assert refused.value.code == 2


def test_cost_exponent_fit():
    from scaling.throughput import fit_exponent

    rows = [{"kind": "engine", "family": "f", "precision": "f64", "threads": 2, "n": n,
             "median_ns": 300.0 * n**0.1} for n in (10_000, 100_000, 1_000_000)]
    assert abs(fit_exponent(rows, "f") - 1.1) < 1e-9
    assert fit_exponent(rows[:1], "f") != fit_exponent(rows[:1], "f")  # NaN: one point


def test_convergence_script_at_a_tiny_size(tmp_path):
    import h5py

    from scaling import convergence

    assert convergence.main(["--families", "sheet", "--sizes", "30", "--t-end", "0.3",
                             "--out", str(tmp_path)]) == 0
    md = (tmp_path / "convergence.md").read_text()
    assert "| sheet | 30 |" in md and "complete" in md
    with h5py.File(tmp_path / "convergence.h5") as f:
        assert f["series/sheet/30/t"].shape[0] == 7  # samples every 0.05 s
        assert 0 < f["rows/conditioning"][0] < 1
    # --merge keeps the rows it does not redo (and their series), in family order
    assert convergence.main(["--families", "strip", "--sizes", "30", "--t-end", "0.3",
                             "--merge", "--out", str(tmp_path)]) == 0
    md = (tmp_path / "convergence.md").read_text()
    assert md.index("| strip | 30 |") < md.index("| sheet | 30 |")
    with h5py.File(tmp_path / "convergence.h5") as f:
        assert f["series/sheet/30/t"].shape[0] == f["series/strip/30/t"].shape[0] == 7
        assert [s.decode() for s in f["rows/family"][()]] == ["strip", "sheet"]


def test_time_to_solution_benchmark_at_a_short_horizon(tmp_path):
    from scaling import timetosolution

    timetosolution.main(["--t-end", "0.2", "--quick", "--families", "random", "--family-n",
                         "30", "--out", str(tmp_path)])
    md = (tmp_path / "timetosolution.md").read_text()
    assert "| cascade rk4 own step (default) |" in md and "| reference DOP853" in md
    assert "| random | 30 |" in md
    import json

    rows = json.loads((tmp_path / "timetosolution.json").read_text())["rows"]
    assert all(r["ok"] for r in rows)
    assert all(r["err_xhat"] < 1e-6 for r in rows if "err_xhat" in r)
    (fam,) = json.loads((tmp_path / "timetosolution.json").read_text())["families"]
    assert fam["engine_ok"] and fam["peer_ok"] and fam["engine_err_q"] < 1e-6


def test_accuracy_benchmark_at_a_short_horizon(tmp_path):
    import json

    from scaling import accuracy

    accuracy.main(["--t-end", "0.3", "--rtols", "1e-3", "1e-6", "--schemes", "rk4",
                   "--families", "sheet", "--family-n", "30", "--tts-n", "40",
                   "--tts-rtols", "1e-3", "--out", str(tmp_path)])
    data = json.loads((tmp_path / "accuracy.json").read_text())
    assert [r["engine_rtol"] for r in data["paper"]] == [0.0, 1e-3, 1e-6]
    truth = data["truth"]  # the paper's rows are measured against LSODA far tighter ...
    assert (truth["method"], truth["rtol"], truth["atol"]) == ("LSODA", 1e-12, 1e-14)
    default = truth["default"]  # ... and the default reference is measured against it too
    assert (default["method"], default["rtol"]) == ("DOP853", 1e-10)
    assert 0 < default["err_xhat"] < 1e-7
    assert all(r["ok"] and r["meets"] and r["verdicts_unchanged"] for r in data["paper"])
    assert all(r["ok"] and r["meets"] for r in data["families"])
    assert [r["case"] for r in data["tts"]] == ["sheet", "sheet"] and data["tts"][0]["n"] == 40
    md = (tmp_path / "accuracy.md").read_text()
    assert "### Module II by rk4" in md and "### sheet, n = 30, Module II by rk4" in md
    assert "Truth: scipy LSODA, rtol 1e-12, atol 1e-14" in md
    assert "The reference at its defaults (scipy DOP853, rtol 1e-10, atol 1e-12" in md
    assert (tmp_path / "accuracy.png").stat().st_size > 0
    assert "made with earlier caps" not in md
    today = time.strftime("%Y-%m-%d")
    assert md.count(f"Rows run {today}.") == 3 and "undated" not in md  # paper, family, tts
    # a second run merged in: another scheme on the family only, the rest kept; a kept row
    # whose steps are not today's schedule's (here: tampered) is marked as made before, and
    # one without its date is said to be undated
    data["tts"][1]["steps"] += 1
    del data["tts"][0]["made"]
    del data["families"][0]["truth_dt"]  # a row from before yardsticks were recorded
    (tmp_path / "accuracy.json").write_text(json.dumps(data))
    accuracy.main(["--t-end", "0.3", "--rtols", "1e-3", "--parts", "families",
                   "--family-schemes", "ars443", "--families", "sheet", "--family-n", "30",
                   "--merge", "--out", str(tmp_path)])
    again = json.loads((tmp_path / "accuracy.json").read_text())
    assert again["paper"] == data["paper"] and again["tts"] == data["tts"]
    assert again["truth"] == data["truth"]
    assert [(r["arm_scheme"], r["engine_rtol"]) for r in again["families"]] == [
        ("rk4", 0.0), ("rk4", 1e-3), ("rk4", 1e-6), ("ars443", 1e-3)]
    md = (tmp_path / "accuracy.md").read_text()
    assert "### sheet, n = 30, Module II by ars443 (against RK4 at 1.25e-05 s)" in md
    assert "### sheet, n = 30, Module II by rk4 (against RK4 at 5e-05, 1.25e-05 s)" in md
    stale = [line for line in md.splitlines() if "made with earlier caps" in line]
    assert len(stale) == 1 and "| 1e-03 |" in stale[0], stale
    assert f"Rows run undated (before dates were recorded); {today}." in md


def test_control_period_and_rechunk_benchmarks_at_tiny_sizes(tmp_path):
    from scaling import digital, rechunk

    assert digital.main(["--cases", "paper", "--t-end", "0.5", "--resolution", "1e-4",
                         "--max-period", "0.02", "--out", str(tmp_path)]) == 0
    rows = json.loads((tmp_path / "digital.json").read_text())["rows"]
    assert rows[0]["case"] == "paper" and 0 < rows[0]["holds_s"] < rows[0]["fails_s"]
    assert "| paper | 4 |" in (tmp_path / "digital.md").read_text()
    assert rechunk.main(["--n", "200", "--t-end", "0.05", "--sample-dt", "0.01",
                         "--agents", "3", "--out", str(tmp_path)]) == 0
    info = json.loads((tmp_path / "rechunk.json").read_text())
    assert [r["file"] for r in info["rows"]] == ["as written", "re-chunked by agent"]
    assert info["rows"][1]["chunks"][0] == 6  # all 6 samples in one chunk


def _benchmark(module: str, *args: str) -> None:
    """``python -m scaling.MODULE ARGS`` in its own process: a benchmark that fixes its
    thread count cannot share this process's Taichi runtime, started with all cores."""
    run_cli(*args, check=True, cwd=ROOT, module=f"scaling.{module}")


def test_step_overhead_benchmark_fits_its_sizes(tmp_path, monkeypatch):
    """scaling.overhead: one row per size, each kernel timed, and the fit recovers a line;
    scenario keys reach every run and name the files (the measurement replaced by the
    first run's rows: the keys' plumbing, not a second minute of compiles)."""
    from scaling import overhead

    args = ["--sizes", "1600", "2400", "--repeats", "1", "--fit-below", "2400",
            "--out", str(tmp_path)]
    _benchmark("overhead", *args)
    saved = json.loads((tmp_path / "overhead.json").read_text())
    assert [r["n"] for r in saved["rows"]] == [1600, 2400]
    assert all(r["serial_ns_per_agent_step"] > 0 and r["unrolled_ns_per_agent_step"] > 0
               for r in saved["rows"])
    assert {"fixed_us", "unrolled_fixed_us"} <= saved.keys()
    md = (tmp_path / "overhead.md").read_text()
    from engine.executors.taichi.executor import STEPS_PER_LAUNCH

    assert "| 2400 |" in md and f"{STEPS_PER_LAUNCH} steps per launch (`steps_parallel`" in md
    # the line that made it names every option the numbers depend on
    assert ("Made by `python -m scaling.overhead --family sheet --sizes 1600 2400 --repeats 1 "
            "--fit-below 2400`") in md
    # scenario keys for every run, and the files named for them
    asked, first_rows = [], saved["rows"]

    def measure(*how):
        asked.append(how)
        return first_rows

    monkeypatch.setattr(overhead, "measure", measure)
    sets = ['arms.model="point_mass"', "arms.theta=[[1.0]]"]
    assert overhead.main([*args[:5], "--fit-below", "2400", "--set", sets[0], "--set", sets[1],
                          "--name", "overhead_pm", "--out", str(tmp_path)]) == 0
    assert asked == [("sheet", [1600, 2400], 1, {"arms.model": "point_mass",
                                                  "arms.theta": [[1.0]]}, False)]
    saved = json.loads((tmp_path / "overhead_pm.json").read_text())
    assert saved["keys"] == {"arms.model": "point_mass", "arms.theta": [[1.0]]}
    md = (tmp_path / "overhead_pm.md").read_text()
    assert ("Made by `python -m scaling.overhead --family sheet --set 'arms.model=\"point_mass\"' "
            "--set 'arms.theta=[[1.0]]' --sizes 1600 2400 --repeats 1 --fit-below 2400 "
            "--name overhead_pm`") in md
    rows = [{"n": n, "us_per_step": 700.0 + 0.3 * n} for n in (1000, 2000, 4000)]
    assert np.allclose(overhead.fit(rows, 4000), (700.0, 300.0))
    with pytest.raises(ValueError, match="fewer than two sizes"):
        overhead.fit(rows, 1500)
    with pytest.raises(SystemExit) as refused:  # refused by argparse, before any compute
        overhead.main(["--sizes", "1600", "3200", "--fit-below", "2000", "--out", str(tmp_path)])
    assert refused.value.code == 2


def test_compile_benchmark_compares_both_settings_cold_and_warm_with_the_same_bits(tmp_path):
    """scaling.compile: per setting a cold and a warm process on one fresh cache, the same
    bits for both (the engine chooses between them by the run's length), and the step at
    scale timed per setting; a process keeps the setting its first run chose."""
    from engine.executors.taichi.executor import ADVANCED_FROM_AGENT_STEPS, choose_optimization
    from engine.taichi_runtime import ensure_runtime
    from scaling import compile as bench

    assert bench.main(["--cases", "paper-parallel", "--repeats", "1", "--step-sizes",
                       "--out", str(tmp_path)]) == 0
    saved = json.loads((tmp_path / "compile.json").read_text())
    rows = saved["rows"]
    assert [(r["advanced_optimization"], r["cache"]) for r in rows] == [
        (False, "cold"), (False, "warm"), (True, "cold"), (True, "warm")]
    assert all(r["mode"] == "parallel" and r["n"] == 4 and r["compile_s"] > 0 for r in rows)
    (summ,) = saved["summary"]
    assert summ["same_bits"], [r["digest"] for r in rows]
    assert saved["steps"] == [] and saved["step_rows"] == []
    md = (tmp_path / "compile.md").read_text()
    assert ("Made by `python -m scaling.compile --cases paper-parallel --repeats 1 "
            "--step-sizes --blocks 7`") in md
    assert "| paper-parallel | 4 | parallel |" in md and "| yes |" in md
    assert "The step at scale" not in md
    # the step at scale in one process per setting (n = 100: the serial kernel)
    timed = [{**bench.time_steps(100, False, 2, threads=0), "advanced_optimization": False}]
    assert timed[0]["mode"] == "serial" and len(timed[0]["blocks"]) == 2
    timed.append({**timed[0], "advanced_optimization": True, "median_ns": 2 * timed[0][
        "median_ns"]})
    (step,) = bench.step_summary(timed, [100])
    assert step["n"] == 100 and step["step_ratio"] == 2.0
    assert "| 100 | serial |" in bench.table(saved["summary"], [step], "m", "c", 1, 2)
    for bad in (["--repeats", "0"], ["--blocks", "0"], ["--step-sizes", "4"]):
        with pytest.raises(SystemExit) as refused:  # refused by argparse, before any compute
            bench.main([*bad, "--out", str(tmp_path)])
        assert refused.value.code == 2
    # the rule: n × Module II's steps against the threshold
    for steps, advanced in ((ADVANCED_FROM_AGENT_STEPS // 1000 - 1, False),
                            (ADVANCED_FROM_AGENT_STEPS // 1000, True)):
        assert choose_optimization(1000, steps) is advanced
    # a process keeps the setting its first run chose: a later request for the other one
    # gets it, with no error
    first = ensure_runtime("f64", 0)
    again = ensure_runtime("f64", 0, advanced_optimization=not first.advanced_optimization)
    assert again.advanced_optimization is first.advanced_optimization
    # as Taichi was asked: the setting, and an offline cache that keeps the suite's kernels
    from taichi.lang import impl

    from engine.taichi_runtime import OFFLINE_CACHE_BYTES

    cfg = impl.current_cfg()
    assert cfg.advanced_optimization is first.advanced_optimization
    assert cfg.offline_cache_max_size_of_files == OFFLINE_CACHE_BYTES >= 2**30


def test_paper3d_measures_both_executors_against_a_truth(tmp_path):
    """`scaling.paper3d` over 0.05 s with a tighter reference given as the truth: each
    engine row's distance from the truth lies within the triangle of its distance from the
    reference and the reference's own (no column read from the wrong run), and a truth over
    another horizon is refused before anything runs."""
    from engine import build_problem, load_scenario
    from engine.runner import simulate
    from scaling import paper3d

    truth = tmp_path / "tight.h5"
    tight = {"run.t_end": 0.05, "run.rtol": 1e-12, "run.atol": 1e-14}
    assert simulate(build_problem(load_scenario("paper3d", tight)), "reference", out=truth).ok
    out = tmp_path / "out"
    with pytest.raises(SystemExit, match=r"a run over 0\.05 s, not 0\.1 s"):
        paper3d.main(["--t-end", "0.1", "--truth", str(truth), "--out", str(out)])
    assert not (out / "runs" / "reference.h5").exists()
    assert paper3d.main(["--t-end", "0.05", "--steps", "1e-4", "--truth", str(truth),
                         "--out", str(out)]) == 0
    rec = json.loads((out / "agreement.json").read_text())
    assert rec["truth_solver"] == "scipy DOP853, rtol 1e-12, atol 1e-14"
    assert rec["reference_solver"] == "scipy DOP853, rtol 1e-10, atol 1e-12"
    own = rec["reference_against_truth"]
    assert 0 < own["xhat"] < 1e-6
    own_step = build_problem(load_scenario("paper3d")).run.dt_max  # always run beside
    assert [r["dt_max"] for r in rec["rows"]] == [1e-4, own_step]
    for row in rec["rows"]:
        for k in ("phi", "q", "xhat"):
            assert row["truth"][k] <= row[k] + own[k] + 1e-15
            assert row[k] <= row["truth"][k] + own[k] + 1e-15
    assert any(r["truth"][k] != r[k] for r in rec["rows"] for k in ("q", "xhat"))
    text = (out / "README.md").read_text()
    assert "| the reference |" in text and "x̂ from the truth" in text
    assert "over the 6 samples" in text and (out / "runs" / "truth.h5").exists()


def test_plants_measures_the_tolerance_against_a_truth_in_the_plane_and_in_space(tmp_path):
    """`scaling.plants` over 0.05 s: point masses in the plane (truth made) and in space
    (truth given), each row's error the largest relative one of φ, q and x̂ and falling with
    the tolerance; a truth over another horizon and a malformed ``--truth`` are refused
    before any engine run; ``--merge`` keeps the rows it does not replace."""
    from engine import build_problem, load_scenario
    from engine.executors.accuracy import TRUTH
    from engine.runner import simulate
    from scaling import plants

    truth = {name: np.arange(1.0, 7.0).reshape(1, 2, 3) for name in plants.SERIES}
    got = {name: a.copy() for name, a in truth.items()}
    got["q"][0, 1, 2] += 0.6  # 10 % of |truth|'s largest, 6
    assert plants.relative(got, truth) == {"err_phi": 0.0, "err_q": pytest.approx(0.1),
                                           "err_xhat": 0.0, "err": pytest.approx(0.1)}
    given = tmp_path / "space.h5"
    prob = build_problem(load_scenario("lattice3d_point_mass", {
        **plants.CASES["lattice3d_point_mass"][1], **TRUTH, "run.t_end": 0.05}))
    assert simulate(prob, "reference", out=given).ok
    out = tmp_path / "out"
    with pytest.raises(SystemExit, match=r"a run over 0\.05 s, not 0\.1 s"):
        plants.main(["--cases", "lattice3d_point_mass", "--t-end", "0.1", "--truth",
                     f"lattice3d_point_mass={given}", "--out", str(out)])
    with pytest.raises(SystemExit):
        plants.main(["--truth", f"nowhere={given}", "--out", str(out)])
    assert not out.exists()
    assert plants.main(["--cases", "paper_point_mass", "lattice3d_point_mass", "--t-end",
                        "0.05", "--rtols", "1e-3", "1e-6", "--truth",
                        f"lattice3d_point_mass={given}", "--out", str(out)]) == 0
    rows = json.loads((out / "plants.json").read_text())
    assert [(r["case"], r["d"], r["engine_rtol"]) for r in rows] == [
        ("paper_point_mass", 2, 1e-3), ("paper_point_mass", 2, 1e-6),
        ("lattice3d_point_mass", 3, 1e-3), ("lattice3d_point_mass", 3, 1e-6)]
    for loose, tight in (rows[:2], rows[2:]):
        assert loose["meets"] and tight["meets"] and 0 < tight["err"] < loose["err"]
        assert loose["err"] == max(loose[f"err_{k}"] for k in ("phi", "q", "xhat"))
    assert rows[2]["truth"]["file"] == str(given) and "wall_s" in rows[0]["truth"]
    kept = out / "plants" / "paper_point_mass-truth.h5"  # a made truth is kept, to give again
    assert rows[0]["truth"]["file"] == str(kept) and kept.exists()
    assert plants.main(["--cases", "paper_point_mass", "--t-end", "0.05", "--rtols", "1e-3",
                        "--truth", f"paper_point_mass={kept}", "--out", str(tmp_path / "again")
                        ]) == 0
    again = json.loads((tmp_path / "again" / "plants.json").read_text())[0]
    assert again["err"] == rows[0]["err"] and "wall_s" not in again["truth"]
    text = (out / "plants.md").read_text()
    assert "| lattice3d_point_mass | point_mass | 3 | 12 | 0.05 |" in text
    assert plants.main(["--cases", "paper_point_mass", "--t-end", "0.05", "--rtols", "1e-3",
                        "--merge", "--out", str(out)]) == 0
    assert len(json.loads((out / "plants.json").read_text())) == 4
