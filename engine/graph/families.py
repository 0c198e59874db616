"""Rigid graph families built by Henneberg type-I vertex additions (docs/model.md §1, §6).

Every family returns a `Construction`: target positions φ* [n, 2] (unit spacing), the
edges [2n − 3, 2] in insertion order, and for every added vertex its two anchors. A vertex
addition whose new vertex is not collinear with its anchors keeps the framework
infinitesimally rigid, so `Construction.min_aspect` > 0 is an O(n) certificate.

- ``strip``: each vertex joined to the previous two, unit triangles along a line.
- ``sheet``: a triangular lattice of unit spacing, width ⌈√n⌉, filled row by row (the
  first two rows as a zig-zag strip, then each vertex on the two lattice neighbours below
  it, or one below and the one to its left at a row's end). Max degree 6.
- ``random``: the same row-by-row order on a lattice whose points are jittered by a seeded
  uniform offset; each vertex is joined to two existing vertices chosen at random (seeded)
  among its nearest placed neighbours, subject to a non-collinearity margin.

All are vectorised over vertices: 10⁶ vertices take about a second.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: A new vertex and its anchors must form a triangle of area ≥ this · (longest side)².
#: (An equilateral triangle has 0.433.)
MIN_ASPECT = 0.05
#: Random choice prefers pairs at least this fat: with only the hard margin, chains of
#: thin triangles along a row gave λ_min(R Rᵀ) ~ 1e-15 at n = 10³ (0.15: ~5e-8, as the sheet).
PREFERRED_ASPECT = 0.15
H = math.sqrt(3.0) / 2.0  #: row height of the unit triangular lattice


@dataclass(frozen=True)
class Construction:
    """A Henneberg type-I construction: vertex k ≥ 2 is added with anchors[k]."""

    target: np.ndarray  #: [n, 2] target positions φ* (m)
    edges: np.ndarray  #: [2n − 3, 2] int64, i < j, in insertion order
    anchors: np.ndarray  #: [n, 2] int64 anchors of each vertex (−1 for vertices 0, 1)

    @property
    def min_aspect(self) -> float:
        """Smallest area/(longest side)² over all added triangles (> 0: rigid)."""
        if self.target.shape[0] < 3:
            return 1.0
        return float(triangle_aspect(self.target, self.anchors)[2:].min())


def triangle_aspect(pos: np.ndarray, anchors: np.ndarray) -> np.ndarray:
    """[n] area / longest side² of the triangle (k, anchors[k]); 1 for k < 2."""
    out = np.ones(pos.shape[0])
    k = np.arange(2, pos.shape[0])
    if k.size == 0:
        return out
    p, a, b = pos[k], pos[anchors[k, 0]], pos[anchors[k, 1]]
    u, v = a - p, b - p
    area = 0.5 * np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])
    longest = np.max(np.stack([(u**2).sum(1), (v**2).sum(1), ((a - b) ** 2).sum(1)]), axis=0)
    out[k] = area / longest
    return out


def _assemble(target: np.ndarray, anchors: np.ndarray) -> Construction:
    n = target.shape[0]
    k = np.arange(2, n)
    first = np.stack([anchors[k, 0], k], axis=1)
    second = np.stack([anchors[k, 1], k], axis=1)
    edges = np.concatenate([[[0, 1]], np.stack([first, second], axis=1).reshape(-1, 2)])
    return Construction(target, np.sort(edges, axis=1).astype(np.int64), anchors)


def strip(n: int) -> Construction:
    """Triangulated strip: vertex k at (k/2, (k mod 2)·√3/2), joined to k − 1 and k − 2."""
    k = np.arange(n)
    target = np.stack([0.5 * k, (k % 2) * H], axis=1)
    anchors = np.stack([k - 2, k - 1], axis=1)
    anchors[:2] = -1
    return _assemble(target, anchors)


def _lattice_order(n: int) -> tuple[int, np.ndarray, np.ndarray]:
    """Width w and (row, col) of every vertex in insertion order."""
    w = max(2, math.ceil(math.sqrt(n)))
    head = min(n, 2 * w)  # rows 0 and 1, zig-zag: (0,0), (1,0), (0,1), (1,1), ...
    k = np.arange(head)
    rows = [k % 2]
    cols = [k // 2]
    rest = np.arange(n - head)
    rows.append(2 + rest // w)
    cols.append(rest % w)
    return w, np.concatenate(rows), np.concatenate(cols)


def _lattice_positions(row: np.ndarray, col: np.ndarray) -> np.ndarray:
    return np.stack([col + 0.5 * (row % 2), row * H], axis=1).astype(float)


def _candidate_anchors(w: int, row: np.ndarray, col: np.ndarray) -> np.ndarray:
    """[n, 6] ids of up to six placed lattice neighbours per vertex (−1: none).

    Order: the two neighbours below (lower-left, lower-right), the left neighbour in the
    row, the next one below to the right, two rows below, two to the left; the first two
    rows use the zig-zag's previous two.
    """
    n = row.size
    index = np.full((row.max() + 2, w + 2), -1, dtype=np.int64)
    index[row, col] = np.arange(n)

    def at(r: np.ndarray, c: np.ndarray) -> np.ndarray:
        ok = (r >= 0) & (c >= 0) & (c < w)
        out = np.full(r.shape, -1, dtype=np.int64)
        out[ok] = index[r[ok], c[ok]]
        return out

    cand = np.full((n, 6), -1, dtype=np.int64)
    head = row < 2
    ids = np.arange(n)
    cand[head, 0] = ids[head] - 2
    cand[head, 1] = ids[head] - 1
    body = ~head
    r, c = row[body], col[body]
    shift = r % 2  # odd rows are shifted right by 1/2: below neighbours are c and c + 1
    cand[body, 0] = at(r - 1, c - 1 + shift)
    cand[body, 1] = at(r - 1, c + shift)
    cand[body, 2] = at(r, c - 1)
    cand[body, 3] = at(r - 1, c + 1 + shift)
    cand[body, 4] = at(r - 2, c)
    cand[body, 5] = at(r, c - 2)
    cand[cand >= ids[:, None]] = -1  # only vertices already placed
    return cand


def _pick_pairs(pos: np.ndarray, cand: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
    """Choose two anchors per vertex among its candidates: non-collinear (aspect ≥ MIN_ASPECT),
    nearest first; with ``rng``, a seeded random choice among the valid pairs, those with
    aspect ≥ PREFERRED_ASPECT first."""
    n = pos.shape[0]
    pairs = [(a, b) for a in range(cand.shape[1]) for b in range(a + 1, cand.shape[1])]
    score = np.full((n, len(pairs)), -np.inf)
    for p, (a, b) in enumerate(pairs):
        ia, ib = cand[:, a], cand[:, b]
        ok = (ia >= 0) & (ib >= 0)
        anchors = np.where(ok[:, None], np.stack([ia, ib], 1), 0)
        aspect = np.zeros(n)
        rows = np.nonzero(ok)[0]
        if rows.size:
            sub = np.zeros((n, 2), dtype=np.int64)
            sub[rows] = anchors[rows]
            aspect = triangle_aspect_pairs(pos, sub)
        valid = ok & (aspect >= MIN_ASPECT)
        dist = np.linalg.norm(pos[anchors[:, 0]] - pos, axis=1) + np.linalg.norm(
            pos[anchors[:, 1]] - pos, axis=1)
        s = -dist if rng is None else rng.random(n) + 2.0 * (aspect >= PREFERRED_ASPECT)
        score[valid, p] = s[valid]
    best = np.argmax(score, axis=1)
    if np.any(np.isneginf(score[np.arange(n), best])[2:]):
        k = 2 + int(np.argmax(np.isneginf(score[np.arange(n), best])[2:]))
        raise RuntimeError(f"no non-collinear anchor pair for vertex {k}")  # pragma: no cover
    table = np.array(pairs)
    chosen = table[best]
    out = np.stack([cand[np.arange(n), chosen[:, 0]], cand[np.arange(n), chosen[:, 1]]], 1)
    out[:2] = -1
    return out


def triangle_aspect_pairs(pos: np.ndarray, anchors: np.ndarray) -> np.ndarray:
    """Like `triangle_aspect` for every row (vertices 0 and 1 included)."""
    p, a, b = pos, pos[anchors[:, 0]], pos[anchors[:, 1]]
    u, v = a - p, b - p
    area = 0.5 * np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])
    longest = np.maximum(np.maximum((u**2).sum(1), (v**2).sum(1)), ((a - b) ** 2).sum(1))
    return np.where(longest > 0, area / np.where(longest > 0, longest, 1.0), 0.0)


def sheet(n: int) -> Construction:
    """Triangulated sheet on the unit triangular lattice, filled row by row."""
    w, row, col = _lattice_order(n)
    pos = _lattice_positions(row, col)
    anchors = _pick_pairs(pos, _candidate_anchors(w, row, col), None)
    return _assemble(pos, anchors)


def random_sheet(n: int, seed: int, jitter: float = 0.15) -> Construction:
    """Random geometric Henneberg construction on a jittered lattice (seeded)."""
    rng = np.random.default_rng(seed)
    w, row, col = _lattice_order(n)
    pos = _lattice_positions(row, col) + rng.uniform(-jitter, jitter, size=(n, 2))
    anchors = _pick_pairs(pos, _candidate_anchors(w, row, col), rng)
    return _assemble(pos, anchors)


def build_family(family: str, n: int, seed: int = 0, jitter: float = 0.15) -> Construction:
    """The construction of a named family."""
    if family == "strip":
        return strip(n)
    if family == "sheet":
        return sheet(n)
    if family == "random":
        return random_sheet(n, seed, jitter)
    raise ValueError(f"unknown family {family!r}")
