"""`ppc-swarm view`: the data layer on its own, the command's refusals, and the page in a
real browser (headless Chromium driven by Playwright) on a small run and a 10⁵-agent run."""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.analysis.view.data import RunView, parse_pick
from engine.cli import main
from engine.errors import RunFileError
from engine.io.layout import CLOCK

from .conftest import run_cli

#: Chromium's flags for a closed network and no sandbox (as root, in CI).
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync"]


@pytest.fixture(scope="module")
def paper_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("view") / "paper.h5"
    run_cli("run", "paper", "--t-end", "2", "--out", str(path), "--quiet", check=True)
    return path


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


# ---------------------------------------------------------------------------- the data layer


def test_the_snapshot_and_margins_are_the_files_own(paper_file):
    with RunView(paper_file) as view, h5py.File(paper_file, "r") as f:
        k = 84
        snap = view.snapshot(k)
        phi = f["particles/virtual/position/value"][k]
        np.testing.assert_array_equal(snap.xy, phi)
        ends = f["parameters/edges"][()]
        np.testing.assert_array_equal(snap.segments[:, :2], phi[ends[:, 0]])
        np.testing.assert_array_equal(snap.segments[:, 2:], phi[ends[:, 1]])
        v, lo, hi = (f[f"observables/edges/{n}/value"][k]
                     for n in ("squared_error", "lower_bound", "upper_bound"))
        np.testing.assert_allclose(snap.margin, np.minimum((v - lo) / -lo, (hi - v) / hi))
        assert snap.t == f[f"{CLOCK}/time"][k] == pytest.approx(0.01 * k)


def test_the_closest_edge_is_the_metrics_worst(paper_file):
    """The run's worst generator margin (claim 5.1's metric) is where `closest edge` goes."""
    with RunView(paper_file) as view:
        metrics = view.run.metrics
        k = view.worst_sample()
        edge, margin = view.worst_edge(k)
        t, e = metrics["generator_margin_at"]
        assert view.times[k] == pytest.approx(t) and edge == int(e)
        assert margin == pytest.approx(float(metrics["generator_margin"]))


def test_an_agents_and_an_edges_series(paper_file):
    with RunView(paper_file) as view, h5py.File(paper_file, "r") as f:
        a = view.agent(2)
        np.testing.assert_array_equal(a.q, f["particles/arms/joint_angle/value"][:, 2])
        np.testing.assert_array_equal(a.rho, f["particles/arms/funnel/value"][:, 2])
        e = view.edge(3)
        np.testing.assert_array_equal(e.error, f["observables/edges/squared_error/value"][:, 3])
        assert e.ends == tuple(int(v) for v in f["parameters/edges"][3])
        assert view.nearest_agent(0, *view.snapshot(0).xy[1]) == 1
        for bad in (lambda: view.agent(99), lambda: view.edge(7), lambda: view.snapshot(10**6)):
            with pytest.raises(RunFileError):
                bad()


@settings(deadline=None)  # pure parsing: a loaded machine's pause is no failure
@given(st.text(max_size=12))
def test_the_search_box_reads_only_what_it_says(text):
    pick = parse_pick(text)
    if pick is not None:
        kind, ident = pick
        assert kind in ("agent", "edge") and str(ident) in text.replace(" ", "")


@pytest.mark.parametrize(("text", "pick"), [
    ("12", ("agent", 12)), ("agent 12", ("agent", 12)), ("Edge 5", ("edge", 5)),
    ("e5", ("edge", 5)), ("a7", ("agent", 7)), ("#3", ("agent", 3)), ("edge", None),
    ("agent -1", None), ("12 13", None), ("", None)])
def test_the_search_box(text, pick):
    assert parse_pick(text) == pick


def test_a_live_file_is_followed(tmp_path):
    """A run writing its file (SWMR): the view sees samples appear, and never writes."""
    path = tmp_path / "live.h5"
    proc = subprocess.Popen([sys.executable, "-m", "engine", "run", "strip", "--set",
                             "graph.n=2000", "--t-end", "3", "--sample-dt", "0.05", "--out",
                             str(path), "--quiet"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 300
        first = None
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                first = RunView(path)
                if first.samples > 1:
                    break
                first.close()
                first = None
            except RunFileError:
                pass
            time.sleep(0.2)
        if first is None:
            pytest.skip("the run finished before a live view could open it")
        with first as view:
            seen = view.samples
            while proc.poll() is None and view.refresh() == seen:
                time.sleep(0.2)
            assert view.refresh() > seen or proc.poll() is not None
            assert view.snapshot(view.samples - 1).xy.shape == (2000, 2)
    finally:
        proc.wait(timeout=600)
    assert proc.returncode == 0, proc.stderr.read()


# ---------------------------------------------------------------------------- the command


def test_bad_files_are_refused_in_one_line_before_anything_listens(tmp_path, capsys):
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = 1
    text = tmp_path / "text.h5"
    text.write_text("not hdf5")
    for path, fragment in ((tmp_path / "none.h5", "no such file"),
                           (foreign, "not a ppc-swarm run file"), (text, "not an HDF5 file")):
        assert main(["view", str(path)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and fragment in err and "viewing" not in err


# ---------------------------------------------------------------------------- a real browser


def _chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        if os.environ.get("PPC_SWARM_REQUIRE_BROWSER"):
            pytest.fail("Chromium is required here (PPC_SWARM_REQUIRE_BROWSER) and missing")
        pytest.skip("no Chromium on this machine (apt-get install chromium; CI installs it)")
    return exe


class Served:
    """`ppc-swarm view FILE` in a child process, its URL once it listens."""

    def __init__(self, path: Path) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "engine", "view", str(path)],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline()
        match = re.search(r"at (http://127\.0\.0\.1:\d+/)", line)
        assert match, (line, self.proc.stderr.read() if self.proc.poll() is not None else "")
        self.url = match.group(1)

    def stop(self) -> str:
        """Stop the server (SIGINT, as Ctrl-C) and return what it printed on stderr."""
        self.proc.send_signal(2)
        try:
            _, err = self.proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            _, err = self.proc.communicate()
        return err


def _pixels(png: bytes) -> tuple[float, float]:
    """The fractions of a screenshot's pixels that are not the page's white, and that are
    coloured (not grey: the margin colours of edges, the curves)."""
    import io

    from PIL import Image

    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    return (float(np.mean(rgb.min(axis=2) < 240)),
            float(np.mean(rgb.max(axis=2) - rgb.min(axis=2) > 60)))


def _formation_drawn(page) -> None:
    """The formation's canvas shows coloured edges, and the whole page is not blank."""
    ink, colour = _pixels(page.locator("canvas").first.screenshot())
    assert ink > 0.01 and colour > 0.002, (ink, colour)
    assert _pixels(page.screenshot())[0] > 0.02


@pytest.fixture(scope="module")
def browser():
    exe = _chromium()
    playwright = pytest.importorskip("playwright.sync_api")
    with playwright.sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS)
        yield b
        b.close()


def _open(browser, url: str):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    t0 = time.perf_counter()
    page.goto(url, timeout=120_000)
    page.wait_for_selector("canvas", timeout=120_000)
    return page, time.perf_counter() - t0


#: The titles of every plot on the page (drawn on canvases, so read from Bokeh's document).
TITLES_JS = """() => Array.from(Bokeh.documents[0].all_models)
    .filter(m => m.type === 'Title').map(m => m.text)"""


def _wait_for_title(page, fragment: str, timeout: float = 60) -> list[str]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        titles = page.evaluate(TITLES_JS)
        if any(fragment in t for t in titles):
            return titles
        time.sleep(0.25)
    raise AssertionError(f"no plot titled {fragment!r}; titles: {titles}")


def _pick(page, text: str, expect: str) -> None:
    box = page.locator("input[placeholder='agent 12, edge 5, or 12']")
    box.fill(text)
    box.press("Enter")
    page.wait_for_selector(f"text={expect}", timeout=60_000)


def test_the_page_of_a_small_run_in_chromium(browser, paper_file):
    before = _digest(paper_file)
    served = Served(paper_file)
    try:
        page, _ = _open(browser, served.url)
        page.wait_for_selector("text=/scenario paper, n = 4, l = 5/")
        _formation_drawn(page)
        handle = page.locator(".noUi-handle").first  # the time slider
        handle.focus()
        for _ in range(20):
            page.keyboard.press("ArrowRight")
        page.wait_for_selector("text=t = 0.2 s", timeout=30_000)
        _pick(page, "agent 2", "picked agent 2")
        _wait_for_title(page, "agent 2: surfaces s against ±ϱ (dashed)")
        _wait_for_title(page, "t = 0.2 s")  # the formation at the slider's sample
        _pick(page, "edge 99", "edge 99 was not recorded")
        page.locator("button:has-text('closest edge')").click()
        page.wait_for_selector("text=/picked edge 0: margin 0.09/", timeout=30_000)
        _wait_for_title(page, "edge 0 (agents 0-1): error against its funnel")
        _wait_for_title(page, "t = 0.84 s")  # the slider went to the run's worst sample
        box = page.locator("canvas").first.bounding_box()  # a click picks the nearest agent
        page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
        page.wait_for_selector("text=/picked agent \\d/", timeout=30_000)
        _formation_drawn(page)
        page.close()
    finally:
        err = served.stop()
    assert "Traceback" not in err and "WARNING" not in err, err
    assert _digest(paper_file) == before  # the viewer never writes


def test_the_page_of_a_100k_agent_run_in_chromium(browser, tmp_path):
    """10⁵ agents: rasterised on the server; the time to first picture is printed."""
    path = tmp_path / "sheet.h5"
    run_cli("run", "sheet", "--set", "graph.n=100000", "--t-end", "0.1", "--sample-dt",
            "0.05", "--out", str(path), "--quiet", check=True)
    served = Served(path)
    try:
        page, first_picture = _open(browser, served.url)
        page.wait_for_selector("text=/n = 100000, l = 199997/")
        _formation_drawn(page)
        handle = page.locator(".noUi-handle").first
        handle.focus()
        page.keyboard.press("End")
        page.wait_for_selector("text=t = 0.1 s", timeout=60_000)
        _pick(page, "agent 54321", "picked agent 54321")
        _wait_for_title(page, "agent 54321: generalised coordinates q")
        page.wait_for_selector("text=t = 0.1 s", timeout=60_000)  # the clock beside it
        print(f"\ntime to first picture, 10^5 agents: {first_picture:.1f} s")
        page.close()
    finally:
        err = served.stop()
    assert "Traceback" not in err and "WARNING" not in err, err


def test_the_page_of_a_run_in_space_in_chromium(browser, tmp_path):
    """A formation in space (paper3d: five three-joint arms): the page says so, draws the
    x-y projection, and an agent's panels show its three joints."""
    path = tmp_path / "space.h5"
    run_cli("run", "paper3d", "--t-end", "0.5", "--out", str(path), "--quiet", check=True)
    served = Served(path)
    try:
        page, _ = _open(browser, served.url)
        page.wait_for_selector("text=/scenario paper3d, n = 5, l = 9/")
        _formation_drawn(page)
        _pick(page, "agent 4", "picked agent 4")
        titles = _wait_for_title(page, "agent 4: generalised coordinates q")
        assert any("x-y" in t or "from above" in t for t in titles), titles
        _pick(page, "edge 8", "picked edge 8")
        _wait_for_title(page, "edge 8 (agents")
        _formation_drawn(page)
        page.close()
    finally:
        err = served.stop()
    assert "Traceback" not in err and "WARNING" not in err, err
