"""Formation graphs: rigidity matrix and the rigidity certificate (SPEC §1).

A framework with ``l = 2n − 3`` edges whose rigidity matrix ``R(φ*)`` has full row rank
``2n − 3`` is minimally and infinitesimally rigid (its rows are independent, so every
subset of ``k`` vertices spans at most ``2k − 3`` edges: the Laman count follows). The
certificate reports the smallest eigenvalue of ``R Rᵀ`` as the measure of how well
conditioned the formation is.
"""

from __future__ import annotations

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
    """Result of certifying a framework (SPEC §1). Times in seconds."""

    n: int
    l: int
    edge_count_ok: bool  #: l == 2n − 3
    max_degree: int
    laman: LamanResult | None  #: pebble game (None: not run, n above the limit)
    laman_s: float
    construction_aspect: float | None  #: Henneberg certificate: min triangle aspect (> 0)
    min_eig_rrt: float | None  #: smallest eigenvalue of R Rᵀ at φ* (None: not computed)
    norm_rrt: float | None  #: ‖R Rᵀ‖_1, the scale of that eigenvalue
    eig_s: float
    infinitesimally_rigid: bool | None

    def summary(self) -> str:
        """One line for the CLI."""
        eig = "not computed" if self.min_eig_rrt is None else f"{self.min_eig_rrt:.4g}"
        laman = ("not run" if self.laman is None
                 else ("holds" if self.laman.minimally_rigid else "FAILS"))
        parts = [f"n = {self.n}, l = {self.l} (2n-3 = {2 * self.n - 3})",
                 f"max degree {self.max_degree}", f"Laman (pebble game) {laman}"]
        if self.construction_aspect is not None:
            parts.append(f"Henneberg min aspect {self.construction_aspect:.3g}")
        parts.append(f"min eig(R R^T) = {eig}")
        parts.append(f"infinitesimally rigid = {self.infinitesimally_rigid}")
        return ", ".join(parts)


#: For explicit graphs, R Rᵀ counts as positive definite when λ_min > RANK_TOL · ‖R Rᵀ‖_1
#: (relative: a 3000-vertex strip is rigid with λ_min ≈ 2e-11).
RANK_TOL = 1e-13


def certify(pos: np.ndarray | None, edges: np.ndarray, n: int, full: bool = True,
            construction_aspect: float | None = None) -> Certificate:
    """Certify (edges, pos): edge count, degree, Laman count and infinitesimal rigidity.

    ``full`` runs the pebble game and the eigenvalue. With ``construction_aspect``, the
    min triangle aspect of a Henneberg construction (a family graph), infinitesimal
    rigidity is certified in O(n) by its non-collinear vertex additions, and the
    eigenvalue, if computed, measures conditioning only: it falls like n⁻⁴ for a strip
    and reaches the float64 floor near n = 10⁵.
    """
    import time

    l = edges.shape[0]
    degree = int(np.bincount(edges.ravel(), minlength=n).max()) if l else 0
    laman, laman_s = None, 0.0
    eig = norm = None
    eig_s = 0.0
    if full:
        t0 = time.perf_counter()
        laman = pebble_game(n, edges)
        laman_s = time.perf_counter() - t0
        if pos is not None:
            t0 = time.perf_counter()
            eig, norm = smallest_eigenvalue_rrt(pos, edges)
            eig_s = time.perf_counter() - t0
    aspect = construction_aspect
    if aspect is not None:
        rigid: bool | None = bool(aspect > 0)
    elif eig is not None:
        rigid = bool(eig > RANK_TOL * norm)
    else:
        rigid = None
    return Certificate(n, l, l == 2 * n - 3, degree, laman, laman_s, aspect, eig, norm, eig_s,
                       rigid)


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
    game = _PebbleGame(n)
    for e, (u, v) in enumerate(np.asarray(edges, dtype=np.int64).tolist()):
        if not game.add(u, v):
            reach = _reach(u, game.out) | _reach(v, game.out)
            return LamanResult(False, sum(game.pebbles), e, tuple(sorted(reach)))
    return LamanResult(True, sum(game.pebbles))


class _PebbleGame:
    """State of the pebble game: free pebbles per vertex and the directed cover edges."""

    def __init__(self, n: int) -> None:
        self.pebbles = [2] * n
        self.out: list[list[int]] = [[] for _ in range(n)]  # out-degree ≤ 2
        self.parent = [0] * n
        self.stamp = [0] * n  # vertex visited in search number `stamp`
        self.search = 0

    def add(self, u: int, v: int) -> bool:
        """Try to accept edge (u, v); False if it is dependent."""
        peb = self.pebbles
        while peb[u] + peb[v] < 4:
            if peb[u] < 2 and self._fetch(u, v):
                continue
            if peb[v] < 2 and self._fetch(v, u):
                continue
            return False
        peb[u] -= 1
        self.out[u].append(v)
        return True

    def _fetch(self, root: int, other: int) -> bool:
        """Bring one free pebble to ``root`` along a directed path avoiding ``other``.

        Breadth-first, so the nearest free pebble is taken and only a small ball around
        the root is searched on Henneberg orders (depth-first wandered into the whole
        graph: 160 s for a 10⁵ sheet).
        """
        self.search += 1
        mark, stamp, parent, out, peb = self.search, self.stamp, self.parent, self.out, self.pebbles
        stamp[root] = stamp[other] = mark
        queue = [root]
        head = 0
        while head < len(queue):
            a = queue[head]
            head += 1
            for b in out[a]:
                if stamp[b] == mark:
                    continue
                stamp[b] = mark
                parent[b] = a
                if peb[b] > 0:
                    peb[b] -= 1
                    peb[root] += 1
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
