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
