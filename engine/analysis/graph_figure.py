"""The figure of a formation graph (`ppc-swarm graph show`; the ``plot`` extra)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ScenarioError
from ..problem import Problem
from .mpl import image_format, pyplot

#: Drawing more edges than this gives an unreadable picture; `graph show` refuses.
MAX_DRAWN_EDGES = 20000


def draw_graph(prob: Problem, out: str | Path, overwrite: bool = False) -> None:
    """Draw a problem's target formation, edges coloured by their desired length.

    Parameters
    ----------
    prob : Problem
        The problem whose φ* [n, d] (m) and edges are drawn: in the plane, or in space
        (d = 3) as a 3-D view beside its x–y, x–z and y–z projections.
    out : str or Path
        The image to write; its suffix names the format (``.png``, ``.pdf``, ``.svg``).
    overwrite : bool
        Replace an existing image of ours at ``out``.

    Raises
    ------
    ScenarioError
        A graph with too many edges to draw.

    Examples
    --------
    >>> from engine import build_problem, load_scenario
    >>> from engine.analysis.graph_figure import draw_graph
    >>> draw_graph(build_problem(load_scenario("sheet", {"graph.n": 200})), "sheet.png",
    ...            overwrite=True)
    """
    if prob.l > MAX_DRAWN_EDGES:
        raise ScenarioError("graph.n", prob.n,
                            f"too large to draw ({prob.l} edges > {MAX_DRAWN_EDGES}); "
                            "use a smaller --set graph.n")
    from ..io.paths import new_output_file, staged

    out = new_output_file(out, overwrite)
    plt = pyplot()
    fmt = image_format(out)
    pos = prob.target if prob.target is not None else prob.initial.phi  # [n, d]
    ends = prob.edges.ends
    if pos.shape[1] == 2:
        fig, ax = plt.subplots(figsize=(7, 6))
        lines = _edges(ax, pos, ends, prob.edges.delta)
        ax.set_title(f"{prob.name}: n = {prob.n}, l = {prob.l}")
        bar = fig.colorbar(lines, ax=ax, label="desired distance Δ_ij (m)")
    else:  # in space: a 3-D view and the three projections (as Fig. 2 in space)
        from mpl_toolkits.mplot3d.art3d import Line3DCollection

        from .figures import AXES, PROJECTIONS, equal_view

        fig = plt.figure(figsize=(10, 9), layout="constrained")
        view = fig.add_subplot(2, 2, 1, projection="3d")
        lines = Line3DCollection(np.stack([pos[ends[:, 0]], pos[ends[:, 1]]], axis=1),
                                 array=prob.edges.delta, cmap="viridis", linewidths=1.0)
        view.add_collection3d(lines)
        view.scatter(*pos.T, s=8, c="k")
        equal_view(view, pos)
        view.set_title("3-D view", fontsize=9)
        for k, (a, b) in enumerate(PROJECTIONS):
            ax = fig.add_subplot(2, 2, k + 2)
            _edges(ax, pos[:, [a, b]], ends, prob.edges.delta, (AXES[a], AXES[b]))
            ax.set_title(f"{AXES[a]}-{AXES[b]} projection", fontsize=9)
        fig.suptitle(f"{prob.name}: n = {prob.n}, l = {prob.l}, in R^3")
        bar = fig.colorbar(lines, ax=fig.axes, label="desired distance Δ_ij (m)", shrink=0.6)
    bar.formatter.set_useOffset(False)  # equal Δ (unit edges) read as themselves
    if pos.shape[1] == 2:
        fig.tight_layout()
    try:
        with staged(out, overwrite) as tmp:
            fig.savefig(tmp, dpi=120, format=fmt)
    finally:
        plt.close(fig)


def _edges(ax, pos: np.ndarray, ends: np.ndarray, delta: np.ndarray,
           names: tuple[str, str] = ("x", "y")):
    """Draw the edges ``ends`` [l, 2] between points ``pos`` [n, 2] (m) on ``ax``, coloured
    by Δ [l] (m), and the points; equal scale. Returns the edges' collection."""
    from matplotlib.collections import LineCollection

    lines = LineCollection(np.stack([pos[ends[:, 0]], pos[ends[:, 1]]], axis=1), array=delta,
                           cmap="viridis", linewidths=1.2)
    ax.add_collection(lines)
    ax.scatter(pos[:, 0], pos[:, 1], s=8, c="k", zorder=3)
    ax.autoscale()
    ax.set_aspect("equal")
    ax.set_xlabel(f"{names[0]} (m)")
    ax.set_ylabel(f"{names[1]} (m)")
    return lines
