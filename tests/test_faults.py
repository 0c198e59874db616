"""The fault campaign (`scaling.faults`): every class answers with its exit code and one
line, no traceback, and nothing is lost.

The in-process classes run through `engine.cli.main`; the live-run, signal and disk
classes run as child processes, as a user would meet them.
"""

from __future__ import annotations

import pytest

from engine.cli import main
from scaling import faults

#: The live run of the process classes: caught alive, stopped, resumed (a few s each).
LIVE = ["strip", "--set", "graph.n=2000", "--t-end", "5", "--checkpoint-every", "0.5"]


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    path = tmp_path_factory.mktemp("faults")
    faults.make_fixtures(path, main)
    return path


@pytest.mark.parametrize("case", faults.CASES, ids=[c.name for c in faults.CASES])
def test_fault_class(case, work, capsys):
    before = (work / case.unchanged).read_bytes() if case.unchanged else None
    capsys.readouterr()
    assert main(case.args(work)) == case.code
    err = capsys.readouterr().err
    assert case.fragment in err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines()
             if ln.startswith(("ppc-swarm: error", "ppc-swarm: run stopped"))]
    assert len(lines) == 1
    if before is not None:
        assert (work / case.unchanged).read_bytes() == before


def test_the_campaign_covers_fifty_classes():
    assert len(faults.CASES) + 8 >= 50  # plus the process and disk classes
    assert len({c.name for c in faults.CASES}) == len(faults.CASES)


def test_live_runs_are_locked_and_signals_leave_resumable_files(tmp_path):
    rows = {name: (code, line) for name, code, line in faults.live_conflicts(tmp_path, LIVE)}
    assert rows["second writer on a live run"][0] == 2
    assert "being written by PID" in rows["second writer on a live run"][1]
    assert rows["resume of a live run"][0] == 2
    assert rows["SIGINT, then resume"] == (130, rows["SIGINT, then resume"][1])
    assert "interrupted by SIGINT" in rows["SIGINT, then resume"][1]
    assert rows["SIGTERM, then resume"][0] == 143
    assert rows["SIGKILL, then resume (stale lock)"][0] == 0
    assert "stale lock" in rows["SIGKILL, then resume (stale lock)"][1]
    assert rows["two concurrent resumes"][0] == 2
    for _code, line in rows.values():
        assert "TRACEBACK" not in line and "DIFFERS" not in line, line


def test_a_full_disk_stops_cleanly_and_resumes_bit_for_bit(tmp_path):
    rows = faults.disk_full(tmp_path)
    if rows[0][1] == -1:
        pytest.skip(rows[0][2])
    (_name, code, line), (_ro, ro_code, ro_line), (_final, final_code, final_line) = rows
    assert final_code == 4 and "no space left on device" in final_line, final_line
    assert "status    error: no space left on device" in final_line, final_line
    assert "SAID WROTE" not in final_line, final_line
    assert code == 4, line
    assert "no space left on device at t =" in line and "bytes free" in line
    assert "status    error: no space left on device" in line
    assert "DIFFERS" not in line and "TRACEBACK" not in line
    assert ro_code == 2 and "not writable" in ro_line
