"""What the viewer shows, read from a run file chunk by chunk (`ppc-swarm view`).

`RunView` answers the viewer's questions — the formation at one sample, one agent's or one
edge's series, the summaries over time, the edge closest to its funnel — each from the
datasets it needs and, for one sample, from the chunks holding that sample only. It opens
the file read-only (h5py mode ``"r"``; a live writer's file in SWMR mode), never writes,
and `refresh` sees the samples a live writer has appended since.

Nothing here imports a plotting library: the data layer is tested on its own.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import RunFileError
from ...io.layout import CLOCK, display_unit
from ...io.reader import RunFile, open_run
from ..drawn_edges import EDGE_FUNNEL, DrawnEdges


@dataclass(frozen=True)
class Snapshot:
    """The formation at one sample."""

    k: int  #: sample index
    t: float  #: time (s)
    ids: np.ndarray  #: [m] recorded agent ids
    xy: np.ndarray  #: [m, 2] x and y of φ (m); a formation in space is seen from above
    edge_ids: np.ndarray  #: [e] ids of the drawn edges (both ends recorded)
    segments: np.ndarray  #: [e, 4] x0, y0, x1, y1 of each drawn edge (m)
    margin: np.ndarray  #: [e] generator-funnel margin (1 centre, 0 boundary; NaN unknown)


@dataclass(frozen=True)
class AgentSeries:
    """One agent's recorded series over every sample."""

    agent: int
    t: np.ndarray  #: [T] (s)
    phi: np.ndarray  #: [T, d] virtual position φ (m)
    q: np.ndarray  #: [T, m] joint coordinates (`q_unit`)
    s: np.ndarray  #: [T, m] tracking surface (`s_unit`); empty [T, 0] when not recorded
    rho: np.ndarray  #: [T, m] tracking funnel ϱ (`s_unit`); empty [T, 0] when not recorded
    q_unit: str  #: q's unit as a label shows it ("m" for a point mass; "" mixed)
    s_unit: str  #: the unit of s and ϱ, likewise


@dataclass(frozen=True)
class EdgeSeries:
    """One edge's recorded funnel series over every sample."""

    edge: int
    ends: tuple[int, int]  #: agent ids
    t: np.ndarray  #: [T] (s)
    error: np.ndarray  #: [T] ϖ = ‖φ_i − φ_j‖² − Δ² (m²)
    lower: np.ndarray  #: [T] −h̲ ϱ_ij (m²)
    upper: np.ndarray  #: [T] h̄ ϱ_ij (m²)


class RunView:
    """A run file opened for the viewer (read-only); close it, or use it as a context manager.

    Parameters
    ----------
    path : str or Path
        A run file that records agents.

    Raises
    ------
    RunFileError
        A missing, foreign or damaged file, or one that records no agents.

    Examples
    --------
    >>> from engine import build_problem, load_scenario, open_run, simulate
    >>> _ = simulate(build_problem(load_scenario("paper", {"run.t_end": 0.2})),
    ...              out="example.h5", overwrite=True)
    >>> from engine.analysis.view.data import RunView
    >>> with RunView("example.h5") as view:
    ...     edge, margin = view.worst_edge(view.worst_sample())
    ...     view.snapshot(0).xy.shape, view.agent(2).q.shape, 0 < margin < 1
    ((4, 2), (21, 2), True)
    """

    def __init__(self, path: str | Path) -> None:
        self.run: RunFile = open_run(path)
        try:
            self.run.require_agents("view")
            self.ids = self.run.agent_ids
            self.edge_ids = self.run.edge_ids
            self._elements = set(self.run.elements())
            self.has_surface = {"particles/arms/surface",
                                "particles/arms/funnel"} <= self._elements
            self._drawn = DrawnEdges(self.run)
            self.has_funnel = self._drawn.ok
        except BaseException:
            self.run.close()
            raise

    def __enter__(self) -> RunView:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Close the file."""
        self.run.close()

    # ------------------------------------------------------------------ the whole run

    @property
    def path(self) -> Path:
        return self.run.path

    @property
    def samples(self) -> int:
        """Samples written so far."""
        return int(self.run.times.size)

    @property
    def times(self) -> np.ndarray:
        """[T] sample times (s)."""
        return self.run.times

    @property
    def dimension(self) -> int:
        """d of φ (2 in the plane, 3 in space)."""
        return int(self.run.position("virtual").shape[-1])

    def refresh(self) -> int:
        """See what a live writer appended (SWMR); returns the sample count."""
        self.run.refresh()
        return self.samples

    def describe(self) -> str:
        """One line: file, scenario, sizes, status."""
        a = self.run.attrs
        return (f"{self.path.name}: scenario {self.run.scenario.name}, n = {int(a['n'])}, "
                f"l = {int(a['l'])}, {self.ids.size} agents and {self.edge_ids.size} edges "
                f"recorded, {self.samples} samples, status {self.run.status}")

    def summaries(self) -> dict[str, np.ndarray]:
        """name → [T] per-sample summary (the worst margins, errors) over every sample."""
        out = {}
        for name in ("generator_margin_min", "tracking_margin_min", "formation_error_max",
                     "tracking_error_max"):
            element = f"observables/summary/{name}"
            if element in self._elements:
                out[name] = self.run.value(element)[()]
        return out

    # ------------------------------------------------------------------ one sample

    def _sample(self, k: int) -> int:
        if not 0 <= k < self.samples:
            raise RunFileError(f"{self.path}: sample {k} is not in 0..{self.samples - 1}")
        return int(k)

    def snapshot(self, k: int) -> Snapshot:
        """The formation at one sample: reads that sample of φ and of the edge series only.

        Parameters
        ----------
        k : int
            The sample index.

        Returns
        -------
        Snapshot
            Agent ids, x-y positions [m, 2] (m), the drawn edges' ends [e, 4] and margins [e].
        """
        k = self._sample(k)
        xy = np.asarray(self.run.position("virtual")[k][:, :2], dtype=float)
        d = self._drawn
        return Snapshot(k, float(self.run.h5[f"{CLOCK}/time"][k]), self.ids, xy, d.ids,
                        np.hstack([xy[d.cols[:, 0]], xy[d.cols[:, 1]]]), d.margin(k))

    def margins(self, k: int) -> np.ndarray:
        """[e] the drawn edges' funnel margins at sample ``k`` (NaN without edge series)."""
        return self._drawn.margin(self._sample(k))

    def worst_edge(self, k: int) -> tuple[int, float] | None:
        """The drawn edge closest to its funnel at one sample.

        Parameters
        ----------
        k : int
            The sample index.

        Returns
        -------
        tuple of (int, float) or None
            The edge id and its margin (1 centre, 0 boundary); None without edge series.
        """
        m = self.margins(k)
        if not m.size or not np.isfinite(m).any():
            return None
        c = int(np.nanargmin(m))
        return int(self._drawn.ids[c]), float(m[c])

    def worst_sample(self) -> int:
        """The sample at which the smallest generator margin over all edges is smallest.

        Returns
        -------
        int
            The sample index (0 without summaries).
        """
        element = "observables/summary/generator_margin_min"
        if element not in self._elements:
            return 0
        s = self.run.value(element)[()]
        return int(np.nanargmin(s)) if np.isfinite(s).any() else 0

    def nearest_agent(self, k: int, x: float, y: float) -> int:
        """The recorded agent nearest to (x, y) at sample ``k`` (a click on the picture)."""
        from scipy.spatial import cKDTree

        xy = self.run.position("virtual")[self._sample(k)][:, :2]
        return int(self.ids[int(cKDTree(xy).query([x, y])[1])])

    # ------------------------------------------------------------------ one agent or edge

    def agent(self, agent: int) -> AgentSeries:
        """One agent's φ, q, s and ϱ over every sample (its columns only).

        Parameters
        ----------
        agent : int
            The 0-based agent id.

        Returns
        -------
        AgentSeries
            t [T] (s), φ [T, d] (m), q [T, m], s and ϱ [T, m], in the units the file
            wrote for the run's plants (rad and rad/s for arms, m and m/s for point masses).

        Raises
        ------
        RunFileError
            An agent that was not recorded.
        """
        if agent not in set(self.ids.tolist()):
            raise RunFileError(f"agent {agent} was not recorded (recorded: {self.ids.size} "
                               f"agents, ids {int(self.ids.min())}..{int(self.ids.max())})")
        sel = [agent]
        t = self.times
        phi = self.run.select("particles/virtual/position", agents=sel)[:, 0]
        q = self.run.select("particles/arms/joint_angle", agents=sel)[:, 0]
        if self.has_surface:
            s = self.run.select("particles/arms/surface", agents=sel)[:, 0]
            rho = self.run.select("particles/arms/funnel", agents=sel)[:, 0]
        else:
            s = rho = np.zeros((t.size, 0))
        return AgentSeries(agent, t, phi, q, s, rho,
                           display_unit(self.run.unit("particles/arms/joint_angle")),
                           display_unit(self.run.unit("particles/arms/surface")))

    def edge(self, edge: int) -> EdgeSeries:
        """One edge's error ϖ and its funnel bounds over every sample.

        Parameters
        ----------
        edge : int
            The 0-based edge id.

        Returns
        -------
        EdgeSeries
            t [T] (s), ϖ, −h̲ϱ and h̄ϱ [T] (m²), and its two agents.

        Raises
        ------
        RunFileError
            An edge that was not recorded, or a file without edge funnel series.
        """
        if not self.has_funnel:
            raise RunFileError(f"{self.path}: records no edge funnel series")
        if edge not in set(self.edge_ids.tolist()):
            raise RunFileError(f"edge {edge} was not recorded (recorded: {self.edge_ids.size} "
                               "edges)")
        i, j = (int(v) for v in self.run.edges[edge])
        err, lo, hi = (self.run.select(name, agents=[edge])[:, 0] for name in EDGE_FUNNEL)
        return EdgeSeries(edge, (i, j), self.times, err, lo, hi)


def parse_pick(text: str) -> tuple[str, int] | None:
    """A search box's text as ("agent" | "edge", id): "12" or "agent 12" picks an agent,
    "edge 5" or "e5" an edge; None for anything else (ids in ASCII digits only)."""
    m = re.fullmatch(r"\s*(?:(agent|edge|a|e)\s*)?#?\s*([0-9]+)\s*", text.lower())
    if m is None:
        return None
    kind = {"a": "agent", "e": "edge", None: "agent"}.get(m.group(1), m.group(1))
    return kind, int(m.group(2))
