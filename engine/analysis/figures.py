"""The counterparts of the paper's Figures 2–9, drawn from any run file.

`draw(run)` returns one matplotlib figure per name of `FIGURES` (Figures 2–9 and a
``summary`` of the per-sample summaries, which cover every agent whatever was recorded);
`save` writes them as PNG (and PDF on request). Figures whose series a run did not record
(``record.agents = "none"``) are left out. Up to ``max_lines`` recorded agents (edges) a
figure draws one line per agent (edge), with a legend; above it, percentile bands over the
recorded agents (min–max and 5–95 %, with the median) and, for the edges, the few worst
edges by funnel margin — a million lines would only be ink. Series are read in time
blocks, so a file of any size is drawn in bounded memory.

A run that stopped early (a guard, or a killed writer) is drawn up to its last sample, and
every axis is marked there with the reason. Ids in legends are the run's 0-based ids.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..arms import coordinates
from ..errors import RunFileError, ScenarioError
from ..io.layout import display_unit
from ..io.paths import OwnedFolder
from ..io.reader import RunFile
from .mpl import pyplot

#: name → (paper figure, title). Every name is one file ``<name>.png`` (and ``.pdf``).
FIGURES: dict[str, tuple[int, str]] = {
    "fig2_trajectories": (2, "Virtual agents φ_i: the formation at t = 0 and at the end"),
    "fig3_edge_errors": (3, "Generator edge errors ϖ_ij inside their funnel"),
    "fig4_generator_controls": (4, "Generator controls ς_i"),
    "fig5_joint_tracking": (5, "Generalised coordinates q_i against their references φ_i"),
    "fig6_surfaces": (6, "Tracking surfaces s_i inside ±ϱ_i"),
    "fig7_joint_velocities": (7, "Generalised velocities q̇_i"),
    "fig8_observer_errors": (8, "Observer estimation errors |x̂_ik − x_ik|"),
    "fig9_torques": (9, "Generalised forces τ_i"),
    "summary": (0, "Per-sample summaries over all agents and edges"),
}
#: The series each figure needs (a figure is skipped when its series were not recorded).
NEEDS: dict[str, str] = {
    "fig2_trajectories": "particles/virtual/position",
    "fig3_edge_errors": "observables/edges/squared_error",
    "fig4_generator_controls": "particles/virtual/velocity",
    "fig5_joint_tracking": "particles/arms/joint_angle",
    "fig6_surfaces": "particles/arms/surface",
    "fig7_joint_velocities": "particles/arms/joint_rate",
    "fig8_observer_errors": "particles/arms/observer",
    "fig9_torques": "particles/arms/torque",
    "summary": "observables/summary/tracking_margin_min",
}
#: Above this many recorded agents (or edges), figures draw bands instead of lines.
MAX_LINES = 12
#: Worst edges drawn on top of the bands in summary mode.
WORST_EDGES = 3
#: Bytes of one time block read at a time.
BLOCK_BYTES = 64 * 2**20

class Series:
    """What the figures read from a run: times, ids, lazily read blocks, stop marker."""

    def __init__(self, run: RunFile, max_lines: int = MAX_LINES) -> None:
        self.run = run
        self.t = run.times
        self.ids = run.agent_ids
        self.edge_ids = run.edge_ids
        self.edges = run.edges
        self.status = run.status
        self.lines = self.ids.size <= max_lines
        self.edge_lines = self.edge_ids.size <= max_lines
        self.stop = None if self.status == "complete" else self.status
        sc = run.scenario
        self.scenario = sc
        n = int(run.attrs["n"])
        self.r = np.broadcast_to(np.asarray(sc.generator.safety_radius, float), (n,))
        self.R = np.broadcast_to(np.asarray(sc.generator.comm_radius, float), (n,))

    def unit(self, element: str, part: int = 0) -> str:
        """The unit of ``element`` (`RunFile.unit`) as a label shows it, " (rad/s)"
        (`display_unit`); "" where the file has none. ``part``: which of a list (the
        observer's three states)."""
        parts = self.run.unit(element).split(", ")
        shown = display_unit(parts[part] if part < len(parts) else "")
        return f" ({shown})" if shown else ""

    def read(self, element: str) -> np.ndarray:
        """Whole series ``element`` [T, m, …] (line mode: at most `MAX_LINES` columns)."""
        return self.run.value(element)[()]

    def blocks(self, element: str) -> list[slice]:
        """Time slices of ``element`` of about `BLOCK_BYTES` each."""
        ds = self.run.value(element)
        per = max(1, int(BLOCK_BYTES // max(1, ds.dtype.itemsize * int(np.prod(ds.shape[1:])))))
        return [slice(a, min(a + per, ds.shape[0])) for a in range(0, ds.shape[0], per)]

    def bands(self, element: str | tuple[str, ...], fn: Callable[..., np.ndarray]
              ) -> np.ndarray:
        """[5, T] min, 5 %, median, 95 %, max over recorded items of fn(*blocks) [t, m];
        ``element`` may name several series of one layout, read block by block together."""
        names = (element,) if isinstance(element, str) else element
        sets = [self.run.value(name) for name in names]
        out = np.empty((5, sets[0].shape[0]))
        for sl in self.blocks(names[0]):
            vals = fn(*(ds[sl] for ds in sets))
            out[:, sl] = np.nanpercentile(vals, [0, 5, 50, 95, 100], axis=1)
        return out


# ---------------------------------------------------------------------- drawing helpers


def _mark_stop(ax, s: Series) -> None:
    if s.stop is not None and s.t.size:
        ax.axvline(s.t[-1], color="red", ls=":", lw=1.2)
        ax.annotate("stopped", (s.t[-1], 1.0), xycoords=("data", "axes fraction"),
                    color="red", fontsize=7, ha="right", va="top")


def _band(ax, t: np.ndarray, b: np.ndarray, color: str = "C0", label: str = "") -> None:
    """Draw [5, T] percentiles: min–max and 5–95 % fills, and the median line."""
    ax.fill_between(t, b[0], b[4], color=color, alpha=0.18, lw=0,
                    label=f"{label} min–max".strip())
    ax.fill_between(t, b[1], b[3], color=color, alpha=0.35, lw=0,
                    label=f"{label} 5–95 %".strip())
    ax.plot(t, b[2], color=color, lw=1.2, label=f"{label} median".strip())


def _log_axis(ax, *values: np.ndarray) -> None:
    """A log y axis that starts where the data does: half the smallest positive value
    (exact zeros, such as x̂_1(0) − q(0), are not drawn on a log axis)."""
    ax.set_yscale("log")
    positive = [v[np.isfinite(v) & (v > 0)] for v in values]
    positive = [v for v in positive if v.size]
    if positive:
        ax.set_ylim(bottom=0.5 * float(min(v.min() for v in positive)))


def _legend(ax, many: bool = False) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, ncol=2 if many else 1, loc="best")


def _decorate(ax, s: Series, legend: bool = True, many: bool = False) -> None:
    """What every time axis gets: a grid, the stop marker, and (optionally) a legend."""
    ax.grid(alpha=0.3)
    _mark_stop(ax, s)
    if legend:
        _legend(ax, many=many)


def _agent_axes(fig_name: str, s: Series, element: str | tuple[str, ...],
                ylabel: str, pick: Callable[..., np.ndarray], log: bool = False,
                overlay: Callable | None = None):
    """Stacked axes, one per component (a joint, or a coordinate of R^d): a line per agent
    or the bands.

    ``pick(*blocks, k)`` gives the [t, a] values of component k from the blocks of the
    series named by ``element`` (one name, or several read together). ``ylabel`` is
    formatted per component with ``{k}`` (the joint, from 1) and ``{x}`` (x, y, z).
    """
    names = (element,) if isinstance(element, str) else element
    plt = pyplot()
    components = s.run.value(names[0]).shape[-1]
    fig, axes = plt.subplots(components, 1, figsize=(8, 3 * components), sharex=True,
                             squeeze=False)
    axes = axes[:, 0]
    whole = [s.read(name) for name in names] if s.lines else []  # read once for both axes
    for k, ax in enumerate(axes):
        if s.lines:
            vals = pick(*whole, k)  # [T, m]
            for c, aid in enumerate(s.ids):
                ax.plot(s.t, vals[:, c], color=f"C{c % 10}", lw=1.1, label=f"agent {aid}")
                if overlay is not None:
                    overlay(ax, c, k)
        else:
            _band(ax, s.t, s.bands(names, lambda *blk, k=k: pick(*blk, k)))
            if overlay is not None:
                overlay(ax, None, k)
        if log:
            ax.set_yscale("log")
        ax.set_ylabel(ylabel.format(k=k + 1, x="xyz"[k] if k < 3 else f"{k + 1}"))
        _decorate(ax, s, many=s.lines and s.ids.size > 4)
    axes[-1].set_xlabel("time t (s)")
    _title(fig, fig_name, s)
    return fig


def _title(fig, name: str, s: Series) -> None:
    num, title = FIGURES[name]
    if num == 0:
        extra = f"  [{s.stop}]" if s.stop else ""
        fig.suptitle(f"{title}{extra}", fontsize=10)
        fig.tight_layout()
        return
    extra = f"  [{s.stop}]" if s.stop else ""
    mode = "" if s.lines else f" — bands over {s.ids.size} recorded agents"
    fig.suptitle(f"Fig. {num}: {title}{mode}{extra}", fontsize=10)
    fig.tight_layout()


# ---------------------------------------------------------------------- the figures


def _labels(ax, p: np.ndarray, ids: np.ndarray, color: str, r: float) -> None:
    """Agent ids beside the points p [m, 2], pushed away from their centroid; agents closer
    than ``r`` share one label ("1, 3") instead of overlapping."""
    centre = p.mean(axis=0)
    done: set[int] = set()
    for c in range(len(ids)):
        if c in done:
            continue
        group = [d for d in range(len(ids)) if d not in done
                 and np.linalg.norm(p[d] - p[c]) < r]
        done.update(group)
        away = p[c] - centre
        norm = np.linalg.norm(away)
        offset = away / norm if norm > 0 else np.array([0.0, 1.0])
        ax.annotate(", ".join(str(int(ids[d])) for d in group), p[c], fontsize=8,
                    color=color, xytext=tuple(12 * offset), textcoords="offset points",
                    ha="center", va="center")


def fig2_trajectories(s: Series):
    """The formation at t = 0 (open markers, dashed edges) and at t = T (filled markers,
    solid edges, safety circles r_i), with the paths between them; agents that end on
    one point stay visible as concentric markers and share a label. A formation in space
    (d = 3) is drawn in a 3-D view beside its three projections (`_fig2_in_space`)."""
    plt = pyplot()
    ds = s.run.position("virtual")
    if ds.shape[-1] > 2:
        return _fig2_in_space(s, ds)
    fig, ax = plt.subplots(figsize=(7, 6.5))
    T = s.t.size
    if s.lines and T:
        _planar_paths(ax, ds[()], s, (0, 1), legend=True)
    elif T:
        snapshots = [(s.t[idx], ds[idx]) for idx in sorted({0, T - 1})]
        window = _long_window(snapshots[-1][1])
        if window is not None:  # a strip: the whole not to scale, and a window to scale
            fig.clear()
            ax, zoom = fig.subplots(2, 1)
            zoom.set_title(f"a window of the formation at equal scale ({window[1]:.3g} m of "
                           f"its {window[2]:.3g} m)", fontsize=8)
        for m, (t, p) in enumerate(snapshots):
            ax.scatter(p[:, 0], p[:, 1], s=2, color=f"C{m}", label=f"t = {t:.3g} s")
            if window is not None:
                inside = p[:, window[0]] <= p[:, window[0]].min() + window[1]
                zoom.scatter(p[inside, 0], p[inside, 1], s=6, color=f"C{m}")
        if window is not None:
            ax.set_title("not to scale", fontsize=8)
            zoom.set_aspect("equal", adjustable="datalim")
            zoom.set_xlabel("x (m)")
            zoom.set_ylabel("y (m)")
            zoom.grid(alpha=0.3)
            return _finish_fig2(fig, ax, s)
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    return _finish_fig2(fig, ax, s)


#: The coordinates' names, by index.
AXES = "xyz"


def _edge_styles(samples: int) -> tuple[tuple[int, str, float], ...]:
    """Fig. 2's two formations: (sample index, line style, width) at the start and end."""
    return ((0, "--", 0.8), (samples - 1, "-", 1.3))


def _recorded_edges(s: Series) -> list[tuple[int, int]]:
    """The edges whose two ends are recorded, as column pairs of the recorded agents."""
    rec = set(s.ids.tolist())
    return [(int(np.searchsorted(s.ids, i)), int(np.searchsorted(s.ids, j)))
            for i, j in s.edges if i in rec and j in rec]


def _planar_paths(ax, phi: np.ndarray, s: Series, plane: tuple[int, int],
                  legend: bool) -> None:
    """Fig. 2 of the recorded agents on the plane of coordinates ``plane`` of φ [T, k, d]
    (m): edges at the start (dashed) and the end (solid), paths, markers, the safety
    circles at the end (a sphere's outline in a projection is its circle), id labels; the
    legend's entries on the panel that has ``legend``."""
    from matplotlib.patches import Circle

    phi = phi[..., list(plane)]
    first, last = phi[0], phi[-1]
    for idx, style, width in _edge_styles(phi.shape[0]):
        for a, b in _recorded_edges(s):
            ax.plot(phi[idx, [a, b], 0], phi[idx, [a, b], 1], color="0.35", lw=width,
                    ls=style, zorder=1)
    size = np.linspace(11, 5, max(2, s.ids.size))  # first agents largest: stacks show
    for c, aid in enumerate(s.ids):
        color = f"C{c % 10}"
        ax.plot(phi[:, c, 0], phi[:, c, 1], color=color, lw=0.9, alpha=0.6, zorder=2,
                label=f"agent {aid}" if legend else None)
        ax.plot(*first[c], "o", mfc="white", mec=color, mew=1.5, ms=size[c], zorder=3)
        ax.plot(*last[c], "o", color=color, ms=size[c], zorder=4)
        ax.add_patch(Circle(last[c], s.r[aid], fill=False, color=color, lw=0.8, zorder=2))
    r_min = float(np.min(s.r[s.ids]))
    _labels(ax, first, s.ids, "0.25", r_min / 2)
    _labels(ax, last, s.ids, "k", r_min / 2)
    if legend:
        ax.plot([], [], "o", mfc="white", mec="0.3", ls="--", color="0.35",
                label="t = 0 (edges dashed)")
        ax.plot([], [], "o", color="0.3", ls="-", label=f"t = {s.t[-1]:.3g} s (edges solid)")
        ax.plot([], [], color="0.3", lw=0.8, label="safety circle r_i at the end")
        R = float(np.min(s.R[s.ids]))
        ax.text(0.99, 0.01, f"communication radius R_i ≥ {R:g} m", transform=ax.transAxes,
                fontsize=7, ha="right", va="bottom", color="0.3")


#: Fig. 2 in space: the panels' planes (coordinate pairs) after the 3-D view.
PROJECTIONS = ((0, 1), (0, 2), (1, 2))


def equal_view(view, points: np.ndarray, fontsize: float | None = None) -> None:
    """Give a 3-D axes ``view`` one scale on x, y and z around ``points`` [k, 3] (m), a
    cube's box and the axes' labels."""
    low, high = points.min(axis=0), points.max(axis=0)
    centre, half = (low + high) / 2, max(float((high - low).max()) / 2, 1e-9) * 1.05
    for k, name in enumerate(AXES):
        getattr(view, f"set_{name}lim")(centre[k] - half, centre[k] + half)
        getattr(view, f"set_{name}label")(f"{name} (m)", fontsize=fontsize)
    view.set_box_aspect((1, 1, 1))


def _fig2_in_space(s: Series, ds):
    """Fig. 2 of a formation in space: a 3-D view (top left, equal scale on the three
    axes) and the x–y, x–z and y–z projections, each with the start and end formations
    and the paths of the recorded agents (with many agents: the start and end points)."""
    plt = pyplot()
    fig = plt.figure(figsize=(10, 9))
    view = fig.add_subplot(2, 2, 1, projection="3d")
    view.set_title("3-D view", fontsize=8)
    planes = [fig.add_subplot(2, 2, k + 2) for k in range(len(PROJECTIONS))]
    T = s.t.size
    phi = ds[()] if (s.lines and T) else None
    if phi is not None:
        for idx, style, width in _edge_styles(T):
            for a, b in _recorded_edges(s):
                view.plot(*phi[idx, [a, b]].T, color="0.35", lw=width, ls=style)
        for c in range(s.ids.size):
            color = f"C{c % 10}"
            view.plot(*phi[:, c].T, color=color, lw=0.9, alpha=0.6)
            view.scatter(*phi[0, c], facecolors="white", edgecolors=color, s=30)
            view.scatter(*phi[-1, c], color=color, s=30)
        for k, (ax, plane) in enumerate(zip(planes, PROJECTIONS, strict=True)):
            _planar_paths(ax, phi, s, plane, legend=k == 0)
        points = phi.reshape(-1, 3)
    elif T:
        points = np.concatenate([ds[0], ds[T - 1]])
        for m, idx in enumerate(sorted({0, T - 1})):
            p = ds[idx]
            view.scatter(*p.T, s=1, color=f"C{m}")
            for k, (ax, plane) in enumerate(zip(planes, PROJECTIONS, strict=True)):
                ax.scatter(p[:, plane[0]], p[:, plane[1]], s=2, color=f"C{m}",
                           label=f"t = {s.t[idx]:.3g} s" if k == 0 else None)
    else:
        points = np.zeros((1, 3))
    equal_view(view, points, fontsize=8)
    for ax, (a, b) in zip(planes, PROJECTIONS, strict=True):
        ax.set_title(f"{AXES[a]}-{AXES[b]} projection", fontsize=8)
        ax.set_aspect("equal", adjustable="datalim")
        ax.autoscale_view()
        ax.set_xlabel(f"{AXES[a]} (m)")
        ax.set_ylabel(f"{AXES[b]} (m)")
        ax.grid(alpha=0.3)
    if s.stop:
        planes[0].annotate(f"stopped at t = {s.t[-1]:.4g} s", (0.02, 0.02),
                           xycoords="axes fraction", color="red", fontsize=8)
    _legend(planes[0], many=s.lines and s.ids.size > 4)
    _title(fig, "fig2_trajectories", s)
    return fig


#: Above this ratio of the longer to the shorter side, Fig. 2 at equal aspect is a line.
ELONGATED = 6.0


def _long_window(p: np.ndarray) -> tuple[int, float, float] | None:
    """For positions ``p`` [n, 2] (m) of a long formation (a strip): the long axis, the
    length of a window ELONGATED times the short side, and the whole length; else None."""
    extent = np.maximum(p.max(axis=0) - p.min(axis=0), 1e-12)
    long_axis = int(np.argmax(extent))
    if extent[long_axis] < ELONGATED * extent[1 - long_axis]:
        return None
    return long_axis, ELONGATED * float(extent[1 - long_axis]), float(extent[long_axis])


def _finish_fig2(fig, ax, s: Series):
    """Fig. 2's labels, grid, stop mark, legend and title."""
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.3)
    if s.stop:
        ax.annotate(f"stopped at t = {s.t[-1]:.4g} s", (0.02, 0.02), xycoords="axes fraction",
                    color="red", fontsize=8)
    _legend(ax, many=s.lines and s.ids.size > 4)
    _title(fig, "fig2_trajectories", s)
    return fig


def fig3_edge_errors(s: Series):
    """ϖ_ij(t) between −h̲ ϱ_ij and h̄ ϱ_ij: a panel per edge, or normalised bands."""
    plt = pyplot()
    varpi = "observables/edges/squared_error"
    if s.edge_lines:
        k = s.edge_ids.size
        cols = 2 if k > 1 else 1
        rows = int(np.ceil(k / cols))
        fig, axes = plt.subplots(rows, cols, figsize=(8, 1.9 * rows + 1), sharex=True,
                                 squeeze=False)
        v = s.read(varpi)
        lo = s.read("observables/edges/lower_bound")
        hi = s.read("observables/edges/upper_bound")
        for c, e in enumerate(s.edge_ids):
            ax = axes.flat[c]
            i, j = s.edges[e]
            ax.plot(s.t, v[:, c], color="C0", lw=1.2, label=f"ϖ edge {e} ({i}-{j})")
            ax.plot(s.t, lo[:, c], color="k", ls="--", lw=0.8, label="−h̲ ϱ")
            ax.plot(s.t, hi[:, c], color="k", ls=":", lw=0.8, label="h̄ ϱ")
            # the upper bound is often 20× the lower: show the error, clip the bound
            top = max(float(np.nanmax(np.abs(v[:, c]))) * 1.5, float(np.nanmax(-lo[:, c])))
            ax.set_ylim(-1.1 * float(np.nanmax(-lo[:, c])), top)
            ax.set_ylabel("ϖ (m²)")
            _decorate(ax, s)
        for ax in axes.flat[k:]:
            ax.set_visible(False)
        for ax in axes[-1]:
            ax.set_xlabel("time t (s)")
    else:
        fig, ax = plt.subplots(figsize=(8, 5))
        ds_v = s.run.value(varpi)
        lo_ds = s.run.value("observables/edges/lower_bound")
        hi_ds = s.run.value("observables/edges/upper_bound")

        def normalised(sl: slice) -> np.ndarray:  # ν ∈ (−1, 1) inside the funnel
            v, lo, hi = ds_v[sl], -lo_ds[sl], hi_ds[sl]
            return np.where(v >= 0, v / hi, v / lo)

        b = np.empty((5, s.t.size))
        worst_margin = np.full(s.edge_ids.size, np.inf)
        for sl in s.blocks(varpi):
            nu = normalised(sl)
            b[:, sl] = np.nanpercentile(nu, [0, 5, 50, 95, 100], axis=1)
            worst_margin = np.minimum(worst_margin, np.nanmin(1 - np.abs(nu), axis=0))
        _band(ax, s.t, b, label="edges")
        worst = np.argsort(worst_margin)[:WORST_EDGES]
        cols = sorted(worst.tolist())
        vals = np.where(ds_v[:, cols] >= 0, ds_v[:, cols] / hi_ds[:, cols],
                        ds_v[:, cols] / -lo_ds[:, cols])
        for c, col in enumerate(cols):
            e = int(s.edge_ids[col])
            ax.plot(s.t, vals[:, c], lw=0.9, color=f"C{c + 1}",
                    label=f"edge {e} (margin {worst_margin[col]:.3g})")
        ax.axhline(1.0, color="k", ls=":", lw=0.8, label="funnel h̄ ϱ")
        ax.axhline(-1.0, color="k", ls="--", lw=0.8, label="funnel −h̲ ϱ")
        ax.set_ylabel("ϖ / (h̄ ϱ) above 0, ϖ / (h̲ ϱ) below")
        ax.set_xlabel("time t (s)")
        _decorate(ax, s)
    _title(fig, "fig3_edge_errors", s)
    return fig


def fig4_generator_controls(s: Series):
    return _agent_axes("fig4_generator_controls", s, "particles/virtual/velocity",
                       "ς_{x} (m/s)", lambda a, k: a[:, :, k])


def fig5_joint_tracking(s: Series):
    phi = s.read("particles/virtual/position") if s.lines else None

    def overlay(ax, c, k):
        if c is not None:
            ax.plot(s.t, phi[:, c, k], color=f"C{c % 10}", ls="--", lw=0.9)
        else:
            _band(ax, s.t, s.bands("particles/virtual/position", lambda a: a[:, :, k]),
                  color="C3", label="φ")

    fig = _agent_axes("fig5_joint_tracking", s, "particles/arms/joint_angle",
                      f"q_{{k}}{s.unit('particles/arms/joint_angle')}; φ_{{x}} (m) dashed",
                      lambda a, k: a[:, :, k], overlay=overlay)
    return fig


def fig6_surfaces(s: Series):
    rho = s.read("particles/arms/funnel") if s.lines else None

    def overlay(ax, c, k):
        if c is not None:
            ax.plot(s.t, rho[:, c, k], color=f"C{c % 10}", ls="--", lw=0.8)
            ax.plot(s.t, -rho[:, c, k], color=f"C{c % 10}", ls="--", lw=0.8)

    if s.lines:
        fig = _agent_axes("fig6_surfaces", s, "particles/arms/surface",
                          f"s_{{k}}{s.unit('particles/arms/surface')}, ±ϱ dashed",
                          lambda a, k: a[:, :, k], overlay=overlay)
        floor = float(np.nanmin(rho)) if rho.size else 1.0
        for ax in fig.axes:  # ϱ falls from ϱ_0 ≥ 6 to ϱ_∞: a linear axis hides the late s
            lim = max(float(np.nanmax(np.abs(line.get_ydata()))) for line in ax.get_lines()
                      if line.get_linestyle() == "-")
            ax.set_yscale("symlog", linthresh=0.1 * floor)
            ax.set_ylim(-1.3 * lim, 1.3 * lim)
        fig.axes[0].set_title(f"symmetric log axis, linear within ±{0.1 * floor:.2g}",
                              fontsize=7, loc="right")
        return fig
    fig = _agent_axes("fig6_surfaces", s, ("particles/arms/surface", "particles/arms/funnel"),
                      "s_{k} / ϱ_{k}", lambda a, r, k: a[:, :, k] / r[:, :, k],
                      overlay=lambda ax, c, k: (ax.axhline(1, color="k", ls="--", lw=0.8),
                                                ax.axhline(-1, color="k", ls="--", lw=0.8)))
    return fig


def fig7_joint_velocities(s: Series):
    return _agent_axes("fig7_joint_velocities", s, "particles/arms/joint_rate",
                       f"q̇_{{k}}{s.unit('particles/arms/joint_rate')}", lambda a, k: a[:, :, k])


def fig8_observer_errors(s: Series):
    """|x̂_k − x_k| for k = 1, 2, 3 (rows), one column per joint (m), log scale."""
    plt = pyplot()
    obs = s.run.value("particles/arms/observer")
    order, joints = obs.shape[2], obs.shape[3]
    fig, axes = plt.subplots(order, joints, figsize=(4.5 * joints, 7.5), sharex=True,
                             squeeze=False)
    units = [s.unit("particles/arms/observer", k) for k in range(3)]
    word = coordinates(s.scenario.arms)
    true = ("particles/arms/joint_angle", "particles/arms/joint_rate", "particles/arms/disturbance")
    for k in range(order):
        x = s.run.value(true[k])
        for j in range(joints):
            ax = axes[k, j]
            if s.lines:
                err = np.abs(obs[:, :, k, j] - x[:, :, j])
                drawn = np.where(err > 0, err, np.nan)
                for c, aid in enumerate(s.ids):
                    ax.plot(s.t, drawn[:, c], color=f"C{c % 10}", lw=1.0, label=f"agent {aid}")
            else:
                b = np.empty((5, s.t.size))
                for sl in s.blocks("particles/arms/observer"):
                    err = np.abs(obs[sl, :, k, j] - x[sl, :, j])
                    b[:, sl] = np.nanpercentile(err, [0, 5, 50, 95, 100], axis=1)
                drawn = np.where(b > 0, b, np.nan)
                _band(ax, s.t, drawn)
            tol = s.scenario.metrics.observer_tol[k]
            ax.axhline(tol, color="k", ls=":", lw=0.8, label=f"tol {tol:g}")
            _log_axis(ax, drawn, np.array([tol]))
            ax.set_ylabel(f"|x̂_{k + 1} − x_{k + 1}|{units[k]}")
            ax.set_title(f"{word} {j + 1}", fontsize=8)
            _decorate(ax, s, legend=k == 0 and j == 0, many=s.lines and s.ids.size > 4)
    for ax in axes[-1]:
        ax.set_xlabel("time t (s)")
    _title(fig, "fig8_observer_errors", s)
    return fig


def fig9_torques(s: Series):
    return _agent_axes("fig9_torques", s, "particles/arms/torque",
                       f"τ_{{k}}{s.unit('particles/arms/torque')}", lambda a, k: a[:, :, k])


def summary(s: Series):
    """The per-sample summaries the writer keeps for *all* agents and edges (any n, any
    decimation): both funnel margins, the worst formation and tracking errors, and the
    worst observer error per state."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    base = "observables/summary/"
    rows = (("generator_margin_min", "min generator funnel margin", False),
            ("tracking_margin_min", "min tracking funnel margin 1 − |s|/ϱ", False),
            ("formation_error_max", "max |‖φ_i − φ_j‖ − Δ_ij| (m)", True))
    for ax, (name, label, log) in zip(axes.flat[:3], rows, strict=True):
        values = s.run.value(base + name)[()]
        ax.plot(s.t, values, color="C0", lw=1.2, label=label)
        if not log:
            ax.axhline(0.0, color="k", ls="--", lw=0.8, label="funnel boundary")
        else:
            _log_axis(ax, values)
        ax.set_ylabel(label)
    ax = axes.flat[3]
    obs = s.run.value(base + "observer_error_max")[()]
    drawn = np.where(obs > 0, obs, np.nan)
    for k in range(3):
        ax.plot(s.t, drawn[:, k], color=f"C{k}", lw=1.1,
                label=f"max |x̂_{k + 1} − x_{k + 1}|{s.unit('particles/arms/observer', k)}")
    _log_axis(ax, drawn)
    ax.set_ylabel("observer error")
    for ax in axes.flat:
        _decorate(ax, s)
    for ax in axes[-1]:
        ax.set_xlabel("time t (s)")
    _title(fig, "summary", s)
    return fig


DRAW = {
    "fig2_trajectories": fig2_trajectories,
    "fig3_edge_errors": fig3_edge_errors,
    "fig4_generator_controls": fig4_generator_controls,
    "fig5_joint_tracking": fig5_joint_tracking,
    "fig6_surfaces": fig6_surfaces,
    "fig7_joint_velocities": fig7_joint_velocities,
    "fig8_observer_errors": fig8_observer_errors,
    "fig9_torques": fig9_torques,
    "summary": summary,
}


def available(run: RunFile) -> list[str]:
    """The figures whose series the file holds (``record.agents/edges = "none"`` drops some)."""
    have = set(run.elements())
    return [name for name in FIGURES if NEEDS[name] in have]


def draw(run: RunFile, max_lines: int = MAX_LINES, only: list[str] | None = None) -> dict:
    """name → matplotlib Figure for every name of `FIGURES` the file can give (or ``only``
    those; asking for one whose series were not recorded is an error)."""
    s = Series(run, max_lines)
    if s.t.size == 0:
        raise RunFileError(f"{run.path}: no samples recorded, nothing to draw")
    names = only if only is not None else available(run)
    unknown = sorted(set(names) - set(FIGURES))
    if unknown:
        raise ScenarioError("figure", unknown[0], f"one of {', '.join(FIGURES)}")
    missing = [name for name in names if NEEDS[name] not in set(run.elements())]
    if missing:
        raise RunFileError(f"{run.path}: {missing[0]} needs {NEEDS[missing[0]]}, which this "
                           "run did not record (record.agents / record.edges)")
    figs: dict = {}
    try:
        for name in names:
            figs[name] = DRAW[name](s)
    except BaseException:  # none left open in pyplot by a figure that failed
        plt = pyplot()
        for fig in figs.values():
            plt.close(fig)
        raise
    return figs


def save(figs: dict, out: str | Path | OwnedFolder, formats: tuple[str, ...] = ("png",),
         dpi: int = 120, under: str = "") -> list[Path]:
    """Write each figure as ``<name>.<fmt>`` into the folder ``out`` (in its subfolder
    ``under``), each through the folder's guard (`OwnedFolder`: never over a file it did
    not write, never a partial file under the final name); closes them; returns the paths."""
    plt = pyplot()
    paths = []

    def rel(name: str, fmt: str) -> str:
        return f"{under}/{name}.{fmt}" if under else f"{name}.{fmt}"

    try:
        folder = out if isinstance(out, OwnedFolder) else OwnedFolder(out, "plot")
        for name in figs:  # every refusal before the first figure is written
            for fmt in formats:
                folder.claim(rel(name, fmt))
        for name, fig in figs.items():
            for fmt in formats:
                # fixed metadata: the same run gives the same bytes
                meta = {"Software": None} if fmt == "png" else {
                    "Creator": None, "Producer": None, "CreationDate": None}
                with folder.write(rel(name, fmt)) as tmp:
                    fig.savefig(tmp, dpi=dpi, metadata=meta, format=fmt)
                paths.append(folder.path / rel(name, fmt))
    finally:  # written or refused, the figures are closed (pyplot keeps them otherwise)
        for fig in figs.values():
            plt.close(fig)
    return paths


def plot_run(path: str | Path, out: str | Path, pdf: bool = False, max_lines: int = MAX_LINES,
             only: list[str] | None = None) -> tuple[list[Path], str]:
    """Draw the counterparts of the paper's Figures 2–9 and the summaries of a run file.

    Up to ``max_lines`` recorded agents or edges each gets a line; above, min–max and 5–95 %
    bands with the median. The file is read in time blocks.

    Parameters
    ----------
    path : str or Path
        The run file.
    out : str or Path
        The folder to write into (created).
    pdf : bool
        Write each figure as PDF too.
    max_lines : int
        Most agents or edges drawn one line each.
    only : list of str, optional
        Names of the figures to draw (``fig2_trajectories`` …, ``summary``); default all.

    Returns
    -------
    paths : list of Path
        The images written.
    status : str
        The run's status (a stopped run is drawn to its last sample and marked).

    Examples
    --------
    >>> from engine import build_problem, load_scenario, simulate
    >>> _ = simulate(build_problem(load_scenario("paper", {"run.t_end": 0.2})),
    ...              out="example.h5", overwrite=True)
    >>> from engine.analysis.figures import plot_run
    >>> paths, status = plot_run("example.h5", "example_figures", only=["fig2_trajectories"])
    >>> [p.name for p in paths], status
    (['fig2_trajectories.png'], 'complete')
    """
    from ..io.reader import open_run

    folder = OwnedFolder(out, "plot")
    with open_run(path) as run:
        try:
            figs = draw(run, max_lines=max_lines, only=only)
        except (OSError, RuntimeError) as exc:  # a chunk that fails its checksum
            raise RunFileError(f"{path}: corrupt data ({str(exc).split('(')[0].strip()}); "
                               "`ppc-swarm inspect` names the dataset") from None
        return save(figs, folder, ("png", "pdf") if pdf else ("png",)), run.status

