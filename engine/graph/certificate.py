"""The rigidity certificate of a formation (docs/model.md §1).

What is certified, and by what:
- the edge count l = 2n − 3 and the max degree;
- the Laman count, by the (2, 3) pebble game, with a dependent edge and its vertex set
  as the witness when it fails;
- infinitesimal rigidity, rank R(φ*) = 2n − 3, decided by the first of these that applies:
  - ``construction``: a family's Henneberg type-I construction, every vertex addition a
    non-collinear triangle (exact, O(n));
  - ``peel``: the degree-2 peel of an explicit graph that reaches one edge through
    non-collinear steps (exact, O(n); `engine.graph.peel`);
  - ``rank``: the numerical rank of R, judged on its singular values against
    ``graph.rigidity_tol`` (`engine.graph.rigidity.rigidity_rank`).

Fields say exactly what holds: `independent_rows` (rank R = l),
`infinitesimally_rigid` (rank R = 2n − 3, for any l) and
`minimally_infinitesimally_rigid` (both, so l = 2n − 3). ``conditioning`` is
σ_{2n−3}(R)/σ_max(R), the measure of how well conditioned the formation is. None always
means "not decided", never "false".
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .pebble import LamanResult, pebble_game
from .peel import PeelResult, peel
from .rigidity import DENSE_COLUMNS, PLANE, RankResult, count_label, rigid_rank, rigidity_rank

#: Default of ``graph.rigidity_tol``: σ_{2n−3}/σ_max, and a peeled triangle's aspect, must
#: exceed it. It sits 5000× above the ~2e-16 relative error of float64 singular values.
RIGIDITY_TOL = 1e-12


@dataclass(frozen=True)
class Certificate:
    """Result of certifying a framework. Times in seconds."""

    n: int
    l: int
    max_degree: int
    tol: float  #: graph.rigidity_tol
    laman: LamanResult | None  #: pebble game (None: not run)
    laman_s: float
    construction_aspect: float | None  #: a family's min triangle aspect (None: explicit)
    peel: PeelResult | None  #: the degree-2 peel of an explicit graph
    peel_s: float
    rank: RankResult | None  #: numerical rank of R (None: not computed)
    rank_s: float
    decided_by: str  #: what decided infinitesimal rigidity: construction, peel, rank or none
    independent_rows: bool | None  #: rank R = l
    infinitesimally_rigid: bool | None  #: rank R = dn − d(d+1)/2
    d: int = PLANE  #: the framework's dimension

    @property
    def edge_count_ok(self) -> bool:
        """l = dn − d(d+1)/2 (2n − 3 in the plane)."""
        return self.l == rigid_rank(self.n, self.d)

    @property
    def minimally_infinitesimally_rigid(self) -> bool | None:
        """Infinitesimally rigid with independent rows (so l = 2n − 3)."""
        if self.infinitesimally_rigid is None:
            return None
        return bool(self.infinitesimally_rigid and self.edge_count_ok)

    @property
    def conditioning(self) -> float | None:
        """σ_{2n−3}(R)/σ_max(R) at the target, when the rank was computed."""
        return None if self.rank is None else self.rank.conditioning

    def summary(self) -> str:
        """One line for the CLI."""
        laman = ("not run" if self.laman is None
                 else ("holds" if self.laman.minimally_rigid else "FAILS"))
        count = count_label(self.d)
        parts = [f"n = {self.n}, l = {self.l} ({count} = {rigid_rank(self.n, self.d)})",
                 f"max degree {self.max_degree}"]
        if self.d == PLANE:  # Laman's count certifies in the plane only
            parts.append(f"Laman (pebble game) {laman}")
        if self.construction_aspect is not None:
            parts.append(f"Henneberg min {'aspect' if self.d == PLANE else 'volume aspect'} "
                         f"{self.construction_aspect:.3g}")
        if self.peel is not None:
            parts.append(f"peel: {self.peel.describe()}")
        if self.conditioning is not None:
            parts.append(f"conditioning sigma_{count}/sigma_max = {self.conditioning:.3g}")
        parts.append(f"minimally infinitesimally rigid = {self.minimally_infinitesimally_rigid}"
                     f" (by {self.decided_by})")
        return ", ".join(parts)


def certify(pos: np.ndarray | None, edges: np.ndarray, n: int, full: bool = True,
            construction_aspect: float | None = None, tol: float = RIGIDITY_TOL,
            rank_limit: int = 20000, runtime: tuple[str, int] = ("f64", 0),
            every_test: bool = False, stage: Callable[[str], None] | None = None
            ) -> Certificate:
    """Certify the framework (``edges`` [l, 2] at ``pos`` [n, d]). A framework in space
    (d = 3) is certified by `certify_in_space` (the plane's pebble game and peel do not
    apply there, [D11]); what follows is the plane's.

    ``construction_aspect``: the min triangle aspect of a family's Henneberg construction,
    which certifies it in O(n); ``full`` then adds the pebble game and the rank. Explicit
    graphs are peeled first (O(n)); only a peel that does not certify falls back to the
    pebble game (for the witness) and the numerical rank. The rank is computed up to
    ``rank_limit`` agents: where it decides rigidity, where it is cheap (a dense SVD), or
    with ``every_test`` (`ppc-swarm graph check`, which also runs the pebble game always).
    ``runtime`` is the Taichi runtime of the compiled kernels. ``stage(name)`` is called
    as each test starts ("peel", "pebble game", "rank"), for a progress display.
    """
    if pos is not None and np.shape(pos)[1] != PLANE:
        return certify_in_space(pos, edges, tol, rank_limit, construction_aspect,
                                every_test=every_test, stage=stage)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    l = edges.shape[0]
    degree = int(np.bincount(edges.ravel(), minlength=n).max()) if l else 0
    laman = peeled = rank = None
    laman_s = peel_s = rank_s = 0.0
    if construction_aspect is None:  # an explicit graph: the peel first
        t0 = time.perf_counter()
        if stage is not None:
            stage("peel")
        peeled = peel(pos, edges, n, tol, runtime=runtime)
        peel_s = time.perf_counter() - t0
    exact = (construction_aspect is not None and construction_aspect > tol) or (
        peeled is not None and peeled.certified)
    if full and (construction_aspect is not None or not exact or every_test):
        t0 = time.perf_counter()
        if stage is not None:
            stage("pebble game")
        laman = pebble_game(n, edges, runtime=runtime)
        laman_s = time.perf_counter() - t0
    wanted = not exact or every_test or PLANE * n <= DENSE_COLUMNS
    if pos is not None and n <= rank_limit and wanted:
        t0 = time.perf_counter()
        if stage is not None:
            stage("rank")
        rank = rigidity_rank(np.asarray(pos, dtype=float), edges, tol)
        rank_s = time.perf_counter() - t0
    independent: bool | None
    if construction_aspect is not None and construction_aspect > tol:
        by, rigid, independent = "construction", True, l == rigid_rank(n, PLANE)
    elif exact:
        by, rigid, independent = "peel", True, True
    elif rank is not None and rank.infinitesimally_rigid is not None:
        by, rigid, independent = "rank", rank.infinitesimally_rigid, rank.independent_rows
    else:
        by, rigid, independent = "none", None, None
    if rank is not None and independent is None:
        independent = rank.independent_rows
    return Certificate(n, l, degree, tol, laman, laman_s, construction_aspect, peeled, peel_s,
                       rank, rank_s, by, independent, rigid)


def certify_in_space(pos: np.ndarray, edges: np.ndarray, tol: float = RIGIDITY_TOL,
                     rank_limit: int = 20000, construction_aspect: float | None = None,
                     every_test: bool = False, stage: Callable[[str], None] | None = None
                     ) -> Certificate:
    """The certificate of a framework in R³ ([D11]: the count 3n − 6 alone never
    certifies, so there is no pebble game here). A 3-D Henneberg construction
    (`engine.graph.spatial`) gives its smallest volume aspect, ``construction_aspect``,
    which decides; an explicit graph is peeled of degree-3 vertices
    (`engine.graph.spatial.peel_space`, O(n)). The numerical rank 3n − 6 of R is added up
    to ``rank_limit`` agents where neither certifies, where it is a dense SVD, or with
    ``every_test`` (`ppc-swarm graph check`). ``stage(name)`` is called as each test starts
    ("peel", "rank"), for a progress display."""
    from .spatial import MIN_VOLUME_ASPECT, SPACE, peel_space

    n, l = pos.shape[0], edges.shape[0]
    degree = int(np.bincount(edges.ravel(), minlength=n).max()) if l else 0
    peeled, peel_s = None, 0.0
    if construction_aspect is None:
        t0 = time.perf_counter()
        if stage is not None:
            stage("peel")
        peeled = peel_space(pos, edges, max(tol, MIN_VOLUME_ASPECT))
        peel_s = time.perf_counter() - t0
    exact = (construction_aspect is not None and construction_aspect > tol) or (
        peeled is not None and peeled.certified)
    rank, rank_s = None, 0.0
    if n <= rank_limit and (not exact or every_test or SPACE * n <= DENSE_COLUMNS):
        t0 = time.perf_counter()
        if stage is not None:
            stage("rank")
        rank = rigidity_rank(np.asarray(pos, dtype=float), edges, tol)
        rank_s = time.perf_counter() - t0
    if exact:
        by, rigid = ("peel" if peeled is not None else "construction"), True
        independent: bool | None = l == rigid_rank(n, SPACE)
    elif rank is not None and rank.infinitesimally_rigid is not None:
        by, rigid, independent = "rank", rank.infinitesimally_rigid, rank.independent_rows
    else:
        by, rigid, independent = "none", None, None
    return Certificate(n, l, degree, tol, None, 0.0, construction_aspect, peeled, peel_s, rank,
                       rank_s, by, independent, rigid, SPACE)
