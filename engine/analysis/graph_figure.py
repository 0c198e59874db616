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
        The problem whose φ* [n, 2] (m) and edges are drawn.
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
    from matplotlib.collections import LineCollection

    pos = prob.target if prob.target is not None else prob.initial.phi
    segs = np.stack([pos[prob.edges.ends[:, 0]], pos[prob.edges.ends[:, 1]]], axis=1)
    fig, ax = plt.subplots(figsize=(7, 6))
    lines = LineCollection(segs, array=prob.edges.delta, cmap="viridis", linewidths=1.2)
    ax.add_collection(lines)
    ax.scatter(pos[:, 0], pos[:, 1], s=8, c="k", zorder=3)
    ax.autoscale()
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{prob.name}: n = {prob.n}, l = {prob.l}")
    fig.colorbar(lines, ax=ax, label="desired distance Δ_ij (m)")
    fig.tight_layout()
    try:
        with staged(out, overwrite) as tmp:
            fig.savefig(tmp, dpi=120, format=fmt)
    finally:
        plt.close(fig)
