"""The (2, 3) pebble game: the Laman count of a graph, with a dependent-edge witness.

A graph with ``l = 2n − 3`` edges is minimally rigid (generically) iff every subset of
``k ≥ 2`` vertices spans at most ``2k − 3`` edges (docs/model.md §1). The pebble game
(Jacobs & Hendrickson) decides it in O(n l) and, when it fails, names the first edge that
is dependent and the vertex set that spans too many edges.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .compiled import COMPILED_FROM, pebble_game_compiled
from .peel import peel_sequence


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


def pebble_game(n: int, edges: np.ndarray, compiled: bool | None = None,
                runtime: tuple[str, int] = ("f64", 0)) -> LamanResult:
    """The (2,3) pebble game of Jacobs & Hendrickson, in `peel_order`: O(l) for graphs the
    degree-2 peel removes entirely, and O(n·l) worst case on the core it leaves.
    ``compiled`` None runs the Taichi kernel (`engine.graph.compiled`) from `COMPILED_FROM`
    vertices on, the Python game below that; both give the same result, witness included.
    ``bad_edge`` is an index into ``edges``.

    Each vertex holds 2 pebbles; an edge (u, v) is accepted when 4 pebbles can be gathered
    on u and v (searching along directed edges), and is then covered by one of u's pebbles
    (directed u → v). A rejected edge has its endpoints in a set of k vertices that already
    spans 2k − 3 edges: that set, the search's reach, breaks the count with the edge.
    """
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    use_kernel = n >= COMPILED_FROM if compiled is None else compiled
    order = peel_order(n, edges, use_kernel, runtime)
    ordered = edges[order]
    if use_kernel:
        bad, peb, heads = pebble_game_compiled(n, ordered, runtime)
        free = int(peb.sum())
        out = [[int(h) for h in row if h >= 0] for row in heads] if bad >= 0 else []
    else:
        game = _PebbleGame(n)
        bad = next((e for e, (u, v) in enumerate(ordered.tolist()) if not game.add(u, v)), -1)
        free, out = sum(game.pebbles), game.out
    if bad < 0:
        return LamanResult(True, free)
    u, v = (int(x) for x in ordered[bad])
    reach = _reach(u, out) | _reach(v, out)
    return LamanResult(False, free, int(order[bad]), tuple(sorted(reach)))


def peel_order(n: int, edges: np.ndarray, compiled: bool,
               runtime: tuple[str, int] = ("f64", 0)) -> np.ndarray:
    """The order the game processes ``edges`` in: first the edges the degree-2 peel cannot
    remove (its core, in input order), then each peeled vertex's two edges in reverse
    removal order, a Henneberg type-I order in which every edge has an endpoint of degree
    ≤ 1 and costs no search. The verdict of the game does not depend on the order."""
    removed, _ = peel_sequence(n, edges, compiled, runtime)
    rank = np.full(n, n, dtype=np.int64)
    rank[removed] = np.arange(removed.size)
    first_removed = np.minimum(rank[edges[:, 0]], rank[edges[:, 1]])
    key = np.where(first_removed == n, -1, n - first_removed)  # core first, then reversed
    return np.argsort(key, kind="stable")


class _PebbleGame:
    """State of the pebble game: free pebbles per vertex and the directed cover edges."""

    def __init__(self, n: int) -> None:
        self.pebbles = [2] * n
        self.out: list[list[int]] = [[] for _ in range(n)]  # out-degree ≤ 2
        self.degree = [0] * n  # edges accepted so far at each vertex
        self.first = [-1] * n  # the other end of each vertex's first edge
        self.parent = [0] * n
        self.stamp = [0] * n  # vertex visited in search number `stamp`
        self.search = 0

    def add(self, u: int, v: int) -> bool:
        """Try to accept edge (u, v); False if it is dependent.

        An endpoint of degree ≤ 1 so far (and not already joined to the other) makes the
        edge independent: were it dependent, the rigid set it closes minus that endpoint
        would break the count. Such an edge is covered by that endpoint at once, which
        leaves a valid orientation (out-degree ≤ 2); the verdict of the game does not
        depend on the orientation. Every Henneberg type-I step is one, so construction
        orders run in O(l).
        """
        peb, deg, first = self.pebbles, self.degree, self.first
        if deg[v] == 0 or (deg[v] == 1 and first[v] != u):
            cover, head = v, u
        elif deg[u] == 0 or (deg[u] == 1 and first[u] != v):
            cover, head = u, v
        else:
            while peb[u] + peb[v] < 4:
                if peb[u] < 2 and self._fetch(u, v):
                    continue
                if peb[v] < 2 and self._fetch(v, u):
                    continue
                return False
            cover, head = u, v
        peb[cover] -= 1
        self.out[cover].append(head)
        for x, y in ((u, v), (v, u)):
            if deg[x] == 0:
                first[x] = y
            deg[x] += 1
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
