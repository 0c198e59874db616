"""The sweep runner, locally and on a local Dask cluster."""

from __future__ import annotations

import json

import pytest

from engine.analysis.sweep import SweepSpec, load_sweep, run_sweep, validate
from engine.errors import ScenarioError

from .conftest import run_cli

SWEEP = SweepSpec("strip", grid={"graph.n": (6, 10), "generator.gain": (0.1, 0.2)},
                 fixed={"run.t_end": 0.2, "run.sample_dt": 0.05, "run.threads": 1},
                 name="t")


def _key(rows):
    return [(r["variant"], r["status"], r["n"], r["formation_error_final"], r["tau_peak"])
            for r in rows]


def test_local_then_dask_give_the_same_rows(tmp_path):
    local = run_sweep(SWEEP, tmp_path / "local", workers=2)
    assert [r["variant"] for r in local] == [0, 1, 2, 3]
    assert [r["n"] for r in local] == [6, 6, 10, 10]
    assert all(r["status"] == "complete" for r in local)
    assert len({r["formation_error_final"] for r in local}) == 4  # the grid changes the runs
    assert len(list((tmp_path / "local").glob("t-*.h5"))) == 4
    md = (tmp_path / "local" / "summary.md").read_text()
    assert md.count("| complete |") == 4 and "generator.gain" in md
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        remote = run_sweep(SWEEP, tmp_path / "dask", scheduler=cluster.scheduler_address)
    # deterministic engine: the same variants give the same numbers wherever they ran
    assert _key(remote) == _key(local)


def test_rerun_skips_finished_variants(tmp_path):
    spec = SweepSpec("paper", grid={"generator.gain": (0.2, 0.3)},
                     fixed={"run.t_end": 0.1, "run.sample_dt": 0.05}, name="p")
    first = run_sweep(spec, tmp_path)
    log = (tmp_path / "summary.jsonl").read_text().splitlines()
    assert len(log) == 2
    seen = []
    again = run_sweep(spec, tmp_path, progress=lambda *a: seen.append(a))
    assert seen == [] and _key(again) == _key(first)
    # a deleted file is run again
    (tmp_path / "p-0001.h5").unlink()
    run_sweep(spec, tmp_path, progress=lambda *a: seen.append(a))
    assert len(seen) == 1 and seen[0][2]["variant"] == 1


def test_bad_variants_are_refused_before_compute(tmp_path):
    with pytest.raises(ScenarioError, match=r"variant 1 \(generator.gain=-1\)"):
        validate(SweepSpec("paper", grid={"generator.gain": (0.2, -1)}))
    with pytest.raises(ScenarioError, match=r"generator\.gian"):
        validate(SweepSpec("paper", grid={"generator.gian": (0.2,)}))
    # a cross-field check of the problem (not of the scenario alone), in every variant
    with pytest.raises(ScenarioError, match=r"variant 0 \(run.t_end=0.005\): run.sample_dt"):
        validate(SweepSpec("paper", grid={"run.t_end": (0.005, 1.0)}))
    # an executor's own check (a fixed step past the engine's stability bound)
    with pytest.raises(ScenarioError, match=r"variant 1 .*run.dt"):
        validate(SweepSpec("paper", grid={"run.dt": (1e-4, 0.01)},
                           fixed={"run.step_policy": "fixed"}))
    bad = tmp_path / "s.toml"
    bad.write_text('scenario = "paper"\ngird = {}\n')
    with pytest.raises(ScenarioError, match=r"sweep\.gird"):
        load_sweep(bad)
    bad.write_text('scenario = "paper"\n[grid]\n"run.seed" = 3\n')
    with pytest.raises(ScenarioError, match="non-empty list"):
        load_sweep(bad)
    assert not list(tmp_path.glob("*.h5"))


def test_sweep_cli_with_a_file_and_a_stopping_variant(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('name = "c"\nscenario = "paper"\n[grid]\n"controller.k" = [5.0, 0.05]\n'
                    '[set]\n"run.t_end" = 0.1\n"run.sample_dt" = 0.05\n'
                    '"controller.decay" = 10.0\n')
    proc = run_cli("sweep", str(spec), "--out", str(tmp_path / "o"), check=True)
    assert "[2/2]" in proc.stdout
    rows = [json.loads(x) for x in (tmp_path / "o" / "summary.jsonl").read_text().splitlines()]
    status = {r["variant"]: r["status"] for r in rows}
    assert status[0] == "complete" and status[1].startswith("failed: tracking funnel")
    proc = run_cli("sweep", "--scenario", "paper", "--grid", "graph.nope=[1]", "--out",
                   str(tmp_path / "x"))
    assert proc.returncode == 2 and "graph.nope" in proc.stderr


def test_sigterm_stops_the_variants_records_them_and_the_same_command_continues(tmp_path):
    """SIGTERM to a local sweep: its running variant stops at a sample (checkpointed) and
    is not orphaned, the summary says interrupted, the exit status is 143 with one line,
    and the same command then finishes the sweep."""
    import signal

    from engine.io.lock import is_live
    from scaling.faults import engine, finish, wait_for_samples

    argv = ["sweep", "--scenario", "strip", "--grid", "graph.n=[3000, 3001]", "--set",
            "run.t_end=3", "--set", "record.checkpoint_every=0.5", "--set", "run.threads=1",
            "--name", "s", "--out", str(tmp_path), "--quiet"]
    proc = engine(*argv)
    first = tmp_path / "s-0000.h5"
    wait_for_samples(first, 2, proc)  # the first variant is running (not a sleep)
    proc.send_signal(signal.SIGTERM)
    code, err = finish(proc)
    lines = [ln for ln in err.splitlines() if ln.startswith("ppc-swarm")]
    assert code == 143 and len(lines) == 1 and "sweep interrupted by SIGTERM" in lines[0], err
    assert not is_live(first)  # the variant's process ended with the sweep
    md = (tmp_path / "summary.md").read_text()
    assert "interrupted" in md
    code, err = finish(engine(*argv))
    assert code == 0, err
    assert (tmp_path / "summary.md").read_text().count("| complete |") == 2
