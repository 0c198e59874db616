"""The command line: one-line errors with exit status 2 before any compute, and commands."""

from __future__ import annotations

import tomllib

import pytest

from engine.cli import main
from engine.config import load_scenario, scenario_from_dict

from .conftest import run_cli

BAD = [
    (["run", "paper", "--set", "run.nonsense=1"], "run.nonsense", "unknown key"),
    (["run", "paper", "--set", "bogus.key=1"], "bogus.key", "section one of"),
    (["run", "paper", "--set", "generator.gain=\"high\""], "generator.gain", "finite number"),
    (["run", "paper", "--set", "generator.gain=-0.2"], "generator.gain", "must be > 0"),
    (["run", "paper", "--set", "controller.k=inf"], "controller.k", "finite number"),
    (["run", "paper", "--set", "arms.q0=[[0.3, 1.4]]"], "arms.q0", "shape [4, 2]"),
    (["run", "paper", "--set", "graph.distances=[1.0, 1.414, 1.0, 1.0, 6.0]"],
     "graph.distances[4]", "(r_ij, R_ij)"),
    (["run", "paper", "--set", "controller.rho0_rule=\"fixed\""], "controller.rho0",
     "tracking funnel violated at t = 0"),
    (["run", "paper", "--t-end", "-1"], "--t-end (run.t_end)", "must be > 0"),
    (["run", "paper", "--t-end", "abc"], "--t-end (run.t_end)", "expected a number"),
    (["run", "paper", "--dt", "0.01"], "--dt (run.dt)", "stability bound"),
    (["run", "paper", "--dt", "1e-50"], "--dt (run.dt)", "32-bit step indices"),
    (["run", "paper", "--set", "run.dt_max=1e-50"], "run.dt_max", "32-bit step indices"),
    (["run", "paper", "--backend", "cuda"], "--backend (run.backend)", "one of"),
    (["run", "paper", "--threads", "-2"], "--threads (run.threads)", "must be >= 0"),
    (["run", "no-such-scenario"], "scenario", "neither a built-in"),
    (["inspect", "/nonexistent/file.h5"], "/nonexistent/file.h5", "no such file"),
]


@pytest.mark.parametrize(("argv", "key", "fragment"), BAD)
def test_user_errors_exit_2_with_one_line(argv, key, fragment, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0, err
    assert err.startswith("ppc-swarm: error: ")
    assert key in err and fragment in err


def test_user_error_in_a_fresh_process_has_no_traceback():
    proc = run_cli("run", "paper", "--t-end", "-1")
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "run.t_end" in proc.stderr and "-1" in proc.stderr
    assert "[Taichi]" not in proc.stdout + proc.stderr  # refused before Taichi starts


def test_unknown_key_in_a_user_file(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(load_scenario("paper").to_toml() + "\n[extra]\nfoo = 1\n")
    assert main(["run", str(path)]) == 2
    assert "extra" in capsys.readouterr().err


def test_scenario_show_prints_resolved_toml_with_overrides(capsys):
    assert main(["scenario", "show", "paper", "--set", "run.t_end=3", "--check"]) == 0
    text = capsys.readouterr().out
    # the step plan: the paper's default, two Module II steps per step of Module I
    assert "# engine steps over 3 s: 4500 of Module I, 9000 of Module II" in text
    sc = scenario_from_dict(tomllib.loads(text))
    assert sc.run.t_end == 3.0 and sc.graph.n == 4
    assert "[metrics]" in text and "rho0_rule" in text


def test_scenario_list(capsys):
    assert main(["scenario", "list"]) == 0
    assert "paper" in capsys.readouterr().out.split()


def test_figures_without_the_plot_extra_name_it(tmp_path, capsys, monkeypatch):
    """`plot` and `animate` without matplotlib: one line naming the extra, exit code of a
    missing extra, no traceback and no output file (README's first hour, found by a user)."""
    import sys

    from engine.errors import MissingExtraError

    run = tmp_path / "r.h5"
    run_cli("run", "paper", "--t-end", "0.05", "--out", str(run), check=True)
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib: ImportError
    code = MissingExtraError("matplotlib", "plot", "").exit_code
    for argv in (["animate", str(run), "--out", str(tmp_path / "a.gif")],
                 ["plot", str(run), "--out", str(tmp_path / "figs")]):
        assert main(argv) == code, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "plot" in err[0] and "Traceback" not in err[0], (argv, err)
    assert not (tmp_path / "a.gif").exists()
