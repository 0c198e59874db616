"""Rigidity certificates with known answers, each checked against an exact rank.

The exact rank of R(φ) is computed over the rationals (Fractions) for small frameworks,
so every verdict of the certificate (independent rows, infinitesimally rigid, minimally
infinitesimally rigid) is compared with the truth, not with another float computation.
"""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
import pytest

from engine import ScenarioError, build_problem, load_scenario
from engine.config import scenario_from_dict
from engine.graph.certificate import certify
from engine.graph.families import build_family
from engine.graph.pebble import pebble_game
from engine.graph.peel import peel


def exact_rank(pos: list[tuple[F, ...]], edges: list[tuple[int, int]]) -> int:
    """Rank of R over the rationals, by Gaussian elimination (positions in R^d)."""
    n, d = len(pos), len(pos[0])
    rows = []
    for i, j in edges:
        row = [F(0)] * (d * n)
        for k in range(d):
            row[d * i + k] = pos[i][k] - pos[j][k]
            row[d * j + k] = -(pos[i][k] - pos[j][k])
        rows.append(row)
    rank, col = 0, 0
    while rank < len(rows) and col < d * n:
        pivot = next((r for r in range(rank, len(rows)) if rows[r][col] != 0), None)
        if pivot is None:
            col += 1
            continue
        rows[rank], rows[pivot] = rows[pivot], rows[rank]
        for r in range(len(rows)):
            if r != rank and rows[r][col] != 0:
                f = rows[r][col] / rows[rank][col]
                rows[r] = [a - f * b for a, b in zip(rows[r], rows[rank], strict=True)]
        rank += 1
        col += 1
    return rank


def _grid(k: int) -> tuple[list, list]:
    """A k×k grid, every square cut by one diagonal (over-braced for k ≥ 3)."""
    pos = [(F(x), F(y)) for y in range(k) for x in range(k)]
    idx = lambda x, y: y * k + x  # noqa: E731
    edges = []
    for y in range(k):
        for x in range(k):
            if x + 1 < k:
                edges.append((idx(x, y), idx(x + 1, y)))
            if y + 1 < k:
                edges.append((idx(x, y), idx(x, y + 1)))
            if x + 1 < k and y + 1 < k:
                edges.append((idx(x, y), idx(x + 1, y + 1)))
    return pos, edges


def _complete(n: int) -> tuple[list, list]:
    """K_n on integer points near a circle of radius 10 (no three collinear)."""
    angles = 2 * np.pi * np.arange(n) / n + 0.3
    pos = [(F(round(10 * np.cos(a))), F(round(10 * np.sin(a)))) for a in angles]
    return pos, [(i, j) for i in range(n) for j in range(i + 1, n)]


def _prism(kind: str) -> tuple[list, list]:
    """Two triangles joined by three bars: generic, bars concurrent, or bars parallel."""
    inner = [(F(0), F(0)), (F(4), F(0)), (F(1), F(3))]
    if kind == "parallel":  # the outer triangle is the inner one translated: bars parallel
        outer = [(x + F(5), y + F(1)) for x, y in inner]
    elif kind == "concurrent":  # outer = 2 × inner about (1, 1): the bars meet at (1, 1)
        c = (F(1), F(1))
        outer = [(c[0] + 2 * (x - c[0]), c[1] + 2 * (y - c[1])) for x, y in inner]
    else:
        outer = [(F(7), F(1)), (F(10), F(5)), (F(6), F(8))]
    edges = [(0, 1), (1, 2), (0, 2), (3, 4), (4, 5), (3, 5), (0, 3), (1, 4), (2, 5)]
    return inner + outer, edges


def _k33(on_conic: bool) -> tuple[list, list]:
    """K3,3: generic, or all six vertices on one conic (then infinitesimally flexible)."""
    if on_conic:  # points of the parabola y = x²
        pos = [(F(x), F(x * x)) for x in (-3, -1, 2, -2, 1, 3)]
    else:
        pos = [(F(0), F(0)), (F(5), F(1)), (F(2), F(6)), (F(7), F(4)), (F(1), F(3)),
               (F(6), F(7))]
    return pos, [(i, j) for i in range(3) for j in range(3, 6)]


def _henneberg(offset: F) -> tuple[list, list]:
    """An 11-vertex Henneberg type-I framework; the last vertex sits off the line of its
    anchors by ``offset`` times their distance (0: collinear)."""
    pos = [(F(0), F(0)), (F(3), F(1))]
    edges = [(0, 1)]
    rng = np.random.default_rng(4)
    for k in range(2, 10):
        pos.append((F(int(rng.integers(-9, 10))), F(int(rng.integers(-9, 10)))))
        a, b = (int(x) for x in rng.choice(k, 2, replace=False))
        edges += [(a, k), (b, k)]
    a, b = 3, 7
    (ax, ay), (bx, by) = pos[a], pos[b]
    # midpoint of a-b, moved along the normal by offset · |a - b| (rationally: the normal
    # (−(by − ay), bx − ax) has length |a − b|)
    pos.append(((ax + bx) / 2 - offset * (by - ay), (ay + by) / 2 + offset * (bx - ax)))
    edges += [(a, 10), (b, 10)]
    return pos, edges


def _non_laman() -> tuple[list, list]:
    """2n − 3 edges, not Laman: a K4 (6 > 5 edges) sharing one vertex with a triangle."""
    pos = [(F(0), F(0)), (F(4), F(0)), (F(1), F(3)), (F(3), F(2)), (F(6), F(3)), (F(5), F(-2))]
    edges = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3), (3, 4), (4, 5), (3, 5)]
    return pos, edges


CASES = {
    "path (under-braced)": ([(F(k), F(k * k % 7)) for k in range(10)],
                            [(k, k + 1) for k in range(9)]),
    "K4 (over-braced)": _complete(4),
    "K5 (over-braced)": _complete(5),
    "triangulated 5x5 grid": _grid(5),
    "prism, generic": _prism("generic"),
    "prism, concurrent bars": _prism("concurrent"),
    "prism, parallel bars": _prism("parallel"),
    "K3,3 generic": _k33(False),
    "K3,3 on a conic": _k33(True),
    "collinear Henneberg step": _henneberg(F(0)),
    "Henneberg, 1e-6 off the line": _henneberg(F(1, 10**6)),
    "Henneberg, 1e-9 off the line": _henneberg(F(1, 10**9)),
    "non-Laman with 2n-3 edges": _non_laman(),
}


@pytest.mark.parametrize("case", list(CASES))
def test_certificate_agrees_with_the_exact_rank(case):
    pos_q, edge_list = CASES[case]
    n, l = len(pos_q), len(edge_list)
    rank = exact_rank(pos_q, edge_list)
    cert = certify(np.array(pos_q, dtype=float), np.array(edge_list), n)
    assert cert.independent_rows == (rank == l), case
    assert cert.infinitesimally_rigid == (rank == 2 * n - 3), case
    assert cert.minimally_infinitesimally_rigid == (rank == 2 * n - 3 == l), case
    if cert.rank is not None and cert.rank.rank is not None:
        assert cert.rank.rank == rank, case  # the numerical rank is the exact one


def test_the_known_answers_are_what_the_cases_claim():
    """The exact ranks themselves: flexible where the geometry says so."""
    def rigid(case):
        pos, edges = CASES[case]
        return exact_rank(pos, edges) == 2 * len(pos) - 3

    assert not rigid("path (under-braced)")
    assert rigid("K4 (over-braced)") and rigid("K5 (over-braced)")
    assert rigid("triangulated 5x5 grid")
    assert rigid("prism, generic") and not rigid("prism, concurrent bars")
    assert not rigid("prism, parallel bars")
    assert rigid("K3,3 generic") and not rigid("K3,3 on a conic")
    assert not rigid("collinear Henneberg step")
    assert rigid("Henneberg, 1e-6 off the line") and rigid("Henneberg, 1e-9 off the line")
    assert not rigid("non-Laman with 2n-3 edges")


#: Frameworks in R^3 with their exact rank's verdict: rigid iff rank R = 3n − 6 ([D11]).
SPATIAL = {
    # the triangular bipyramid: a triangle and two apexes off its plane, 9 = 3·5 − 6 edges
    "bipyramid": ([(0, 0, 0), (4, 0, 0), (1, 3, 0), (2, 1, 3), (1, 2, -2)],
                  [(0, 1), (1, 2), (0, 2), (3, 0), (3, 1), (3, 2), (4, 0), (4, 1), (4, 2)],
                  True),
    # the bipyramid less one edge: a hinge about the edge (0, 1)
    "hinge": ([(0, 0, 0), (4, 0, 0), (1, 3, 0), (2, 1, 3), (1, 2, -2)],
              [(0, 1), (1, 2), (0, 2), (3, 0), (3, 1), (4, 0), (4, 1), (4, 2)], False),
    # an octahedron (12 = 3·6 − 6 edges, Cauchy: rigid when convex and generic)
    "octahedron": ([(3, 0, 0), (-3, 1, 0), (0, 3, 1), (1, -3, 0), (0, 1, 3), (1, 0, -3)],
                   [(0, 2), (0, 3), (0, 4), (0, 5), (1, 2), (1, 3), (1, 4), (1, 5), (2, 4),
                    (2, 5), (3, 4), (3, 5)], True),
    # an octahedron with four coplanar vertices (its equator 0, 2, 1, 3): still convex,
    # so still infinitesimally rigid (Dehn); coplanarity alone is no flex
    "octahedron, flat equator": (
        [(3, 0, 0), (-3, 0, 0), (0, 3, 0), (0, -3, 0), (0, 1, 3), (1, 0, -3)],
        [(0, 2), (0, 3), (0, 4), (0, 5), (1, 2), (1, 3), (1, 4), (1, 5), (2, 4), (2, 5),
         (3, 4), (3, 5)], True),
    # the bipyramid with an apex in its base's plane: that apex moves off the plane
    "bipyramid, apex in the base plane": (
        [(0, 0, 0), (4, 0, 0), (1, 3, 0), (2, 1, 3), (5, 4, 0)],
        [(0, 1), (1, 2), (0, 2), (3, 0), (3, 1), (3, 2), (4, 0), (4, 1), (4, 2)], False),
}


@pytest.mark.parametrize("case", sorted(SPATIAL))
def test_the_rank_in_space_is_the_exact_one(case):
    """R and its numerical rank in d = 3 (d columns per vertex, 6 trivial motions) agree
    with the exact rank over the rationals on frameworks whose rigidity is known."""
    from engine.graph.rigidity import rigid_rank, rigidity_rank

    pos, edges, rigid = SPATIAL[case]
    exact = exact_rank([tuple(F(c) for c in p) for p in pos], edges)
    assert (exact == 3 * len(pos) - 6) == rigid, case
    res = rigidity_rank(np.array(pos, float), np.array(edges), 1e-12)
    assert res.rank == exact and res.infinitesimally_rigid == rigid, case
    assert rigid_rank(len(pos), 3) == 3 * len(pos) - 6


def test_messages_print_the_compared_quantity():
    pos, edges = CASES["prism, concurrent bars"]
    data = {"name": "prism", "graph": {
        "n": 6, "edges": [list(e) for e in edges], "target": [[float(x), float(y)] for x, y in pos],
        "initial": [[float(x), float(y)] for x, y in pos]},
        "arms": {"q0": [[0.1, 0.2]] * 6}}
    with pytest.raises(ScenarioError) as info:
        build_problem(scenario_from_dict(data))
    msg = str(info.value)
    assert "not infinitesimally rigid" in msg and "sigma_2n-3/sigma_max" in msg
    assert "graph.rigidity_tol = 1e-12" in msg


def _explicit(family: str, n: int, shuffle: bool):
    cons = build_family(family, n, seed=2)
    edges, pos = cons.edges, cons.target
    if shuffle:
        rng = np.random.default_rng(0)
        perm = rng.permutation(n)
        inv = np.argsort(perm)
        edges = np.sort(inv[edges], axis=1)[rng.permutation(len(edges))]
        pos = pos[perm]
    return pos, edges


@pytest.mark.parametrize("shuffle", [False, True])
@pytest.mark.parametrize("family", ["strip", "sheet"])
def test_explicit_large_graphs_certify_by_the_peel(family, shuffle):
    """An explicit strip or sheet of 2·10⁴ agents certifies in O(n) (the zig-zag strip was
    refused above ~7 600 agents when the certificate used λ_min(R Rᵀ))."""
    n = 20_000
    pos, edges = _explicit(family, n, shuffle)
    cert = certify(pos, edges, n, rank_limit=0)
    assert cert.decided_by == "peel" and cert.minimally_infinitesimally_rigid
    assert cert.peel.removed == n - 2
    sc = scenario_from_dict({"name": f"explicit {family}", "graph": {
        "n": n, "edges": edges.tolist(), "target": pos.tolist(),
        "initial": (pos + 0.01).tolist()}, "arms": {"q0": np.zeros((n, 2)).tolist()},
        "generator": {"velocity_mode": "broadcast"}})
    prob = build_problem(sc)  # a user's own large graph runs
    assert prob.certificate.decided_by == "peel"


def test_compiled_kernels_agree_with_the_python_oracles():
    n = 4000
    for family in ("strip", "sheet", "random"):
        for shuffle in (False, True):
            pos, edges = _explicit(family, n, shuffle)
            assert pebble_game(n, edges, compiled=True) == pebble_game(n, edges, compiled=False)
            assert peel(pos, edges, n, 1e-12, compiled=True) == peel(pos, edges, n, 1e-12,
                                                                     compiled=False)
    # a dependent edge: the same witness from both
    pos, edges = _explicit("sheet", n, True)
    extra = np.vstack([edges[:-1], [[0, 5], [0, 9]]])
    a = pebble_game(n, extra, compiled=True)
    b = pebble_game(n, extra, compiled=False)
    assert a == b and not a.independent and a.bad_edge is not None


def test_the_paper_case_is_certified_exactly():
    cert = build_problem(load_scenario("paper")).certificate
    assert cert.decided_by == "peel" and cert.minimally_infinitesimally_rigid
    assert cert.conditioning == pytest.approx((3 - 5**0.5) / 2, rel=1e-12)
