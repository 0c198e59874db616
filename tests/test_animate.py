"""``ppc-swarm animate``: frame counts, both formats, refusals, and bounded memory on a
10⁵-agent file (read one sample at a time, a density image per frame)."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from engine.analysis import animate as anim
from engine.analysis.drawn_edges import DrawnEdges
from engine.io.reader import RunFile
from engine.runner import simulate

from .conftest import paper_problem, run_cli

pytest.importorskip("matplotlib")
PIL = pytest.importorskip("PIL.Image")


@pytest.fixture(scope="module")
def paper_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("anim") / "paper.h5"
    simulate(paper_problem(t_end=1.0, sample_dt=0.02), "taichi", out=path)
    return path


def test_gif_has_a_frame_per_sample_and_refuses_to_overwrite(paper_file, tmp_path):
    out = tmp_path / "swarm.gif"
    proc = run_cli("animate", str(paper_file), "--out", str(out), check=True)
    assert "51 frames, agents, 4 agents" in proc.stdout
    with PIL.open(out) as im:
        assert im.n_frames == 51 and im.size[0] >= 400
    again = run_cli("animate", str(paper_file), "--out", str(out))
    assert again.returncode == 2 and again.stderr.count("\n") == 1 and "--overwrite" in again.stderr
    bad = run_cli("animate", str(paper_file), "--out", str(tmp_path / "swarm.avi"))
    assert bad.returncode == 2 and ".mp4" in bad.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["swarm.gif"]  # no partial files


def test_mp4_decimates_to_max_frames(paper_file, tmp_path):
    ffmpeg = pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "swarm.mp4"
    made = anim.animate(paper_file, out, max_frames=10, fps=10)
    assert made.frames == 10 and out.stat().st_size > 1000
    frames, seconds = ffmpeg.count_frames_and_secs(str(out))
    assert frames == 10 and seconds == pytest.approx(1.0, abs=0.15)
    np.testing.assert_array_equal(anim.frame_indices(51, 10)[[0, -1]], [0, 50])


def test_edges_are_coloured_by_their_funnel_margin(paper_file):
    with RunFile(paper_file) as run:
        colours = DrawnEdges(run)
        margin = colours.margin(10)
    assert colours.cols.shape == (5, 2)
    assert np.all((margin > 0) & (margin <= 1))


def test_a_large_file_is_drawn_as_density_one_sample_at_a_time(tmp_path, monkeypatch):
    path = tmp_path / "big.h5"
    run_cli("run", "sheet", "--set", "graph.n=100000", "--t-end", "0.004", "--sample-dt",
            "0.0005", "--set", "run.dt=0.0005", "--set", 'record.edges="none"', "--quiet",
            "--out", str(path), check=True)
    reads: list[tuple[int, ...]] = []
    position = RunFile.position

    class Recorder:
        def __init__(self, ds):
            self.ds = ds
            self.shape = ds.shape

        def __getitem__(self, sel):
            block = self.ds[sel]
            reads.append(block.shape)
            return block

    monkeypatch.setattr(RunFile, "position", lambda self, g="virtual": Recorder(
        position(self, g)))
    tracemalloc.start()
    made = anim.animate(path, tmp_path / "big.gif", max_frames=9)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert made.mode == "density" and made.agents == 100000 and made.frames == 9
    assert reads and all(shape == (100000, 2) for shape in reads)  # one sample per read
    assert peak < 96 * 2**20, peak  # matplotlib and one frame's arrays, not the file (~150 MB)
    with PIL.open(tmp_path / "big.gif") as im:
        assert im.n_frames == 9
