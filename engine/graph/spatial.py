"""Rigid graphs in space (d = 3): Henneberg type-I constructions and their certificate,
and the peel that certifies an explicit graph (docs/model.md §8, [D11]).

In R³ there is no Laman theorem: a graph with l = 3n − 6 edges in which every k ≥ 3
vertices span at most 3k − 6 is not necessarily rigid, so the count is a necessary
condition only. What certifies a framework here is one of:

- a **construction**: start from a triangle (three vertices not on a line) and add each
  vertex joined to three earlier vertices that span a triangle, the new vertex off that
  triangle's plane (Henneberg type-I in 3-D). Each such step keeps the framework
  infinitesimally rigid, so the construction's smallest `volume_aspect` > the tolerance is
  an O(n) certificate;
- a **peel** of an explicit graph: remove, one at a time, a vertex of degree 3 whose three
  neighbours span a triangle it is off of, down to a triangle; read backwards it is a
  construction, so it certifies the same way (O(n) with a queue of degree-3 vertices);
- the numerical rank 3n − 6 of R(φ) (`engine.graph.rigidity.rigidity_rank`) where neither
  applies.

Families (unit spacing; every new vertex is joined to three earlier ones):

- ``tetrahelix``: the Boerdijk–Coxeter helix, vertex k joined to k − 1, k − 2, k − 3: every
  four consecutive vertices form a regular tetrahedron (unit edges). Max degree 6.
- ``lattice``: a layered lattice, triangular-lattice layers stacked A, B, C (the
  face-centred cubic packing: every point's twelve nearest neighbours at unit distance),
  a block of side ⌈n^(1/3)⌉ filled in a sweep along x + y + z; each point joined to the
  three earlier neighbours whose tetrahedron with it is the fattest (a regular one of unit
  neighbours wherever the sweep has left one: 80 % of the edges are unit at n = 200, 96 %
  at 3·10⁴, the rest on the block's faces). No randomness; max degree 12.
- ``random``: points of a jittered cubic lattice of side ⌈n^(1/3)⌉, inserted in a sweep along
  x + y + z from a corner; each joined to three of its nearest earlier points, chosen at
  random (seeded) among the triples whose tetrahedron is fat enough.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import combinations

import numpy as np

from .peel import peel_sequence

#: The dimension of these graphs.
SPACE = 3
#: A new vertex and its three anchors must form a tetrahedron with |det| / L³ ≥ this, L its
#: longest edge (the regular tetrahedron has 1/√2 ≈ 0.707; a flat or degenerate one 0).
MIN_VOLUME_ASPECT = 0.05
#: Nearest earlier points a random vertex may be joined to.
CANDIDATES = 6


@dataclass(frozen=True)
class SpatialConstruction:
    """A Henneberg type-I construction in R³: vertex k ≥ 3 is added with anchors[k]."""

    target: np.ndarray  #: [n, 3] target positions φ* (m)
    edges: np.ndarray  #: [3n − 6, 2] int64, i < j, in insertion order
    anchors: np.ndarray  #: [n, 3] int64 anchors of each vertex (−1 for vertices 0, 1, 2)

    @property
    def min_aspect(self) -> float:
        """The certificate: the smallest `volume_aspect` of the added vertices, and the
        base triangle's area aspect (> 0: infinitesimally rigid)."""
        base = triangle_aspect3(self.target[0], self.target[1], self.target[2])
        if self.target.shape[0] < 4:
            return base
        return float(min(base, volume_aspect(self.target, self.anchors)[3:].min()))


def triangle_aspect3(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """Area / (longest side)² of the triangle (a, b, c) in R³ (0 on a line; 0.433 at best)."""
    area = 0.5 * float(np.linalg.norm(np.cross(b - a, c - a)))
    longest = max(float(((b - a) ** 2).sum()), float(((c - a) ** 2).sum()),
                  float(((c - b) ** 2).sum()))
    return area / longest if longest > 0 else 0.0


def volume_aspect(pos: np.ndarray, anchors: np.ndarray) -> np.ndarray:
    """[n] |det(a − p, b − p, c − p)| / L³ of each vertex p and its anchors (a, b, c), L the
    tetrahedron's longest edge: 0 when p lies in the anchors' plane or the anchors on a
    line, at most 1/√2; 1 for rows whose anchors are −1 (the base)."""
    out = np.ones(pos.shape[0])
    k = np.nonzero(anchors[:, 0] >= 0)[0]
    if k.size:
        out[k] = _aspect(pos[k], pos[anchors[k, 0]], pos[anchors[k, 1]], pos[anchors[k, 2]])
    return out


def _aspect(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """`volume_aspect` of tetrahedra given by their corners, each [m, 3]."""
    u, v, w = a - p, b - p, c - p
    det = np.abs(np.einsum("ij,ij->i", u, np.cross(v, w)))
    longest = np.max(np.stack([(x**2).sum(1) for x in (u, v, w, b - a, c - a, c - b)]), axis=0)
    return np.where(longest > 0, det / np.where(longest > 0, longest, 1.0) ** 1.5, 0.0)


def _assemble(target: np.ndarray, anchors: np.ndarray) -> SpatialConstruction:
    """The construction's edges: the base triangle, then each vertex's three anchors."""
    n = target.shape[0]
    if n < SPACE:
        raise ValueError(f"a construction in space needs n >= 3 vertices, got {n}")
    k = np.arange(3, n)
    added = np.stack([np.stack([anchors[k, j], k], axis=1) for j in range(SPACE)], axis=1)
    edges = np.concatenate([[[0, 1], [0, 2], [1, 2]], added.reshape(-1, 2)])
    return SpatialConstruction(target, np.sort(edges, axis=1).astype(np.int64), anchors)


def tetrahelix(n: int) -> SpatialConstruction:
    """The Boerdijk–Coxeter helix of ``n`` ≥ 3 unit-edged vertices: vertex k joined to the
    three before it (every four consecutive ones a regular tetrahedron)."""
    k = np.arange(n)
    theta = math.acos(-2.0 / 3.0)  # the turn per vertex
    radius, rise = 3.0 * math.sqrt(3.0) / 10.0, 1.0 / math.sqrt(10.0)
    target = np.stack([radius * np.cos(k * theta), radius * np.sin(k * theta), rise * k], 1)
    anchors = np.stack([k - 3, k - 2, k - 1], axis=1)
    anchors[:3] = -1
    return _assemble(target, anchors)


#: The sweep of the random family: by x + y + z from a corner (so every point has earlier
#: neighbours on several sides), ties broken along a generic direction.
_SWEEP = np.array([1.0, 1.0, 1.0]) + 1e-3 * np.array([1.0, 0.6180339887, 0.3819660113])


#: Layer height of the A, B, C stacking of unit triangular lattices (regular tetrahedra).
LAYER = math.sqrt(2.0 / 3.0)


def layered_lattice(n: int) -> SpatialConstruction:
    """The layered (face-centred cubic) lattice of ``n`` ≥ 3 unit-spaced points, each joined
    to the three earlier neighbours spanning the fattest tetrahedron with it (ties: the
    first triple; unit neighbours wherever the sweep has left a regular one)."""
    side = max(2, math.ceil(n ** (1.0 / 3.0)))
    i, j, k = (a.ravel() for a in np.meshgrid(*(np.arange(side),) * 3, indexing="ij"))
    shift = k % 3  # layer A, B or C: offset by a third of the lattice's long diagonal
    pos = np.stack([i + 0.5 * j + 0.5 * shift, (j + shift / 3.0) * math.sqrt(3.0) / 2.0,
                    k * LAYER], axis=1)
    pos = pos[np.argsort(pos @ _SWEEP, kind="stable")][:n]
    pos -= pos.mean(axis=0)
    return _assemble(pos, _fattest_earlier(pos, None))


def _fattest_earlier(pos: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
    """[n, 3] each vertex's anchors among its `CANDIDATES` nearest earlier points: a triple
    of `volume_aspect` ≥ `MIN_VOLUME_ASPECT`, the fattest (``rng`` None; ties: the first
    triple), or a pick by ``rng`` with the fat ones (≥ 3× the tolerance) first; the base's
    rows −1."""
    from scipy.spatial import cKDTree

    n = pos.shape[0]
    # the nearest earlier points: query more neighbours than needed, keep the earlier ones
    tree = cKDTree(pos)
    dist, near = tree.query(pos, k=min(n, 4 * CANDIDATES + 1))
    later = near >= np.arange(n)[:, None]  # later points (and the point itself) are out
    dist, near = np.where(later, np.inf, dist), np.where(later, n, near)
    first = np.argsort(dist, axis=1, kind="stable")[:, :CANDIDATES]
    near = np.take_along_axis(near, first, axis=1)  # nearest earlier first; n: none
    if near.shape[1] < CANDIDATES:  # fewer points than candidates
        near = np.pad(near, ((0, 0), (0, CANDIDATES - near.shape[1])), constant_values=n)
    anchors = np.full((n, SPACE), -1, dtype=np.int64)
    triples = np.array(list(combinations(range(CANDIDATES), SPACE)))
    best = np.full(n, -np.inf)
    for t in triples:
        ids = near[:, t]  # [n, 3]
        ok = (ids < n).all(axis=1)
        safe = np.where(ok[:, None], ids, 0)
        aspect = np.where(ok, _aspect(pos, pos[safe[:, 0]], pos[safe[:, 1]], pos[safe[:, 2]]),
                          0.0)
        pick = (aspect if rng is None
                else rng.random(n) + 2.0 * (aspect >= 3 * MIN_VOLUME_ASPECT))
        score = np.where(aspect >= MIN_VOLUME_ASPECT, pick, -np.inf)
        take = score > best
        best[take] = score[take]
        anchors[take] = ids[take]
    anchors[:3] = -1
    for k in 3 + np.nonzero(np.isneginf(best[3:]))[0]:
        # near the corner the query's neighbours are mostly later points: search the
        # earlier ones directly (a few vertices only)
        earlier = np.argsort(((pos[:k] - pos[k]) ** 2).sum(1), kind="stable")[: 2 * CANDIDATES]
        found = []
        for trio in combinations(earlier.tolist(), SPACE):
            aspect = _aspect(pos[[k]], *(pos[[i]] for i in trio))[0]
            if aspect >= MIN_VOLUME_ASPECT:
                found.append((rng.random() if rng is not None else aspect, trio))
        if not found:
            raise ValueError(f"vertex {k} has no three earlier neighbours spanning a fat "
                             "tetrahedron with it")  # pragma: no cover
        anchors[k] = max(found, key=lambda f: f[0])[1]
    return anchors


def random_space(n: int, seed: int, jitter: float = 0.15) -> SpatialConstruction:
    """Random geometric Henneberg construction on a jittered cubic lattice (seeded): each
    vertex joined to three of its `CANDIDATES` nearest earlier points, a seeded choice
    among the triples of `volume_aspect` ≥ `MIN_VOLUME_ASPECT` (fatter ones first)."""
    rng = np.random.default_rng(seed)
    side = max(2, math.ceil(n ** (1.0 / 3.0)))
    grid = np.stack(np.unravel_index(np.arange(side**3), (side, side, side)), axis=1)
    grid = grid[np.argsort(grid @ _SWEEP, kind="stable")][:n].astype(float)
    pos = grid + rng.uniform(-jitter, jitter, size=grid.shape)
    if n >= 3 and triangle_aspect3(pos[0], pos[1], pos[2]) < MIN_VOLUME_ASPECT:
        raise ValueError("the random family's base triangle is too thin")  # pragma: no cover
    return _assemble(pos, _fattest_earlier(pos, rng))


@dataclass(frozen=True)
class SpatialPeel:
    """The result of peeling degree-3 vertices off an explicit graph in R³."""

    certified: bool  #: peeled down to a triangle, every step off its anchors' plane
    order: np.ndarray  #: vertices in the order peeled
    min_aspect: float  #: smallest `volume_aspect` met (the base triangle's aspect included)
    reason: str  #: why it did not certify ("" when it did)

    def describe(self) -> str:
        """One line: what the peel proved, or where it stopped."""
        if self.certified:
            return (f"a 3-D Henneberg type-I construction, min volume aspect "
                    f"{self.min_aspect:.3g}")
        return f"not a construction ({self.reason})"


def peel_space(pos: np.ndarray, edges: np.ndarray, tol: float = MIN_VOLUME_ASPECT,
               compiled: bool | None = None, runtime: tuple[str, int] = ("f64", 0)
               ) -> SpatialPeel:
    """Remove degree-3 vertices whose neighbours span a triangle they are off (volume
    aspect > ``tol``) until three vertices remain, and check those form a triangle: a
    reverse Henneberg type-I construction, so it certifies rigidity in R³ in O(n + l).

    ``pos`` is [n, 3] (m), ``edges`` [l, 2]; the count l = 3n − 6 is checked first. The
    combinatorial peel runs compiled from `COMPILED_FROM` vertices on (``compiled`` None;
    the kernel of the plane's peel, at degree 3) and its steps are checked at ``pos`` in
    one vectorised pass; only where that order meets a thin step does the Python peel,
    which skips such a vertex for later, try another order.
    """
    n = pos.shape[0]
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    if n < 3 or edges.shape[0] != SPACE * n - 6:
        return SpatialPeel(False, np.zeros(0, np.int64), 0.0,
                           f"l = {edges.shape[0]}, not 3n - 6 = {SPACE * n - 6}")
    order, anchors = peel_sequence(n, edges, compiled, runtime, degree=SPACE)
    result = _judge(pos, edges, order, anchors, tol)
    if result.certified or order.size != n - SPACE or not result.min_aspect <= tol:
        return result
    # a thin step in this order: peel again, leaving each vertex on its neighbours' plane
    # in place, in case another order goes round it

    def off_plane(v: int, near: list[int]) -> bool:
        return float(_aspect(pos[[v]], *(pos[[w]] for w in near))[0]) > tol

    return _judge(pos, edges, *peel_sequence(n, edges, degree=SPACE, admit=off_plane), tol)


def _judge(pos: np.ndarray, edges: np.ndarray, order: np.ndarray, anchors: np.ndarray,
           tol: float) -> SpatialPeel:
    """The verdict on a degree-3 peel (``order`` [k], ``anchors`` [n, 3]): complete, the
    three left joined by the three edges left, and every step and the base triangle off
    plane (volume and triangle aspects above ``tol``)."""
    n = pos.shape[0]
    if order.size != n - SPACE:
        return SpatialPeel(False, order, float("nan"), f"stuck with {n - order.size} "
                           "vertices left (no degree-3 vertex off its neighbours' plane)")
    rest = np.setdiff1d(np.arange(n), order, assume_unique=True)
    inside = edges[np.isin(edges[:, 0], rest) & np.isin(edges[:, 1], rest)]
    if np.unique(np.sort(inside, axis=1), axis=0).shape[0] != SPACE:
        return SpatialPeel(False, order, float("nan"),
                           "the last three vertices do not form a triangle")
    steps = volume_aspect(pos, anchors)[order]
    worst = min(float(steps.min()) if steps.size else 1.0, triangle_aspect3(*pos[rest]))
    return SpatialPeel(worst > tol, order, worst,
                       "" if worst > tol else f"a step (or the base) on its plane: aspect "
                       f"{worst:.3g} <= {tol:g}")


def build_space_family(family: str, n: int, seed: int = 0,
                       jitter: float = 0.15) -> SpatialConstruction:
    """The construction of a named 3-D family (``tetrahelix``, ``lattice`` or ``random``)."""
    if family == "tetrahelix":
        return tetrahelix(n)
    if family == "lattice":
        return layered_lattice(n)
    if family == "random":
        return random_space(n, seed, jitter)
    raise ValueError(f"unknown 3-D family {family!r}")
