"""The recorded edges whose two ends are recorded agents, and their generator-funnel
margins at one sample: what `animate` and the viewer draw.

The margin of an edge is min((ϖ − lo)/(−lo), (hi − ϖ)/hi) with lo = −h̲ϱ, hi = h̄ϱ:
1 at the funnel's centre, 0 on its boundary (docs/model.md §5.1).
"""

from __future__ import annotations

import numpy as np

from ..io.reader import RunFile

#: The edge series a funnel margin is computed from (docs/output.md).
EDGE_FUNNEL = ("observables/edges/squared_error", "observables/edges/lower_bound",
               "observables/edges/upper_bound")


class DrawnEdges:
    """The drawable edges of a run file: ``rows`` [e], their columns in the edge series;
    ``cols`` [e, 2], the agent columns of their ends; ``ids`` [e], their edge ids."""

    def __init__(self, run: RunFile) -> None:
        self.run = run
        self.ok = set(EDGE_FUNNEL) <= set(run.elements())  #: funnel series recorded
        agents, recorded = run.agent_ids, run.edge_ids
        ends = run.edges[recorded] if recorded.size else np.zeros((0, 2), np.int64)
        cols = np.searchsorted(agents, ends)  # agent ids are stored sorted
        keep = np.all(agents[np.minimum(cols, agents.size - 1)] == ends, axis=1) \
            if agents.size else np.zeros(ends.shape[0], bool)
        self.rows = np.nonzero(keep)[0]
        self.cols = cols[keep].reshape(-1, 2)
        self.ids = recorded[self.rows]

    def margin(self, k: int) -> np.ndarray:
        """[e] the drawn edges' funnel margins at sample ``k`` (NaN without edge series):
        reads sample ``k`` of the three series only."""
        if not self.ok or not self.rows.size:
            return np.full(self.rows.size, np.nan)
        v, lo, hi = (self.run.value(name)[k][self.rows] for name in EDGE_FUNNEL)
        return np.minimum((v - lo) / -lo, (hi - v) / hi)
