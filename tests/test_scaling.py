"""Smoke tests of the benchmark scripts at tiny sizes (they must keep running)."""

from __future__ import annotations

import json

from scaling import graphs, io


def test_graph_measure_row():
    row = graphs.measure("sheet", 60, eigen=True, pebble=True)
    assert row["l"] == 117 and row["laman"] is True and row["min_eig"] > 0
    assert row["max_degree"] <= 7 and row["construct_s"] >= 0


def test_io_benchmark_writes_its_tables(tmp_path):
    assert io.main(["--sizes", "300", "--frames", "2", "--out", str(tmp_path)]) == 0
    rows = json.loads((tmp_path / "io.json").read_text())
    assert [r["compression"] for r in rows] == ["none", "lzf", "gzip"]
    assert all(r["MB_per_s"] > 0 and r["file_MB"] > 0 for r in rows)
    assert "| 300 |" in (tmp_path / "io.md").read_text()
