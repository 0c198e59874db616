"""``ppc-swarm animate``: the virtual agents and their formation over time, as MP4 or GIF.

Each frame shows the recorded virtual agents φ_i at one sample. Up to ``max_agents``
recorded agents, it draws a point per agent and every recorded edge between two
recorded agents, coloured by its generator-funnel margin: min((ϖ − lo)/(−lo), (hi − ϖ)/hi)
with lo = −h̲ϱ, hi = h̄ϱ, so 1 is the funnel's centre and 0 its boundary. Above that it
draws a density image of the agents per frame (log counts on a fixed grid). A time label
carries the run's worst generator margin at that sample, from the per-sample summaries,
which cover every agent. A formation in space (d = 3) is drawn in a 3-D view at equal
scale whose camera turns by ``turn`` degrees about the vertical over the animation (0: a
fixed camera); its density image is of the x–y projection, seen from above.

Memory stays bounded whatever the file's size: the file is read one sample at a time
(a few more for the extent), and frames are streamed to the encoder as they are drawn.
MP4 goes through matplotlib's FFMpegWriter with the ffmpeg binary of ``imageio-ffmpeg``,
GIF through Pillow; both are in the ``plot`` extra. The output is written to a temporary
file beside it and renamed at the end, so an interrupted animation leaves no partial file.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import RunFileError, require
from ..io.paths import new_output_file, staged
from ..io.reader import RunFile, open_run
from .drawn_edges import DrawnEdges
from .mpl import pyplot

#: Output formats by suffix.
FORMATS = (".mp4", ".gif")
#: Samples read to fix the axes' extent (evenly spaced, ends included).
EXTENT_SAMPLES = 16
#: Density image resolution (cells per side).
DENSITY_BINS = 200
#: The 3-D view's camera: elevation and starting azimuth (degrees, matplotlib's).
ELEVATION, AZIMUTH = 22.0, -60.0


@dataclass(frozen=True)
class Animation:
    """What `animate` wrote."""

    path: Path
    frames: int  #: frames written
    mode: str  #: "agents" (points and edges) or "density"
    agents: int  #: recorded agents drawn
    view: str = "plane"  #: "plane", "3-D view" or "x-y projection" (a formation in space)


def frame_indices(samples: int, max_frames: int) -> np.ndarray:
    """Sample indices of the frames: every sample, or ``max_frames`` evenly spaced
    (first and last included)."""
    if samples <= max_frames:
        return np.arange(samples)
    return np.unique(np.round(np.linspace(0, samples - 1, max_frames)).astype(np.int64))


class _InPlane:
    """The x–y projection of a lazy [T, a, d] position series, read sample by sample."""

    def __init__(self, ds) -> None:
        self.ds = ds

    def __len__(self) -> int:
        return self.ds.shape[0]

    def __getitem__(self, k) -> np.ndarray:
        return self.ds[k][..., :2]


def _extent(positions, indices: np.ndarray) -> list[tuple[float, float]]:
    """[(lo, hi)] per axis: one cube (square) covering the agents at a few samples, padded
    by 5 %, so every axis has the same scale."""
    picks = indices[np.unique(np.round(np.linspace(0, len(indices) - 1, EXTENT_SAMPLES))
                              .astype(np.int64))]
    d = positions[int(picks[0])].shape[-1]
    lo, hi = np.full(d, np.inf), np.full(d, -np.inf)
    for k in picks:
        p = positions[int(k)]
        lo, hi = np.minimum(lo, np.nanmin(p, axis=0)), np.maximum(hi, np.nanmax(p, axis=0))
    side = 1.05 * float(np.maximum(hi - lo, 1e-9).max())
    mid = (lo + hi) / 2
    return [(float(c - side / 2), float(c + side / 2)) for c in mid]


def _writer(path: Path, fps: int):
    """The matplotlib movie writer for ``path``'s suffix."""
    animation = require("matplotlib.animation", "plot", "writing animations")
    if path.suffix == ".gif":
        require("PIL", "plot", "writing GIF animations")
        return animation.PillowWriter(fps=fps)
    ffmpeg = require("imageio_ffmpeg", "plot", "writing MP4 animations (its ffmpeg binary)")
    import matplotlib

    matplotlib.rcParams["animation.ffmpeg_path"] = ffmpeg.get_ffmpeg_exe()
    return animation.FFMpegWriter(fps=fps, codec="libx264",
                                  extra_args=["-pix_fmt", "yuv420p"])


def animate(path: str | Path, out: str | Path, fps: int = 20, max_frames: int = 400,
            max_agents: int = 5000, dpi: int = 100, overwrite: bool = False,
            progress: Callable[[int, int], None] | None = None,
            turn: float = 60.0) -> Animation:
    """Write a run's formation over time as MP4 or GIF, edges coloured by funnel margin.

    Above ``max_agents`` recorded agents each frame is a density image. The file is read one
    sample at a time and the frames are streamed to the encoder, so memory stays bounded.

    Parameters
    ----------
    path : str or Path
        The run file.
    out : str or Path
        ``.mp4`` (ffmpeg) or ``.gif`` (Pillow).
    fps : int
        Frames per second.
    max_frames : int
        Most frames, evenly spaced over the samples.
    max_agents : int
        Above this many recorded agents, a density image per frame.
    dpi : int
        Resolution of each frame.
    overwrite : bool
        Replace an existing animation of ours at ``out``.
    progress : callable, optional
        ``progress(done, total)`` after each frame.
    turn : float
        A formation in space: degrees the 3-D view's camera turns about the vertical over
        the animation (0: fixed).

    Returns
    -------
    Animation
        The frames written and the path.

    Examples
    --------
    >>> from engine import build_problem, load_scenario, simulate
    >>> _ = simulate(build_problem(load_scenario("paper", {"run.t_end": 0.2})),
    ...              out="example.h5", overwrite=True)
    >>> from engine.analysis.animate import animate
    >>> animate("example.h5", "example.gif", max_frames=5, overwrite=True).frames
    5
    """
    out = Path(out)
    if out.suffix not in FORMATS:
        raise RunFileError(f"{out}: unknown animation format {out.suffix!r}; expected one of "
                           f"{', '.join(FORMATS)}")
    out = new_output_file(out, overwrite)
    with open_run(path) as run:
        run.require_agents("animate")
        return _draw(run, out, overwrite, fps, max_frames, max_agents, dpi, progress, turn)


def _draw(run: RunFile, out: Path, overwrite: bool, fps: int, max_frames: int,
          max_agents: int, dpi: int, progress, turn: float) -> Animation:
    plt = pyplot()  # first: without the plot extra, the one line naming it
    from matplotlib.colors import LogNorm, Normalize

    series = run.position("virtual")
    times = run.times
    indices = frame_indices(len(times), max_frames)
    m = run.agent_ids.size
    mode = "agents" if m <= max_agents else "density"
    spatial = mode == "agents" and series.shape[-1] == 3
    positions = series if spatial else _InPlane(series)  # density in space: from above
    extent = _extent(positions, indices)
    summary = run.value("observables/summary/generator_margin_min") if (
        "observables/summary/generator_margin_min" in run.elements()) else None
    fig = plt.figure(figsize=(6.4, 6.0))
    ax = fig.add_subplot(projection="3d" if spatial else None)
    for axis, (lo, hi) in zip("xyz", extent, strict=False):  # two axes in the plane
        getattr(ax, f"set_{axis}lim")(lo, hi)
        getattr(ax, f"set_{axis}label")(f"{axis} (m)")
    if spatial:
        ax.set_box_aspect((1.0, 1.0, 1.0))
        ax.view_init(ELEVATION, AZIMUTH)
    else:
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
    norm = Normalize(0.0, 1.0)
    if mode == "agents":
        edges = DrawnEdges(run)
        segments = _edge_collection(spatial, norm, edges.cols.shape[0])
        ax.add_collection(segments)
        fig.colorbar(segments, ax=ax, shrink=0.7, label="edge funnel margin (1 centre, 0 boundary)")
        size = max(2.0, 30.0 / np.sqrt(m / 4.0))
        (dots,) = ax.plot(*([np.zeros(m)] * (3 if spatial else 2)), "o", ms=np.sqrt(size),
                          color="C0", zorder=2)
    else:
        (x0, x1), (y0, y1) = extent[:2]
        image = ax.imshow(np.ones((DENSITY_BINS, DENSITY_BINS)), origin="lower",
                          extent=(x0, x1, y0, y1), cmap="magma", norm=LogNorm(1, max(2, m)),
                          interpolation="nearest", zorder=1)
        fig.colorbar(image, ax=ax, shrink=0.8, label="agents per cell")
    label = (ax.text2D if spatial else ax.text)(
        0.02, 0.98, "", transform=ax.transAxes, va="top", fontsize=9,
        bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})
    view = ("3-D view" if spatial else "x-y projection" if series.shape[-1] > 2 else "plane")
    fig.suptitle(f"{run.scenario.name}: {m} recorded agents" + (
        "" if mode == "agents" else " (density)") + ("" if view == "plane" else f", {view}"),
        fontsize=10)
    writer = _writer(out, fps)
    try:
        with staged(out, overwrite) as partial, writer.saving(fig, str(partial), dpi):
            for done, k in enumerate(indices.tolist(), start=1):
                p = positions[k]
                if mode == "agents":
                    (dots.set_data_3d if spatial else dots.set_data)(*p.T)
                    segments.set_segments(p[edges.cols])
                    segments.set_array(edges.margin(k))
                else:
                    counts, _, _ = np.histogram2d(p[:, 0], p[:, 1], bins=DENSITY_BINS,
                                                  range=((x0, x1), (y0, y1)))
                    image.set_data(np.where(counts.T > 0, counts.T, np.nan))
                if spatial and turn:
                    ax.view_init(ELEVATION, AZIMUTH + turn * (done - 1) / max(1, len(indices) - 1))
                worst = f", min edge margin {float(summary[k]):.3f}" if summary is not None \
                    else ""
                label.set_text(f"t = {times[k]:.3f} s{worst}")
                writer.grab_frame()
                if progress is not None:
                    progress(done, len(indices))
    finally:
        plt.close(fig)
    return Animation(out, len(indices), mode, m, view)


def _edge_collection(spatial: bool, norm, count: int):
    """An empty line collection for ``count`` edges, coloured by margin: 3-D in a 3-D view,
    thinner and translucent as the edges grow many (so a solid lattice keeps its depth)."""
    if spatial:
        from mpl_toolkits.mplot3d.art3d import Line3DCollection

        lw = float(np.clip(20.0 / np.sqrt(max(count, 1)), 0.1, 1.0))
        return Line3DCollection([], cmap="RdYlGn", norm=norm, lw=lw,
                                alpha=1.0 if lw >= 1.0 else 0.5)
    from matplotlib.collections import LineCollection

    return LineCollection([], cmap="RdYlGn", norm=norm, lw=1.0, zorder=1)
