"""An exact O(n) rigidity certificate for explicit graphs: peel vertices of degree 2.

Removing a vertex of degree 2 is a reverse Henneberg type-I step. If repeated removals
leave a single edge, the graph is a Henneberg type-I construction (read the removals
backwards), hence Laman. If moreover every removed vertex is non-collinear with its two
neighbours at the target positions (a triangle aspect above a tolerance), each addition
keeps the framework infinitesimally rigid. The framework is then minimally
infinitesimally rigid, exactly: no rank, no eigenvalue, no tolerance on a matrix
(docs/model.md §1).

The peel may get stuck: no vertex of degree 2 is left while more than two remain, which
happens for graphs that need Henneberg type-II steps, and for non-Laman graphs. It may
also succeed with a collinear step. In both cases it certifies nothing, and the
certificate falls back to the numerical rank of R (`engine.graph.certificate`).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .compiled import COMPILED_FROM, peel_compiled
from .families import triangle_aspect_pairs
from .rigidity import PLANE, rigid_rank


@dataclass(frozen=True)
class PeelResult:
    """Outcome of the degree-2 peel."""

    removed: int  #: vertices peeled (n − 2 when it reached a single edge)
    complete: bool  #: the peel reached a single edge: a Henneberg type-I construction
    min_aspect: float  #: smallest area/(longest side)² over the peeled triangles (NaN: none)
    worst_vertex: int  #: the vertex of that triangle (−1: none)
    tol: float  #: aspect a step needs to count as non-collinear

    @property
    def certified(self) -> bool:
        """Minimally infinitesimally rigid, exactly: complete and every step non-collinear."""
        return self.complete and bool(self.min_aspect > self.tol)

    def describe(self) -> str:
        """One line: what the peel proved, or where it stopped."""
        if not self.complete:
            return f"stuck after {self.removed} removals (no vertex of degree 2 left)"
        return (f"a Henneberg type-I construction, min aspect {self.min_aspect:.3g} at vertex "
                f"{self.worst_vertex}" + ("" if self.certified else f" <= {self.tol:g}"))


def _csr(n: int, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Adjacency in CSR (offsets [n + 1], neighbours [2l]) and degrees [n]."""
    i, j = edges[:, 0], edges[:, 1]
    src = np.concatenate([i, j])
    dst = np.concatenate([j, i])
    order = np.argsort(src, kind="stable")
    deg = np.bincount(src, minlength=n)
    offsets = np.concatenate([[0], np.cumsum(deg)])
    return offsets, dst[order], deg


def _peel_python(n: int, offsets: np.ndarray, adj: np.ndarray, deg: np.ndarray,
                 degree: int = PLANE, admit: Callable[[int, list[int]], bool] | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The peel of vertices of ``degree`` in plain Python (the oracle of the compiled
    kernel, and small graphs): removal order, and each one's neighbours [n, degree].
    ``admit(v, neighbours)`` False leaves a vertex in place (space's peel skips a vertex on
    its neighbours' plane; it may come back only when its degree does)."""
    deg = deg.astype(np.int64).tolist()
    alive = [True] * n
    anchors = np.full((n, degree), -1, dtype=np.int64)
    queue = deque(v for v in range(n) if deg[v] == degree)
    order: list[int] = []
    while queue and n - len(order) > degree:
        v = queue.popleft()
        if not alive[v] or deg[v] != degree:
            continue
        near = [int(w) for w in adj[offsets[v] : offsets[v + 1]] if alive[w]]
        if admit is not None and not admit(v, near):
            continue
        alive[v] = False
        order.append(v)
        anchors[v] = near
        for w in near:
            deg[w] -= 1
            if deg[w] == degree:
                queue.append(w)
    return np.asarray(order, dtype=np.int64), anchors


def peel_sequence(n: int, edges: np.ndarray, compiled: bool | None = None,
                  runtime: tuple[str, int] = ("f64", 0), degree: int = PLANE,
                  admit: Callable[[int, list[int]], bool] | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The vertices the peel of vertices of ``degree`` removes (2 in the plane, 3 in
    space), in removal order, and each one's neighbours at its removal [n, degree]
    (combinatorial only). ``compiled`` None picks the Taichi kernel from `COMPILED_FROM`
    vertices on; ``admit(v, neighbours)`` (Python only) leaves a vertex it refuses in place."""
    offsets, adj, deg = _csr(n, np.asarray(edges, dtype=np.int64).reshape(-1, 2))
    use_kernel = admit is None and (n >= COMPILED_FROM if compiled is None else compiled)
    return (peel_compiled(n, offsets, adj, deg, runtime, degree) if use_kernel
            else _peel_python(n, offsets, adj, deg, degree, admit))


def peel(pos: np.ndarray | None, edges: np.ndarray, n: int, tol: float,
         compiled: bool | None = None, runtime: tuple[str, int] = ("f64", 0)) -> PeelResult:
    """Peel the graph (``edges`` [l, 2], 0-based) and check each step at ``pos`` [n, 2].

    ``compiled`` None picks the Taichi kernel from `COMPILED_FROM` vertices on. Without
    positions, the peel still decides the combinatorial part (``min_aspect`` is NaN).
    """
    order, anchors = peel_sequence(n, edges, compiled, runtime)
    complete = len(order) == n - 2 and len(edges) == rigid_rank(n, PLANE)
    if pos is None or order.size == 0:
        return PeelResult(int(order.size), complete, float("nan"), -1, tol)
    aspect = triangle_aspect_pairs(np.asarray(pos, dtype=float), anchors)[order]
    k = int(np.argmin(aspect))
    return PeelResult(int(order.size), complete, float(aspect[k]), int(order[k]), tol)

