"""A planar realisation of desired distances on a Henneberg type-I graph.

Given only Δ_ij, `realise` places the vertices along the degree-2 peel in reverse: the
last edge on the x axis, then each vertex at the intersection of the two circles about
its anchors (the side with positive orientation). A vertex whose circles do not meet
(the triangle inequality fails) proves that no planar framework has these distances.
"""

from __future__ import annotations

import numpy as np

from ..errors import ScenarioError
from .peel import peel_sequence


def realise(n: int, edges: np.ndarray, delta: np.ndarray,
            runtime: tuple[str, int] = ("f64", 0)) -> np.ndarray:
    """[n, 2] positions (m) whose edge lengths are ``delta`` [l] (m) on ``edges`` [l, 2].

    Raises `ScenarioError` on ``graph.distances`` when a triangle cannot close, and on
    ``graph.target`` when the graph has no type-I construction (a realisation must then be
    given).
    """
    order, anchors = peel_sequence(n, edges, runtime=runtime)
    if len(order) != n - 2:
        raise ScenarioError("graph.target", [], "needed with graph.distances on a graph "
                            "without a degree-2 (Henneberg type-I) construction: give a "
                            "realisation of the distances")
    index = {(int(a), int(b)): e for e, (a, b) in enumerate(np.sort(edges, axis=1))}

    def length(a: int, b: int) -> tuple[int, float]:
        e = index[(min(a, b), max(a, b))]
        return e, float(delta[e])

    pos = np.full((n, 2), np.nan)
    peeled = np.zeros(n, bool)
    peeled[order] = True
    a, b = (int(v) for v in np.nonzero(~peeled)[0])
    pos[a] = 0.0, 0.0
    pos[b] = length(a, b)[1], 0.0
    for v in order[::-1]:
        v = int(v)
        p, q = (int(u) for u in anchors[v])
        e1, d1 = length(v, p)
        e2, d2 = length(v, q)
        base = pos[q] - pos[p]
        big_d = float(np.hypot(*base))
        x = (d1 * d1 - d2 * d2 + big_d * big_d) / (2 * big_d)
        y2 = d1 * d1 - x * x
        if not y2 >= 0:
            raise ScenarioError(
                f"graph.distances[{e1}]", d1,
                f"edges {e1} ({v}, {p}) and {e2} ({v}, {q}) of lengths {d1:g} and {d2:g} "
                f"cannot meet at distance {big_d:g} between agents {p} and {q} (triangle "
                "inequality): no planar framework realises these distances")
        unit = base / big_d
        normal = np.array([-unit[1], unit[0]])
        pos[v] = pos[p] + x * unit + np.sqrt(y2) * normal
    return pos
