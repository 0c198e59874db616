"""Formation graphs: rigidity matrix and the rigidity certificate (SPEC §1).

A framework with ``l = 2n − 3`` edges whose rigidity matrix ``R(φ*)`` has full row rank
``2n − 3`` is minimally and infinitesimally rigid (its rows are independent, so every
subset of ``k`` vertices spans at most ``2k − 3`` edges: the Laman count follows). The
certificate reports the smallest eigenvalue of ``R Rᵀ`` as the measure of how well
conditioned the formation is.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


def rigidity_matrix(pos: np.ndarray, edges: np.ndarray) -> sp.csr_matrix:
    """R(φ) [l, 2n]: row e = (φ_i − φ_j)ᵀ in the columns of i, −(φ_i − φ_j)ᵀ in those of j.

    ``pos`` is [n, 2] (m), ``edges`` [l, 2] 0-based.
    """
    n, l = pos.shape[0], edges.shape[0]
    i, j = edges[:, 0], edges[:, 1]
    diff = pos[i] - pos[j]
    rows = np.repeat(np.arange(l), 4)
    cols = np.stack([2 * i, 2 * i + 1, 2 * j, 2 * j + 1], axis=1).ravel()
    vals = np.concatenate([diff, -diff], axis=1).ravel()
    return sp.csr_matrix((vals, (rows, cols)), shape=(l, 2 * n))


def smallest_eigenvalue_rrt(pos: np.ndarray, edges: np.ndarray) -> tuple[float, float]:
    """(smallest eigenvalue, ‖R Rᵀ‖_1) of R Rᵀ [l, l] at ``pos``; dense below 2000 edges."""
    r = rigidity_matrix(pos, edges)
    rrt = (r @ r.T).tocsc()
    norm = float(abs(rrt).sum(axis=0).max())
    return _smallest(rrt, edges.shape[0]), norm


def _smallest(rrt: sp.csc_matrix, l: int) -> float:
    if l <= 2000:
        return float(np.linalg.eigvalsh(rrt.toarray())[0])
    # Shift-invert about 0 finds the eigenvalue nearest zero; fall back to LOBPCG if singular.
    try:
        vals = spla.eigsh(rrt, k=1, sigma=0.0, which="LM", return_eigenvectors=False)
        return float(vals[0])
    except RuntimeError:
        rng = np.random.default_rng(0)
        x = rng.standard_normal((rrt.shape[0], 1))
        vals, _ = spla.lobpcg(rrt, x, largest=False, tol=1e-8, maxiter=2000)
        return float(vals[0])


@dataclass(frozen=True)
class Certificate:
    """Result of certifying a framework at its target positions."""

    n: int
    l: int
    edge_count_ok: bool  #: l == 2n − 3
    min_eig_rrt: float | None  #: smallest eigenvalue of R Rᵀ at φ* (None: no target given)
    infinitesimally_rigid: bool | None

    def summary(self) -> str:
        eig = "n/a" if self.min_eig_rrt is None else f"{self.min_eig_rrt:.6g}"
        return (
            f"n = {self.n}, l = {self.l} (2n-3 = {2 * self.n - 3}), "
            f"min eig(R R^T) = {eig}, infinitesimally rigid = {self.infinitesimally_rigid}"
        )


#: R Rᵀ counts as positive definite when λ_min > RANK_TOL · ‖R Rᵀ‖_1 (a relative test: long
#: strips are rigid with λ_min ~ 1e-11 at n = 3000, far above the rounding floor ~1e-16).
RANK_TOL = 1e-13


def certify(pos: np.ndarray | None, edges: np.ndarray, n: int) -> Certificate:
    """Certify minimal and infinitesimal rigidity of (edges, pos)."""
    l = edges.shape[0]
    if pos is None:
        return Certificate(n, l, l == 2 * n - 3, None, None)
    eig, norm = smallest_eigenvalue_rrt(pos, edges)
    return Certificate(n, l, l == 2 * n - 3, eig, bool(eig > RANK_TOL * norm))


# --------------------------------------------------------------------------- Laman count


@dataclass(frozen=True)
class LamanResult:
    """Outcome of the (2,3) pebble game."""

    independent: bool  #: every edge independent: every k-subset spans ≤ 2k − 3 edges
    free_pebbles: int  #: 2n − (independent edges); 3 for a rigid graph
    bad_edge: int | None = None  #: first edge that breaks the count
    bad_set: tuple[int, ...] = ()  #: vertices spanning > 2k − 3 edges with that edge

    @property
    def minimally_rigid(self) -> bool:
        """Laman graph: independent with exactly 2n − 3 edges (3 free pebbles)."""
        return self.independent and self.free_pebbles == 3


def pebble_game(n: int, edges: np.ndarray) -> LamanResult:
    """The (2,3) pebble game of Jacobs & Hendrickson: O(n·l) worst case, near O(l) on
    Henneberg orders (the free pebbles stay by the newest vertices).

    Each vertex holds 2 pebbles; an edge (u, v) is accepted when 4 pebbles can be gathered
    on u and v (searching along directed edges), and is then covered by one of u's pebbles
    (directed u → v). A rejected edge has its endpoints in a set of k vertices that already
    spans 2k − 3 edges: that set, the search's reach, breaks the count with the edge.
    """
    pebbles = [2] * n
    out: list[list[int]] = [[] for _ in range(n)]  # out-degree ≤ 2: one pebble per out edge
    for e, (u, v) in enumerate(np.asarray(edges, dtype=np.int64).tolist()):
        while pebbles[u] + pebbles[v] < 4:
            if pebbles[u] < 2 and _fetch(u, v, pebbles, out):
                continue
            if pebbles[v] < 2 and _fetch(v, u, pebbles, out):
                continue
            reach = _reach(u, out) | _reach(v, out)
            return LamanResult(False, sum(pebbles), e, tuple(sorted(reach)))
        pebbles[u] -= 1
        out[u].append(v)
    return LamanResult(True, sum(pebbles))


def _fetch(root: int, other: int, pebbles: list[int], out: list[list[int]]) -> bool:
    """Bring one free pebble to ``root`` along a directed path avoiding ``other``.

    Breadth-first, so the nearest free pebble is taken and only a small ball around the
    root is searched on Henneberg orders (depth-first wandered into the whole graph: 160 s
    for a 10⁵ sheet against well under a second).
    """
    parent = {root: -1, other: -1}
    queue = deque([root])
    while queue:
        a = queue.popleft()
        for b in out[a]:
            if b in parent:
                continue
            parent[b] = a
            if pebbles[b] > 0:
                pebbles[b] -= 1
                pebbles[root] += 1
                while b != root:  # reverse the path root → … → b
                    a = parent[b]
                    out[a].remove(b)
                    out[b].append(a)
                    b = a
                return True
            queue.append(b)
    return False


def _reach(start: int, out: list[list[int]]) -> set[int]:
    seen = {start}
    stack = [start]
    while stack:
        for b in out[stack.pop()]:
            if b not in seen:
                seen.add(b)
                stack.append(b)
    return seen
