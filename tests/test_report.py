"""Figures from run files, the claims table, the gradient law, `report`."""

from __future__ import annotations

import functools
import json
import re

import numpy as np
import pytest

from engine.analysis import claims, figures
from engine.analysis.compare import compare
from engine.io.paths import OwnedFolder
from engine.io.reader import RunFileError, open_run
from engine.runner import simulate

from .conftest import paper_problem, run_cli

mpl = pytest.importorskip("matplotlib")
from matplotlib.collections import PolyCollection  # noqa: E402


@functools.cache
def _run_file(tmp: str, name: str, backend: str = "taichi", **extra) -> str:
    path = f"{tmp}/{name}.h5"
    simulate(paper_problem(extra, t_end=0.5, sample_dt=0.05), backend, out=path)
    return path


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    tmp = str(tmp_path_factory.mktemp("figs"))
    return {
        "ok": _run_file(tmp, "ok"),
        "ref": _run_file(tmp, "ref", "reference"),
        # a weak controller crosses the tracking funnel at t ≈ 0.023 s
        "failed": _run_file(tmp, "failed", **{"controller.k": 0.05, "controller.decay": 10.0}),
    }


def _lines(ax, style: str = "-") -> list:
    return [ln for ln in ax.get_lines() if ln.get_linestyle() == style]


def test_every_figure_per_agent_lines(files, tmp_path):
    with open_run(files["ok"]) as run:
        figs = figures.draw(run)
    assert list(figs) == list(figures.FIGURES)
    # Fig. 4, 7, 9: two axes (x/y or joint 1/2), one solid line per agent, a legend
    for name in ("fig4_generator_controls", "fig7_joint_velocities", "fig9_torques"):
        axes = figs[name].axes
        assert len(axes) == 2
        for ax in axes:
            assert len(_lines(ax)) == 4
            assert [t.get_text() for t in ax.get_legend().get_texts()] == [
                f"agent {i}" for i in range(4)]
            assert "(" in ax.get_ylabel()  # a unit
        assert axes[-1].get_xlabel() == "time t (s)"
    # Fig. 3: one panel per edge (5 visible), error + both funnel bounds
    visible = [ax for ax in figs["fig3_edge_errors"].axes if ax.get_visible()]
    assert len(visible) == 5
    assert all(len(ax.get_lines()) == 3 for ax in visible)
    # Fig. 5: q solid and φ dashed per agent; Fig. 6: s and ±ϱ per agent
    for ax in figs["fig5_joint_tracking"].axes:
        assert len(_lines(ax)) == 4 and len(_lines(ax, "--")) == 4
    for ax in figs["fig6_surfaces"].axes:
        assert len(_lines(ax)) == 4 and len(_lines(ax, "--")) == 8
    # Fig. 8: 3 states × 2 joints, log scale, 4 agents + the tolerance line
    axes = figs["fig8_observer_errors"].axes
    assert len(axes) == 6 and all(ax.get_yscale() == "log" for ax in axes)
    assert all(len(ax.get_lines()) == 5 for ax in axes)
    # ... whose axes start at the data (x̂_1(0) = q(0) exactly: not drawn), not at 1e-16
    assert all(ax.get_ylim()[0] > 1e-12 for ax in axes)
    # Fig. 2: the formation at t = 0 and at the end, a safety circle per agent at the end,
    # one id label per agent and instant, 5 edges at each instant
    ax = figs["fig2_trajectories"].axes[0]
    assert len(ax.patches) == 4
    labels = sorted(t.get_text() for t in ax.texts if t.get_text().isdigit())
    assert labels == sorted([str(i) for i in range(4)] * 2)
    assert len([ln for ln in _lines(ax, "--") if len(ln.get_xdata()) == 2]) == 5
    # the summary figure: margins, errors and observer errors over all agents
    axes = figs["summary"].axes
    assert len(axes) == 4 and len(axes[3].get_lines()) == 3
    paths = figures.save(figs, tmp_path, ("png", "pdf"))
    assert len(paths) == 18 and all(p.stat().st_size > 5000 for p in paths)


def test_bands_for_many_agents(files):
    with open_run(files["ok"]) as run:
        figs = figures.draw(run, max_lines=2)
    for name in ("fig4_generator_controls", "fig9_torques"):
        for ax in figs[name].axes:
            polys = [c for c in ax.collections if isinstance(c, PolyCollection)]
            assert len(polys) == 2  # min–max and 5–95 %
            assert len(_lines(ax)) == 1  # the median
    ax = figs["fig3_edge_errors"].axes[0]
    assert len([c for c in ax.collections if isinstance(c, PolyCollection)]) == 2
    worst = [t.get_text() for t in ax.get_legend().get_texts() if t.get_text().startswith("edge ")]
    assert len(worst) == figures.WORST_EDGES
    assert "bands over 4 recorded agents" in figs["fig4_generator_controls"]._suptitle.get_text()


def test_stopped_run_is_marked(files):
    with open_run(files["failed"]) as run:
        t_last = run.times[-1]
        assert run.status.startswith("failed")
        figs = figures.draw(run, only=["fig6_surfaces", "fig9_torques"])
    for fig in figs.values():
        assert "failed: tracking funnel" in fig._suptitle.get_text()
        for ax in fig.axes:
            marks = [ln for ln in ax.get_lines() if ln.get_linestyle() == ":"
                     and ln.get_color() == "red"]
            assert len(marks) == 1 and marks[0].get_xdata()[0] == t_last


def test_plot_cli(files, tmp_path):
    out = tmp_path / "figs"
    proc = run_cli("plot", files["ref"], "--out", str(out), check=True)
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [OwnedFolder.MANIFEST, *(f"{n}.png" for n in figures.FIGURES)])  # and nothing partial
    assert proc.stdout.count(".png") == 9
    bad = tmp_path / "x.h5"
    bad.write_bytes(b"not hdf5")
    proc = run_cli("plot", str(bad), "--out", str(out))
    assert proc.returncode == 2 and "error" in proc.stderr
    proc = run_cli("plot", files["ok"], "--out", str(out), "--only", "fig1")
    assert proc.returncode == 2 and "fig1" in proc.stderr and "fig2_trajectories" in proc.stderr


def test_claims_follow_the_metrics():
    base = simulate(paper_problem(t_end=0.5, sample_dt=0.05), "taichi")
    table = claims.evaluate(base.problem, base.metrics, base.failure)
    by = {(c.section, c.statement[:20], c.definition): c for c in table}
    first = {c.section: c for c in reversed(table)}
    assert first["5.1"].verdict == claims.HOLDS
    assert first["5.3"].verdict == claims.HOLDS
    assert f"{base.metrics.tracking_margin:.4g}" in first["5.3"].measured
    # perturbed: a weak controller crosses the tracking funnel; the table changes
    bad = simulate(paper_problem({"controller.k": 0.05, "controller.decay": 10.0}, t_end=0.5,
                                 sample_dt=0.05), "taichi")
    assert bad.failure is not None
    worse = claims.evaluate(bad.problem, bad.metrics, bad.failure)
    changed = {c.section: c for c in reversed(worse)}
    assert changed["5.3"].verdict == claims.FAILS
    assert changed["5.3"].measured != first["5.3"].measured
    assert [c.verdict for c in worse] != [c.verdict for c in table]
    assert "stopped: tracking funnel" in claims.markdown(worse)
    assert len(by) == len(table)


def test_gradient_law_agrees_and_is_not_guarded():
    ov = {"generator.law": "gradient", "generator.velocity_mode": "broadcast"}
    ref = simulate(paper_problem(ov, t_end=2.0, sample_dt=0.05), "reference", keep_frames=True)
    eng = simulate(paper_problem(ov, t_end=2.0, sample_dt=0.05), "taichi", keep_frames=True)
    assert ref.ok and eng.ok
    # the funnel is left (margin < 0) without stopping the run
    assert ref.metrics.generator_margin < 0 and eng.metrics.generator_margin < 0
    diffs = {d.name: d for d in compare(ref.frames, eng.frames)}
    assert diffs["phi"].max_abs < 1e-9 and diffs["edge_dist"].max_abs < 1e-9
    # and it is a different law: the trajectories differ from the PPC run
    ppc = simulate(paper_problem({"generator.velocity_mode": "broadcast"}, t_end=2.0,
                                 sample_dt=0.05), "taichi", keep_frames=True)
    assert np.abs(ppc.frames[-1].phi - eng.frames[-1].phi).max() > 1e-2


def test_report_writes_everything(tmp_path):
    out = tmp_path / "paper"
    run_cli("report", "paper", "--out", str(out), "--t-end", "0.2", "--sample-dt", "0.02",
            check=True)
    text = (out / "README.md").read_text()
    for part in ("## Claims of docs/model.md §5", "## Engine against reference",
                 "FTESO against LESO", "plain gradient law", "[D9]", "[D10]",
                 "--set run.t_end=0.2"):
        assert part in text
    table = text.split("## Claims", 1)[1].split("\n\n| § |", 1)[1].split("\n\n", 1)[0]
    rows = re.findall(r"^\| 5\.\d\*? \|", table, flags=re.M)
    assert len(rows) == 13  # with both definitions of the tracking claims
    assert "`paper_folded`: measured" in table and "paper's (x̂)" in text
    for part in ("## What each claim needs", "## A digital controller", "2ϱ_∞²/k",
                 "runs/paper_folded-reference.h5",
                 "## The margins each claim keeps in an imperfect world"):
        assert part in text
    # a robustness row per item, each with its brackets, as `ppc-swarm robustness` gives
    margins = text.split("## The margins each claim keeps", 1)[1].split("\n## ", 1)[0]
    from engine.analysis.robustness import ITEM_NAMES

    for item in ITEM_NAMES:
        assert re.search(rf"^\| {re.escape(item)} \(`", margins, flags=re.M), item
    numbers = json.loads((out / "studies.json").read_text())
    assert [r["item"] for r in numbers["robustness"]] == list(ITEM_NAMES)
    # 16 observer rows + 4 generator rows, each with a run status
    assert text.count("| complete |") >= 20
    assert sorted(p.name for p in (out / "figures").iterdir()) == sorted(
        f"{n}.png" for n in figures.FIGURES)
    with open_run(out / "runs" / "reference.h5") as run:
        assert run.status == "complete" and run.attrs["backend"] == "reference"


def test_report_of_a_scenario_file_without_studies(tmp_path):
    toml = tmp_path / "mine.toml"
    proc = run_cli("scenario", "show", "paper", "--set", "generator.velocity_mode='broadcast'",
                   check=True)
    toml.write_text(proc.stdout)
    out = tmp_path / "rep"
    run_cli("report", str(toml), "--out", str(out), "--t-end", "0.1", "--no-studies",
            check=True)
    text = (out / "README.md").read_text()
    assert "FTESO against LESO" not in text and "velocity mode `broadcast`" in text


def test_report_in_space(tmp_path):
    # paper3d: five agents in R^3 on serial arms; the claims table for both executors, the
    # initial positions in three coordinates, [D3] stated as not used (no two-link arm)
    out = tmp_path / "rep3d"
    run_cli("report", "paper3d", "--out", str(out), "--t-end", "0.1", "--no-studies",
            check=True)
    text = (out / "README.md").read_text()
    table = text.split("## Claims", 1)[1].split("\n\n| § |", 1)[1].split("\n\n", 1)[0]
    assert len(re.findall(r"^\| 5\.\d\*? \|", table, flags=re.M)) == 13
    assert "φ_0(0) = (0.3, 0.55, 0.1)" in text
    assert "[D3]** (§3.1) not used: no two-link arm (plants: serial" in text
    assert "the engine's run gives the same verdict on every row" in text


def test_unrecorded_series_leave_their_figures_out(tmp_path):
    path = tmp_path / "none.h5"
    simulate(paper_problem({"record.agents": "none"}, t_end=0.2, sample_dt=0.05), "taichi",
             out=path)
    with open_run(path) as run:
        assert figures.available(run) == ["fig3_edge_errors", "summary"]
        assert list(figures.draw(run)) == ["fig3_edge_errors", "summary"]
        with pytest.raises(RunFileError, match="fig9_torques needs particles/arms/torque"):
            figures.draw(run, only=["fig9_torques"])


def test_no_samples_is_a_clear_error(tmp_path, files):
    with open_run(files["ok"]) as run:
        with pytest.raises(Exception, match="fig0"):
            figures.draw(run, only=["fig0"])
    with pytest.raises(RunFileError):
        open_run(tmp_path / "missing.h5")
