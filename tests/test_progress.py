"""The progress bar: drawn on request, off for pipes, and without effect on the results."""

from __future__ import annotations

import io
import sys

import numpy as np

from engine.progress import enabled
from engine.runner import simulate

from .conftest import paper_problem


def test_progress_bar_shows_time_margins_and_rate_and_changes_nothing(capsys):
    prob = paper_problem(t_end=3.0, sample_dt=0.01)
    quiet = simulate(prob, backend="taichi")
    capsys.readouterr()
    shown = simulate(prob, backend="taichi", progress=True)
    err = capsys.readouterr().err
    assert "paper (taichi): t = " in err and "margins=gen" in err and "steps/s" in err
    for key, value in quiet.metrics.as_dict().items():
        np.testing.assert_array_equal(np.asarray(value), np.asarray(shown.metrics.as_dict()[key]))


def test_no_bar_when_stderr_is_not_a_terminal_or_quiet(monkeypatch):
    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    monkeypatch.setattr(sys, "stderr", Terminal())
    assert enabled(quiet=False) and not enabled(quiet=True)
    monkeypatch.setattr(sys, "stderr", io.StringIO())  # a pipe or a log file
    assert not enabled(quiet=False)


def test_task_bars_of_the_other_commands(monkeypatch, capsys, tmp_path):
    """graph check, report (and animate, sweep through the same `TaskProgress`) draw a bar
    naming what runs now on a terminal, and nothing with --quiet."""
    from engine.cli import main
    from engine.progress import TaskProgress

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    term = Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    assert main(["graph", "check", "sheet", "--set", "graph.n=300"]) == 0
    assert "graph check" in term.getvalue() and "pebble game" in term.getvalue()
    term.truncate(0)
    assert main(["report", "paper", "--out", str(tmp_path / "r"), "--t-end", "0.1",
                 "--no-studies"]) == 0
    drawn = term.getvalue()
    assert "report paper" in drawn and "paper_folded: reference" in drawn
    term.truncate(0)
    assert main(["graph", "check", "sheet", "--set", "graph.n=300", "--quiet"]) == 0
    assert term.getvalue() == ""
    capsys.readouterr()
    off = TaskProgress("x", enabled=False)
    off.update(1, "y")
    off.set_total(3)
    off.close()
