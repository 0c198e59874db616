"""Rigid graph families, the pebble game and the rigidity certificate."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine import ScenarioError, build_problem, load_scenario
from engine.graph.certificate import certify
from engine.graph.families import MIN_ASPECT, build_family, triangle_aspect
from engine.graph.pebble import pebble_game
from engine.graph.rigidity import rigidity_matrix, rigidity_rank

FAMILIES = ("strip", "sheet", "random")
MAX_DEGREE = {"strip": 4, "sheet": 7, "random": 8}


def test_pebble_game_hand_made_cases():
    # K4 minus an edge: minimally rigid
    r = pebble_game(4, np.array([[0, 1], [0, 2], [1, 2], [1, 3], [2, 3]]))
    assert r.independent and r.minimally_rigid
    # K4: six edges on four vertices, the last one is dependent
    r = pebble_game(4, np.array([[0, 1], [0, 2], [1, 2], [1, 3], [2, 3], [0, 3]]))
    assert not r.independent and r.bad_edge == 5 and set(r.bad_set) == {0, 1, 2, 3}
    # two triangles sharing a vertex: independent but flexible (4 free pebbles)
    r = pebble_game(5, np.array([[0, 1], [0, 2], [1, 2], [2, 3], [2, 4], [3, 4]]))
    assert r.independent and not r.minimally_rigid and r.free_pebbles == 4
    # a rigid and a flexible graph of the same size (n = 6, l = 9)
    rigid = np.array([[0, 1], [0, 2], [1, 2], [1, 3], [2, 3], [2, 4], [3, 4], [3, 5], [4, 5]])
    assert pebble_game(6, rigid).minimally_rigid
    # K4 (over-braced) plus a pendant path: 9 edges but not Laman
    flexible = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3], [3, 4], [4, 5], [2, 5]])
    r = pebble_game(6, flexible)
    assert not r.minimally_rigid and set(r.bad_set) >= {0, 1, 2, 3}


def _laman_brute_force(n: int, edges: list[tuple[int, int]]) -> bool:
    """Every subset of k ≥ 2 vertices spans at most 2k − 3 edges."""
    for k in range(2, n + 1):
        for subset in itertools.combinations(range(n), k):
            s = set(subset)
            if sum(1 for i, j in edges if i in s and j in s) > 2 * k - 3:
                return False
    return True


@settings(max_examples=150, deadline=None)
@given(st.integers(min_value=2, max_value=7).flatmap(
    lambda n: st.tuples(st.just(n), st.sets(
        st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)).filter(lambda e: e[0] < e[1]),
        max_size=2 * n))))
@pytest.mark.parametrize("compiled", [False, True])
def test_pebble_game_matches_brute_force_subset_count(compiled, case):
    n, edge_set = case
    edges = sorted(edge_set)
    result = pebble_game(n, np.array(edges, dtype=np.int64).reshape(-1, 2), compiled=compiled)
    assert result.independent == _laman_brute_force(n, edges)
    if not result.independent:
        k = len(result.bad_set)
        s = set(result.bad_set)
        spanned = sum(1 for i, j in edges if i in s and j in s)
        assert spanned > 2 * k - 3  # the reported set really breaks the count
        i, j = edges[result.bad_edge]
        assert i in s and j in s  # and it holds the reported dependent edge


@pytest.mark.parametrize("n", [3, 10, 57, 200])
@pytest.mark.parametrize("family", FAMILIES)
def test_numerical_rank_matches_numpy_and_the_singular_values(family, n):
    cons = build_family(family, n, seed=3)
    r = rigidity_matrix(cons.target, cons.edges).toarray()
    assert np.linalg.matrix_rank(r) == 2 * n - 3
    res = rigidity_rank(cons.target, cons.edges, 1e-12)
    sigma = np.linalg.svd(r, compute_uv=False)
    assert res.rank == 2 * n - 3 and res.infinitesimally_rigid and res.independent_rows
    np.testing.assert_allclose(res.conditioning, sigma[2 * n - 4] / sigma[0], rtol=1e-12)


def test_a_collinear_framework_is_not_infinitesimally_rigid():
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])  # a triangle flattened onto a line
    cert = certify(pos, np.array([[0, 1], [0, 2], [1, 2]]), 3)
    assert cert.peel.complete and not cert.peel.certified  # Laman, but a collinear step
    assert cert.laman.minimally_rigid and cert.infinitesimally_rigid is False
    assert cert.decided_by == "rank" and cert.rank.rank == 2


@pytest.mark.parametrize("n", [2, 3, 4, 5, 17, 100, 1001])
@pytest.mark.parametrize("family", FAMILIES)
def test_family_edge_count_degree_and_certificate(family, n):
    cons = build_family(family, n, seed=1)
    assert cons.edges.shape == (max(1, 2 * n - 3), 2)
    assert np.all(cons.edges[:, 0] < cons.edges[:, 1])
    assert len(np.unique(cons.edges, axis=0)) == cons.edges.shape[0]
    assert np.bincount(cons.edges.ravel(), minlength=n).max() <= MAX_DEGREE[family]
    assert np.all(triangle_aspect(cons.target, cons.anchors)[2:] >= MIN_ASPECT)
    # every vertex k >= 2 enters with exactly two edges to earlier vertices
    later = np.max(cons.edges, axis=1)
    assert np.array_equal(np.bincount(later, minlength=n)[2:], np.full(max(0, n - 2), 2))
    assert pebble_game(n, cons.edges).minimally_rigid


@pytest.mark.parametrize("n", [4, 50, 1000])
@pytest.mark.parametrize("family", FAMILIES)
def test_family_scenarios_satisfy_every_initial_constraint(family, n):
    prob = build_problem(load_scenario(family, {"graph.n": n, "run.seed": 5}))
    cert = prob.certificate
    assert cert.edge_count_ok and cert.laman.minimally_rigid
    assert cert.minimally_infinitesimally_rigid and cert.decided_by == "construction"
    i, j = prob.edges.ends.T
    d0 = np.linalg.norm(prob.initial.phi[i] - prob.initial.phi[j], axis=1)
    assert np.all(d0 > prob.edges.r) and np.all(d0 < prob.edges.R)
    assert np.all(np.abs(prob.initial.phi - prob.target - 0) <= 0.1 + 1e-12)  # bounded perturbation
    assert np.all(np.abs(prob.initial.q - prob.initial.phi) <= 0.1 + 1e-12)  # bounded arm offset
    np.testing.assert_array_equal(prob.generator.v_weight, 1.0)  # broadcast mode


def test_family_initial_conditions_are_seeded():
    a = build_problem(load_scenario("random", {"graph.n": 300, "run.seed": 1}))
    b = build_problem(load_scenario("random", {"graph.n": 300, "run.seed": 1}))
    c = build_problem(load_scenario("random", {"graph.n": 300, "run.seed": 2}))
    assert np.array_equal(a.initial.phi, b.initial.phi)
    assert np.array_equal(a.edges.ends, b.edges.ends)
    assert not np.array_equal(a.initial.phi, c.initial.phi)


def test_arm_parameter_band_and_rotation():
    prob = build_problem(load_scenario("sheet", {"graph.n": 100, "arms.theta_band": 0.1,
                                                 "graph.rotation": 0.5}))
    base = np.array(load_scenario("paper").arms.theta)[np.arange(100) % 4]
    rel = prob.arms.theta / base - 1.0
    assert np.all(np.abs(rel) <= 0.1) and rel.std() > 0.01
    i, j = prob.edges.ends.T
    d_t = np.linalg.norm(prob.target[i] - prob.target[j], axis=1)
    np.testing.assert_allclose(prob.edges.delta, d_t)


def test_a_perturbation_that_breaks_an_edge_is_refused():
    with pytest.raises(ScenarioError) as info:
        build_problem(load_scenario("strip", {"graph.n": 50, "graph.perturbation": 0.45}))
    assert info.value.key == "graph.perturbation"


def test_family_with_explicit_edges_is_refused():
    with pytest.raises(ScenarioError) as info:
        build_problem(load_scenario("strip", {"graph.edges": [[0, 1]]}))
    assert info.value.key == "graph.edges"


def test_an_explicit_non_laman_graph_names_the_failing_set():
    sc = load_scenario("paper", {"graph.edges": [[0, 1], [0, 2], [1, 2], [0, 3], [1, 3]],
                                 "graph.distances": [1.0, 1.414, 1.0, 1.0, 1.414]})
    # 5 edges on 4 agents, K4 minus an edge: Laman, and the peel certifies it exactly
    cert = build_problem(sc).certificate
    assert cert.decided_by == "peel" and cert.minimally_infinitesimally_rigid
    bad = load_scenario("paper", {"graph.n": 5,
                                  "graph.edges": [[0, 1], [0, 2], [1, 2], [0, 3], [1, 3],
                                                  [2, 3], [3, 4]],
                                  "graph.distances": [1.0] * 7,
                                  "graph.target": [[0, 0], [1, 0], [0.5, 0.8], [0.5, 0.3],
                                                   [2, 2]],
                                  "graph.initial": [[0, 0], [1, 0], [0.5, 0.8], [0.5, 0.3],
                                                    [2, 2]],
                                  "arms.q0": [[0, 0]] * 5})
    with pytest.raises(ScenarioError) as info:
        build_problem(bad)
    assert "Laman" in str(info.value) and "[0, 1, 2, 3]" in str(info.value)


def test_graph_show_draws_a_small_instance_and_refuses_a_huge_one(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    from engine.cli import main

    out = tmp_path / "sheet.png"
    assert main(["graph", "show", "sheet", "--set", "graph.n=60", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000
    capsys.readouterr()
    assert main(["graph", "show", "strip", "--set", "graph.n=20000", "--out",
                 str(tmp_path / "huge.png")]) == 2
    assert "too large to draw" in capsys.readouterr().err
    before = out.read_bytes()  # an existing image: replaced only when asked
    assert main(["graph", "show", "sheet", "--set", "graph.n=30", "--out", str(out)]) == 2
    assert "give --overwrite" in capsys.readouterr().err and out.read_bytes() == before
    assert main(["graph", "show", "sheet", "--set", "graph.n=30", "--out", str(out),
                 "--overwrite"]) == 0
    assert out.read_bytes() != before


def test_graph_check_reports_every_test(capsys):
    from engine.cli import main

    assert main(["graph", "check", "random", "--set", "graph.n=300"]) == 0
    out = capsys.readouterr().out
    for fragment in ("Laman count (pebble game)", "3 free pebbles", "Henneberg construction",
                     "rank of R at target", "sigma_2n-3/sigma_max", "decided by construction",
                     "Delta in (r_ij, R_ij)"):
        assert fragment in out
