"""A scenario's ``[graph]`` resolved into edges, desired distances, φ(0) and a certificate.

Explicit graphs are checked (ids, loops, duplicates, shapes) and certified in full; the
families build their own Henneberg construction (`engine.graph.families`), which
certifies them in O(n) (docs/model.md §1, §6).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config.arrays import shaped
from ..config.schema import Scenario
from ..errors import ScenarioError
from .certificate import Certificate, certify, certify_in_space
from .families import build_family
from .realise import realise
from .rigidity import PLANE, count_label, rigid_rank
from .spatial import SPACE, build_space_family

#: The scenario's 3-D family names and their `engine.graph.spatial` constructions.
SPACE_FAMILIES = {"tetrahelix": "tetrahelix", "lattice3d": "lattice", "random3d": "random"}


@dataclass(frozen=True)
class ResolvedGraph:
    """The resolved formation graph of a scenario."""

    edges: np.ndarray  #: [l, 2] i < j
    target: np.ndarray | None  #: [n, d] φ* (m)
    delta: np.ndarray  #: [l] Δ_ij (m)
    phi0: np.ndarray  #: [n, d] φ(0) (m)
    certificate: Certificate


def resolve_graph(sc: Scenario) -> ResolvedGraph:
    """The graph of ``sc``: explicit (checked and certified in full) or a family."""
    return _explicit_graph(sc) if sc.graph.family == "explicit" else _family_graph(sc)


def _check_edges(edges: np.ndarray, n: int) -> np.ndarray:
    """Edges sorted within each row (i < j); ids in range, no loops, no duplicates."""
    if edges.shape[0] == 0:
        raise ScenarioError("graph.edges", [], "expected at least one edge")
    bad = (edges < 0).any(1) | (edges >= n).any(1) | (edges[:, 0] == edges[:, 1])
    if bad.any():
        e = int(np.argmax(bad))
        raise ScenarioError(f"graph.edges[{e}]", edges[e].tolist(),
                            f"expected two different agent ids in 0..{n - 1}")
    ordered = np.sort(edges, axis=1)
    key = ordered[:, 0] * n + ordered[:, 1]
    order = np.argsort(key, kind="stable")
    dup = np.nonzero(np.diff(key[order]) == 0)[0]
    if dup.size:
        e = int(order[dup[0] + 1])
        raise ScenarioError(f"graph.edges[{e}]", ordered[e].tolist(), "duplicate edge")
    return ordered


def dimension(g) -> int:
    """d of a scenario's graph (``[graph]``) before it is built: a family's (3 for those of
    `SPACE_FAMILIES`), or an explicit graph's, the width of its target (or initial) rows,
    2 or 3 ([D11])."""
    if g.family != "explicit":
        return SPACE if g.family in SPACE_FAMILIES else PLANE
    rows = g.target or g.initial
    d = len(rows[0]) if rows else PLANE
    if d not in (PLANE, SPACE):
        raise ScenarioError("graph.target" if g.target else "graph.initial", list(rows[0]),
                            "expected positions of 2 (the plane) or 3 (space) coordinates")
    return d


def _explicit_graph(sc: Scenario) -> ResolvedGraph:
    g, n = sc.graph, sc.graph.n
    edges = _check_edges(shaped(g.edges, (len(g.edges), 2), "graph.edges", int)
                         if g.edges else np.zeros((0, 2), int), n)
    l = edges.shape[0]
    d = dimension(g)
    target = shaped(g.target, (n, d), "graph.target") if g.target else None
    if g.distances:
        delta = shaped(g.distances, (l,), "graph.distances")
        if target is None and d != PLANE:
            raise ScenarioError("graph.target", [], "a framework in space needs its target "
                                "positions (distances alone are realised in the plane only)")
        if target is None and l == rigid_rank(n, PLANE):
            target = realise(n, edges, delta, runtime=(sc.run.precision, sc.run.threads))
    elif target is not None:
        delta = np.linalg.norm(target[edges[:, 0]] - target[edges[:, 1]], axis=1)
        if np.any(delta <= 0):
            e = int(np.argmax(delta <= 0))
            raise ScenarioError("graph.target", "<positions>", f"edge {e} has zero desired length")
    else:
        raise ScenarioError("graph.distances", [], "expected [l] distances or graph.target")
    if not g.initial:
        raise ScenarioError("graph.initial", [], f"expected [n, d] = [{n}, {d}] initial "
                            "positions")
    phi0 = shaped(g.initial, (n, d), "graph.initial")
    cert = certify(target, edges, n, full=True, tol=g.rigidity_tol,
                   rank_limit=g.certify_limit, runtime=(sc.run.precision, sc.run.threads))
    if not cert.edge_count_ok:
        raise ScenarioError(
            "graph.edges", f"<{l} edges>",
            f"a minimally rigid graph on n = {n} agents in R^{d} has {count_label(d)} = "
            f"{rigid_rank(n, d)} edges")
    if cert.laman is not None and not cert.laman.independent:
        raise ScenarioError(
            "graph.edges", f"<{l} edges>",
            f"fails the Laman count (pebble game): edge {cert.laman.bad_edge} is dependent; "
            f"vertices {list(cert.laman.bad_set)[:20]} span more than 2k-3 edges")
    if target is not None and not cert.infinitesimally_rigid:
        raise ScenarioError("graph.target", "<positions>", _not_certified(cert, g.certify_limit))
    return ResolvedGraph(edges, target, delta, phi0, cert)


def check_distances(sc: Scenario, edges: np.ndarray, delta: np.ndarray) -> None:
    """Explicit distances given beside a target must be realised by it: relative error
    at most ``graph.distance_tol`` on every edge (`ScenarioError` on the worst edge)."""
    g = sc.graph
    if g.family != "explicit" or not g.distances or not g.target:
        return
    target = np.asarray(g.target, dtype=float)
    realised = np.linalg.norm(target[edges[:, 0]] - target[edges[:, 1]], axis=1)
    rel = np.abs(realised - delta) / delta
    e = int(np.argmax(rel))
    if rel[e] > g.distance_tol:
        i, j = (int(v) for v in edges[e])
        raise ScenarioError(
            f"graph.distances[{e}]", float(delta[e]),
            f"edge {e} ({i}, {j}) is {realised[e]:.6g} m long in graph.target (relative "
            f"error {rel[e]:.3g} > graph.distance_tol = {g.distance_tol:g}): the target must "
            "realise the distances")


def _not_certified(cert: Certificate, limit: int) -> str:
    """Why an explicit framework was refused, with the quantity compared to the tolerance."""
    peeled = f"the degree-2 peel: {cert.peel.describe()}" if cert.peel else "no peel"
    if cert.rank is not None:
        verdict = ("is not infinitesimally rigid" if cert.infinitesimally_rigid is False
                   else "could not be certified")
        return f"framework {verdict}: {peeled}; {cert.rank.describe()}"
    return (f"framework could not be certified: {peeled}; the numerical rank is computed "
            f"up to graph.certify_limit = {limit} agents (n = {cert.n})")


def _family_graph(sc: Scenario) -> ResolvedGraph:
    g, n = sc.graph, sc.graph.n
    for key in ("edges", "distances", "target", "initial"):
        if getattr(g, key):
            raise ScenarioError(f"graph.{key}", "<given>",
                                f"must be empty for family {g.family!r} (it builds its own)")
    space = g.family in SPACE_FAMILIES
    if space:
        if n < 3:
            raise ScenarioError("graph.n", n, f"family {g.family!r} needs n >= 3")
        cons = build_space_family(SPACE_FAMILIES[g.family], n, seed=sc.run.seed,
                                  jitter=g.jitter)
    else:
        cons = build_family(g.family, n, seed=sc.run.seed, jitter=g.jitter)
    target = cons.target
    d = target.shape[1]
    delta = np.linalg.norm(target[cons.edges[:, 0]] - target[cons.edges[:, 1]], axis=1)
    rng = np.random.default_rng([sc.run.seed, 1])
    centre = target.mean(axis=0)
    c, s = np.cos(g.rotation), np.sin(g.rotation)
    rot = np.eye(d)  # about the z axis in space
    rot[:2, :2] = [[c, -s], [s, c]]
    shift = np.zeros(d)
    shift[:2] = g.translation
    phi0 = (target - centre) @ rot.T + centre + shift
    spread = abs(g.perturbation)  # ≥ 0 by the schema; abs makes a −0.0 a 0.0 for numpy
    phi0 = phi0 + rng.uniform(-spread, spread, size=phi0.shape)
    if space:
        cert = certify_in_space(target, cons.edges, g.rigidity_tol, g.certify_limit,
                                construction_aspect=cons.min_aspect)
        if not cert.infinitesimally_rigid:
            raise ScenarioError("graph.family", g.family, "construction has a flat vertex "
                                f"addition (volume aspect {cons.min_aspect:.3g})")
        return ResolvedGraph(cons.edges, target, delta, phi0, cert)
    cert = certify(target, cons.edges, n, full=n <= g.certify_limit,
                   construction_aspect=cons.min_aspect, tol=g.rigidity_tol,
                   rank_limit=g.certify_limit, runtime=(sc.run.precision, sc.run.threads))
    if cert.construction_aspect is not None and not cert.construction_aspect > 0:
        raise ScenarioError("graph.family", g.family,
                            "construction has a collinear vertex addition")
    if cert.laman is not None and not cert.laman.minimally_rigid:  # pragma: no cover
        raise ScenarioError("graph.family", g.family, "construction fails the Laman count")
    return ResolvedGraph(cons.edges, target, delta, phi0, cert)


