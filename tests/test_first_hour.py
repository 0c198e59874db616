"""What a new user meets in the first hour: each thing a user tried and was misled by, fixed
and kept fixed (verdicts beside numbers, one word for a step, a scenario file of one's own,
the rows a large graph check skips, figures that show what they claim)."""

from __future__ import annotations

import dataclasses
import re
import tomllib

import numpy as np
import pytest

from engine.cli import main
from engine.config import load_scenario, scenario_from_dict
from engine.config.schema import SECTIONS

from .conftest import paper_problem, run_cli


def _claim_rows(out: str) -> dict[str, str]:
    """The claims table's rows of `run`'s output: label → the whole line."""
    rows = {}
    for line in out.splitlines():
        cells = re.split(r"\s{2,}", line.strip())
        if cells[0] in {"5.1", "5.2", "5.2*", "5.3", "5.4", "5.5", "5.6"}:
            rows[cells[1]] = line
    return rows


def test_run_prints_a_verdict_beside_every_number_and_the_true_surface(capsys):
    assert main(["run", "paper", "--t-end", "2", "--quiet"]) == 0
    out = capsys.readouterr().out
    rows = _claim_rows(out)
    assert rows["generator funnel"].rstrip().endswith("holds")
    # the true surface leaves its funnel in the paper's case (docs/model.md §5.3): it is
    # shown, and judged, beside the observer-based one that holds
    assert rows["tracking funnel, true (q)"].rstrip().endswith("does not hold")
    assert rows["tracking funnel, paper's (x̂)"].rstrip().endswith("holds")
    assert "claims: " in out and "5.3 tracking funnel, true (q)" in out.split("claims: ")[1]
    assert "time-grid tick (run.dt) 0.0001 s" in out and "dt = " not in out
    assert "Module I steps of h = " in out and "Module II steps" in out


def test_a_collision_between_non_neighbours_is_said_not_silent(capsys):
    """`paper_folded` folds the square: agents 1 and 3 meet. The run succeeds (exit 0: the
    run did what was asked) and says that the pairwise claim does not hold."""
    assert main(["run", "paper_folded", "--quiet"]) == 0
    out = capsys.readouterr().out
    line = _claim_rows(out)["no collision, all pairs"]
    assert "agents 1-3" in line and line.rstrip().endswith("does not hold")
    assert "5.2* no collision, all pairs" in out.split("claims: ")[1]


def test_validate_says_what_its_columns_mean(capsys):
    assert main(["validate", "paper", "--t-end", "0.5", "--quiet"]) == 0
    out = capsys.readouterr().out
    for term in ("max |diff|:", "scaled err:", "abs tol:", "reported:"):
        assert term in out
    assert "validate: PASS" in out


def test_scenario_new_writes_a_documented_file_that_runs(tmp_path, capsys):
    path = tmp_path / "mine.toml"
    assert main(["scenario", "new", str(path), "--from", "paper", "--set", "run.t_end=1"]) == 0
    assert "ppc-swarm run" in capsys.readouterr().out
    text = path.read_text()
    sc = scenario_from_dict(tomllib.loads(text))
    assert sc.name == "mine" and sc.description == "" and sc.run.t_end == 1.0
    # every key of every section is preceded by its meaning
    lines = text.splitlines()
    for section, cls in SECTIONS.items():
        start = lines.index(f"[{section}]")
        for f in dataclasses.fields(cls):
            at = next(k for k in range(start, len(lines))
                      if lines[k].startswith((f"{f.name} = ", f"# {f.name} = ")))
            block = []
            while lines[at - 1 - len(block)].startswith("# "):
                block.append(lines[at - 1 - len(block)])
            assert len(" ".join(block)) > 6, (section, f.name)
    assert "# explicit graphs: largest relative" in text  # graph.distance_tol, documented
    assert main(["scenario", "new", str(path)]) == 2  # never over an existing file
    assert "exists" in capsys.readouterr().err
    assert main(["scenario", "new", str(tmp_path / "x.txt")]) == 2
    assert main(["run", str(path), "--quiet"]) == 0


def test_an_explicit_graph_needs_no_q0():
    prob = paper_problem({"arms.q0": []})
    offset = load_scenario("paper").arms.q0_offset
    assert np.all(np.abs(prob.initial.q - prob.initial.phi) <= offset)


def test_graph_check_says_when_it_skips_the_rank(capsys):
    assert main(["graph", "check", "strip", "--set", "graph.n=60",
                 "--set", "graph.certify_limit=10"]) == 0
    out = capsys.readouterr().out
    assert "not run: n = 60 > graph.certify_limit = 10" in out


@pytest.fixture(scope="module")
def strip_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("strip") / "strip.h5"
    proc = run_cli("run", "strip", "--set", "graph.n=300", "--t-end", "0.2", "--sample-dt",
                   "0.1", "--out", str(path), "--quiet")
    assert proc.returncode == 0, proc.stderr
    return path


def test_fig2_of_a_long_strip_adds_a_window_at_equal_scale(strip_file):
    pytest.importorskip("matplotlib")
    from engine.analysis import figures
    from engine.io.reader import open_run

    with open_run(strip_file) as run:
        fig = figures.draw(run, only=["fig2_trajectories"])["fig2_trajectories"]
    whole, window = fig.axes
    assert whole.get_title() == "not to scale" and "equal scale" in window.get_title()
    assert window.get_aspect() == 1.0
    x0, x1 = window.get_xlim()
    assert x1 - x0 < 0.1 * np.diff(whole.get_xlim())[0]


def test_fig6_shows_the_surfaces_after_the_funnel_has_shrunk(tmp_path):
    pytest.importorskip("matplotlib")
    from engine.analysis import figures
    from engine.io.reader import open_run
    from engine.runner import simulate

    path = tmp_path / "p.h5"
    simulate(paper_problem({}, t_end=1.0, sample_dt=0.01), "taichi", out=path)
    with open_run(path) as run:
        fig = figures.draw(run, only=["fig6_surfaces"])["fig6_surfaces"]
    for ax in fig.axes:
        assert ax.get_yscale() == "symlog"
