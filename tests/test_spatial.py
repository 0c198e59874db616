"""Rigid graphs in space: the 3-D Henneberg families, their construction certificate and
the degree-3 peel, each against the rank of R(φ), exact over the rationals where small."""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
import pytest

from engine.graph.rigidity import rigid_rank, rigidity_rank
from engine.graph.spatial import (
    MIN_VOLUME_ASPECT,
    build_space_family,
    peel_space,
    tetrahelix,
)

from .test_rigidity import SPATIAL, exact_rank


def _exact(pos: np.ndarray, edges: np.ndarray) -> int:
    """The exact rank of R at the float positions (each float is a rational)."""
    return exact_rank([tuple(F(float(c)) for c in p) for p in pos], edges.tolist())


@pytest.mark.parametrize("family", ["tetrahelix", "lattice", "random"])
@pytest.mark.parametrize("n", [3, 4, 5, 9, 16])
def test_small_constructions_are_rigid_by_the_exact_rank(family, n):
    c = build_space_family(family, n, seed=n)
    assert c.edges.shape == (3 * n - 6, 2) and np.all(c.edges[:, 0] < c.edges[:, 1])
    assert len({tuple(e) for e in c.edges.tolist()}) == 3 * n - 6  # no edge twice
    assert c.min_aspect > MIN_VOLUME_ASPECT
    assert _exact(c.target, c.edges) == rigid_rank(n, 3) == 3 * n - 6


def test_the_tetrahelix_has_unit_edges_and_regular_tetrahedra():
    c = tetrahelix(40)
    lengths = np.linalg.norm(c.target[c.edges[:, 0]] - c.target[c.edges[:, 1]], axis=1)
    np.testing.assert_allclose(lengths, 1.0, atol=1e-12)
    assert np.bincount(c.edges.ravel()).max() == 6
    res = rigidity_rank(c.target, c.edges, 1e-12)
    assert res.rank == 3 * 40 - 6 and res.infinitesimally_rigid


def test_the_layered_lattice_is_mostly_unit_edges_with_bounded_degree():
    """A, B, C layers of unit triangular lattices: unit nearest neighbours, so most edges
    are unit and most tetrahedra regular; the degree stays bounded as n grows; no seed."""
    from engine.graph.spatial import LAYER, layered_lattice

    for n, unit in ((200, 0.8), (3000, 0.9)):  # measured 0.805, 0.918: the block's faces
        c = layered_lattice(n)
        lengths = np.linalg.norm(c.target[c.edges[:, 0]] - c.target[c.edges[:, 1]], axis=1)
        assert np.mean(np.abs(lengths - 1.0) < 1e-12) > unit and lengths.min() > 1 - 1e-12
        assert np.bincount(c.edges.ravel()).max() <= 12
        assert c.min_aspect > MIN_VOLUME_ASPECT
        assert len(np.unique(np.round(c.target[:, 2] / LAYER, 9))) >= 3  # layered
    assert np.array_equal(layered_lattice(500).edges, layered_lattice(500).edges)
    res = rigidity_rank(layered_lattice(200).target, layered_lattice(200).edges, 1e-12)
    assert res.rank == 3 * 200 - 6 and res.infinitesimally_rigid


@pytest.mark.parametrize("family", ["tetrahelix", "lattice", "random"])
def test_the_peel_certifies_the_families_under_any_labelling(family):
    """An explicit graph that is a construction in disguise (labels shuffled) is peeled
    back to a triangle; the numerical rank agrees."""
    c = build_space_family(family, 400, seed=7)
    perm = np.random.default_rng(1).permutation(400)
    pos = np.empty_like(c.target)
    pos[perm] = c.target
    edges = perm[c.edges]
    peeled = peel_space(pos, edges)
    assert peeled.certified and peeled.order.size == 400 - 3, peeled.reason
    assert rigidity_rank(pos, edges, 1e-12).infinitesimally_rigid


@pytest.mark.parametrize("family", ["tetrahelix", "lattice", "random"])
def test_the_compiled_peel_is_the_python_peel(family):
    """From `COMPILED_FROM` vertices on the degree-3 peel runs in the plane's Taichi kernel
    at degree 3: the same removals and anchors as the Python oracle, the same certificate
    as the Python peel that checks each step as it goes."""
    from engine.graph.compiled import COMPILED_FROM
    from engine.graph.peel import peel_sequence
    from engine.graph.spatial import _aspect, _judge

    n = COMPILED_FROM + 500
    c = build_space_family(family, n, seed=3)
    rng = np.random.default_rng(5)
    perm = rng.permutation(n)
    pos = np.empty_like(c.target)
    pos[perm] = c.target
    edges = perm[c.edges][rng.permutation(len(c.edges))]
    kernel = peel_sequence(n, edges, compiled=True, degree=3)
    python = peel_sequence(n, edges, compiled=False, degree=3)
    np.testing.assert_array_equal(kernel[0], python[0])
    np.testing.assert_array_equal(kernel[1], python[1])
    def off_plane(v, near):
        return float(_aspect(pos[[v]], *(pos[[w]] for w in near))[0]) > MIN_VOLUME_ASPECT

    checking = peel_sequence(n, edges, degree=3, admit=off_plane)
    fast, slow = peel_space(pos, edges), _judge(pos, edges, *checking, MIN_VOLUME_ASPECT)
    assert fast.certified and slow.certified
    assert fast.min_aspect == pytest.approx(slow.min_aspect)


def test_a_thin_step_in_the_peels_order_falls_back_to_the_checking_peel():
    """A vertex on its neighbours' plane: the combinatorial order peels it (a thin step),
    the checking peel then tries the others and refuses; the exact rank agrees."""
    good, good_edges, _ = SPATIAL["bipyramid"]
    pos, edges = np.array(good, float), np.array(good_edges)
    res = peel_space(pos, edges)
    assert res.certified
    # a sixth vertex on the plane of three of the bipyramid's: thin in any order, refused
    flat = np.vstack([pos, pos[:3].mean(axis=0)])
    flat_edges = np.vstack([edges, [[5, 0], [5, 1], [5, 2]]])
    thin = peel_space(flat, flat_edges)
    assert not thin.certified and _exact(flat, flat_edges) < 3 * 6 - 6


#: Frameworks the count alone would pass (l = 3n − 6) but that are flexible: the double
#: banana (two bipyramids hinged on their apexes, no edge between them) and a bipyramid
#: with an apex in its base's plane.
def _double_banana() -> tuple[np.ndarray, np.ndarray]:
    pos = np.array([[0, 0, 3], [0, 0, -3], [2, 0, 0], [-1, 2, 0], [-1, -2, 1],
                    [5, 1, 0], [7, 3, 1], [6, -2, 0]], float)
    edges = []
    for tri in ((2, 3, 4), (5, 6, 7)):
        edges += [(tri[0], tri[1]), (tri[0], tri[2]), (tri[1], tri[2])]
        edges += [(apex, v) for apex in (0, 1) for v in tri]
    return pos, np.array(edges)


def test_the_peel_never_certifies_a_flexible_framework():
    pos, edges = _double_banana()
    assert edges.shape[0] == 3 * 8 - 6
    assert _exact(pos, edges) < 3 * 8 - 6  # flexible: the count is not enough
    assert not peel_space(pos, edges).certified
    flat, flat_edges, rigid = SPATIAL["bipyramid, apex in the base plane"]
    assert not rigid and not peel_space(np.array(flat, float), np.array(flat_edges)).certified
    hinge, hinge_edges, _ = SPATIAL["hinge"]  # one edge short: refused on the count
    res = peel_space(np.array(hinge, float), np.array(hinge_edges))
    assert not res.certified and "3n - 6" in res.reason
    good, good_edges, _ = SPATIAL["bipyramid"]
    assert peel_space(np.array(good, float), np.array(good_edges)).certified


#: A swarm in space: eight point masses on a tetrahelix (m = d = 3, [D11]).
SPACE_SWARM = {"graph.family": "tetrahelix", "graph.n": 8, "arms.model": "point_mass",
               "arms.theta": [[1.0]], "run.t_end": 2.0, "run.sample_dt": 0.05}


def _executors_agree(prob, tol: float = 1e-6) -> None:
    """Run ``prob`` on both executors: neither fails, and φ, q, x̂ (three coordinates or
    joints each) agree to ``tol`` at every sample."""
    from engine import simulate

    eng = simulate(prob, "taichi", keep_frames=True)
    ref = simulate(prob, "reference", keep_frames=True)
    assert eng.failure is None and ref.failure is None
    for name in ("phi", "q", "xhat"):
        a = np.stack([getattr(f, name) for f in eng.frames])
        b = np.stack([getattr(f, name) for f in ref.frames])
        assert a.shape[-1] == 3 and np.abs(a - b).max() < tol, name


def test_a_swarm_in_space_runs_on_both_executors_and_they_agree():
    """Module I in R³ and Module II with three joints per agent: the engine against the
    reference over 2 s (φ, q, x̂ to 1e-6), the certificate by construction in 3-D."""
    from engine import build_problem, load_scenario

    prob = build_problem(load_scenario("strip", SPACE_SWARM))
    assert prob.dims.d == prob.dims.m == 3 and prob.l == 3 * 8 - 6
    cert = prob.certificate
    assert cert.d == 3 and cert.decided_by == "construction" and cert.edge_count_ok
    assert "3n-6 = 18" in cert.summary() and "Laman" not in cert.summary()
    _executors_agree(prob)


def test_a_lattice_swarm_in_space_runs_on_both_executors_and_they_agree():
    """The built-in `lattice3d_point_mass` (the scenario of the 10⁵-agent runs)."""
    from engine import build_problem, load_scenario

    prob = build_problem(load_scenario("lattice3d_point_mass", {
        "graph.n": 10, "run.t_end": 2.0, "run.sample_dt": 0.05}))
    assert prob.l == 3 * 10 - 6 and prob.certificate.decided_by == "construction"
    assert prob.arms.plant.models == ("point_mass",) and prob.dims.m == 3
    _executors_agree(prob)


def test_a_planar_arm_in_space_is_refused_by_name():
    from engine import ScenarioError, build_problem, load_scenario

    with pytest.raises(ScenarioError, match=r"needs m = d = 3"):
        build_problem(load_scenario("strip", {"graph.family": "tetrahelix", "graph.n": 8}))


def test_a_run_in_space_is_written_drawn_animated_and_exported(tmp_path):
    """The file's boxes have dimension 3; the figures draw one axis per joint and the
    formation seen from above; the animation and the 3-D export read it."""
    pytest.importorskip("matplotlib")
    import h5py

    from engine.cli import main

    run = tmp_path / "space.h5"
    argv = ["run", "strip", "--t-end", "0.3", "--out", str(run), "--quiet"]
    for key, value in SPACE_SWARM.items():
        if key != "run.t_end":
            argv += ["--set", f"{key}={value!r}".replace("'", '"')]
    assert main(argv) == 0
    with h5py.File(run, "r") as f:
        assert f["particles/virtual/box"].attrs["dimension"] == 3
        assert f["particles/virtual/position/value"].shape[-1] == 3
    assert main(["plot", str(run), "--out", str(tmp_path / "figs"), "--only",
                 "fig2_trajectories", "fig8_observer_errors"]) == 0
    _fig2_in_space(run)
    assert main(["animate", str(run), "--out", str(tmp_path / "a.gif"), "--quiet"]) == 0
    _turning_camera(run, tmp_path)
    assert main(["export", str(run), str(tmp_path / "e.h5")]) == 0
    with h5py.File(tmp_path / "e.h5", "r") as f, h5py.File(run, "r") as g:
        np.testing.assert_allclose(f["particles/agents/position/value"][-1] / 1e9,
                                   g["particles/virtual/position/value"][-1])


def _fig2_in_space(run) -> None:
    """Fig. 2 of a formation in space: a 3-D view and the x–y, x–z, y–z projections, each
    with every edge at the start (dashed) and the end (solid); the projections carry a
    safety circle per agent, and their end edges join the file's final φ in their plane."""
    import h5py

    from engine.analysis import figures
    from engine.io.reader import open_run

    with open_run(run) as r:
        fig = figures.draw(r, only=["fig2_trajectories"])["fig2_trajectories"]
    with h5py.File(run, "r") as f:
        last = f["particles/virtual/position/value"][-1]
        n, l = last.shape[0], f["connectivity/edges"].shape[0]
    view, *planes = fig.axes
    assert view.name == "3d"
    assert [ax.get_title() for ax in planes] == ["x-y projection", "x-z projection",
                                                 "y-z projection"]
    for ax in (view, *planes):
        for style in ("--", "-"):
            edges = [ln for ln in ax.get_lines()
                     if ln.get_linestyle() == style and len(ln.get_xdata()) == 2]
            assert len(edges) == l, (ax.get_title(), style)
    for ax, plane in zip(planes, ((0, 1), (0, 2), (1, 2)), strict=True):
        assert len(ax.patches) == n
        solid = [ln for ln in ax.get_lines() if ln.get_linestyle() == "-"
                 and len(ln.get_xdata()) == 2]
        ends = np.concatenate([ln.get_xydata() for ln in solid])
        gap = np.abs(ends[:, None, :] - last[None, :, list(plane)]).sum(-1).min(1)
        assert gap.max() < 1e-12, ax.get_title()


def _turning_camera(run, tmp_path) -> None:
    """A formation in space is animated in a 3-D view: with the camera fixed and turning
    the first frames are the same picture and the last differ; its density image is the
    x–y projection."""
    from PIL import Image, ImageSequence

    from engine.analysis.animate import animate

    def frames(turn: float) -> list[np.ndarray]:
        made = animate(run, tmp_path / f"turn{turn:g}.gif", max_frames=4, turn=turn)
        assert made.view == "3-D view" and made.mode == "agents"
        with Image.open(made.path) as im:
            return [np.asarray(f.convert("RGB"), dtype=float) for f in ImageSequence.Iterator(im)]

    fixed, turning = frames(0.0), frames(90.0)
    assert np.array_equal(fixed[0], turning[0])
    assert np.abs(fixed[-1] - turning[-1]).mean() > 1.0
    dense = animate(run, tmp_path / "dense.gif", max_frames=2, max_agents=4)
    assert dense.mode == "density" and dense.view == "x-y projection"


def test_the_paper_case_in_space_engine_against_reference():
    """`paper3d`: five three-joint spatial arms (`serial`) on a triangular bipyramid,
    certified by the peel; engine and reference agree to 1e-6 in φ, q and x̂ over its first
    second (`ppc-swarm validate paper3d` compares the 20 s, results/paper3d; its reference
    takes 33 min on the 2-core development machine)."""
    from engine import build_problem, load_scenario

    prob = build_problem(load_scenario("paper3d", {"run.t_end": 1.0, "run.sample_dt": 0.05}))
    assert (prob.dims.n, prob.dims.d, prob.dims.m) == (5, 3, 3) and prob.l == 9
    assert prob.certificate.decided_by == "peel" and prob.certificate.d == 3
    _executors_agree(prob)


def test_explicit_graphs_in_space_are_certified_or_refused_by_name():
    from engine import ScenarioError, build_problem, load_scenario

    base = {"graph.n": 8, "arms.model": "point_mass", "arms.theta": [[1.0]]}
    pos, edges = _double_banana()
    banana = {**base, "graph.family": "explicit", "graph.edges": edges.tolist(),
              "graph.target": pos.tolist(), "graph.initial": (pos + 0.05).tolist()}
    with pytest.raises(ScenarioError, match=r"graph\.target.*not infinitesimally rigid"):
        build_problem(load_scenario("strip", banana))
    with pytest.raises(ScenarioError, match=r"3n-6 = 18"):
        build_problem(load_scenario("strip", {**banana, "graph.edges": edges[:-1].tolist()}))
    with pytest.raises(ScenarioError, match=r"2 \(the plane\) or 3"):
        build_problem(load_scenario("strip", {**banana, "graph.target": [[0, 0, 0, 0]] * 8}))


@pytest.mark.parametrize("scenario, sets", [
    ("paper3d", {}),  # explicit: the degree-3 peel
    ("lattice3d_point_mass", {"graph.n": 40}),  # a family: its construction
    ("lattice3d", {"graph.family": "tetrahelix", "graph.n": 25}),
    ("lattice3d", {"graph.family": "random3d", "graph.n": 30}),
])
def test_graph_check_in_space_certifies_in_the_scenarios_dimension(capsys, scenario, sets):
    """`graph check` judges a formation in space by its own count (3n − 6), its construction
    or degree-3 peel and the rank 3n − 6, with no Laman count ([D11]); it passed nothing
    before (it applied the plane's 2n − 3 and pebble game to every graph)."""
    import json

    from engine import load_scenario
    from engine.certify import check_graph
    from engine.cli import main

    args = [a for key, value in sets.items() for a in ("--set", f"{key}={json.dumps(value)}")]
    assert main(["graph", "check", scenario, "--quiet", *args]) == 0
    out = capsys.readouterr().out
    assert "3n-6 = " in out and "sigma_3n-6/sigma_max" in out
    assert "2n-3" not in out and "FAIL" not in out and "degree-2" not in out
    check = check_graph(load_scenario(scenario, sets))
    cert = check.certificate
    assert check.ok and cert.d == 3 and cert.laman is None and cert.rank is not None
    assert cert.rank.infinitesimally_rigid and cert.l == rigid_rank(cert.n, 3)


def test_graph_show_draws_a_formation_in_space(tmp_path):
    """`graph show` of a formation in space writes its 3-D view and three projections (it
    stopped with matplotlib's traceback before)."""
    pytest.importorskip("matplotlib")
    from engine.cli import main

    out = tmp_path / "graph.png"
    assert main(["graph", "show", "paper3d", "--out", str(out)]) == 0
    import matplotlib.image

    image = matplotlib.image.imread(out)
    assert image.shape[0] > 800 and image.shape[1] > 800  # the 2 × 2 panels at 120 dpi
