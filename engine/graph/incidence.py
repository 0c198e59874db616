"""Signed incidence of a graph in CSR form: the fixed-order edge → agent gather."""

from __future__ import annotations

import numpy as np


def incidence_csr(edges: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSR incidence of each agent: (offsets [n+1], edge ids [2l], signs [2l]).

    Edge ids are ascending within each agent, so a gather in CSR order is a fixed order.
    """
    l = edges.shape[0]
    agent = np.concatenate([edges[:, 0], edges[:, 1]])
    eid = np.concatenate([np.arange(l), np.arange(l)])
    sign = np.concatenate([np.ones(l), -np.ones(l)])
    order = np.lexsort((eid, agent))
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.add.at(offsets, agent + 1, 1)
    return np.cumsum(offsets), eid[order].astype(np.int64), sign[order]


