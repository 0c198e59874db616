"""Certify a scenario's graph in full, whatever its size (`ppc-swarm graph check`).

Building a problem certifies explicit graphs in full (the degree-d peel, or in the plane
the pebble game and the numerical rank), but skips the pebble game and the rank for
families above ``graph.certify_limit`` (their construction certifies them). `check_graph`
runs the pebble game at any size (in the plane: Laman's count certifies there only,
[D11]) and the rank up to ``graph.certify_limit``, timed, and reports each test with its
verdict, in the scenario's dimension.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace

from .config.schema import Scenario
from .graph.certificate import Certificate, certify
from .graph.rigidity import PLANE, count_label, rigid_rank
from .problem import Problem, build_problem


@dataclass(frozen=True)
class GraphCheck:
    """Every rigidity test of one scenario's graph, with timings (`check_graph`).

    Parameters
    ----------
    scenario : Scenario
        The scenario checked.
    problem : Problem
        Its problem, built without the full tests.
    certificate : Certificate
        The full certificate: pebble game, construction or peel, rank, conditioning.
    build_s : float
        The problem's build time (s).
    """

    scenario: Scenario
    problem: Problem
    certificate: Certificate  #: the full certificate (pebble game and eigenvalue run)
    build_s: float  #: problem build without the full tests

    @property
    def ok(self) -> bool:
        """Edge count, Laman count (in the plane) and infinitesimal rigidity all hold."""
        c = self.certificate
        laman = (c.d != PLANE or (c.laman.minimally_rigid if c.laman is not None
                                  else c.decided_by == "peel"))
        return bool(c.edge_count_ok and laman and c.minimally_infinitesimally_rigid)

    def rows(self) -> list[tuple[str, str, str]]:
        """(test, value, verdict) per test, for printing."""
        cert, prob = self.certificate, self.problem
        plane = cert.d == PLANE
        rows = [
            ("agents n / edges l",
             f"{cert.n} / {cert.l} ({count_label(cert.d)} = {rigid_rank(cert.n, cert.d)})",
             "ok" if cert.edge_count_ok else "FAIL"),
            ("max degree", str(cert.max_degree), ""),
        ]
        if cert.laman is not None:
            rows.append(("Laman count (pebble game)",
                         f"{cert.laman.free_pebbles} free pebbles, {cert.laman_s:.3f} s",
                         "ok" if cert.laman.minimally_rigid else
                         f"FAIL: edge {cert.laman.bad_edge}, "
                         f"vertices {list(cert.laman.bad_set)[:12]}"))
        elif not plane:
            rows.append(("Laman count (pebble game)", f"the plane's only: in R^{cert.d} no "
                         "count certifies rigidity [D11]", "-"))
        if cert.construction_aspect is not None:
            rows.append(("Henneberg construction",
                         f"min {'triangle' if plane else 'volume'} aspect "
                         f"{cert.construction_aspect:.3g}",
                         "ok" if cert.construction_aspect > cert.tol else "FAIL"))
        if cert.peel is not None:
            rows.append((f"degree-{cert.d} peel (exact)",
                         f"{cert.peel.describe()}, {cert.peel_s:.3f} s",
                         "ok" if cert.peel.certified else "-"))
        if cert.rank is not None:
            rows.append(("rank of R at target", f"{cert.rank.describe()}, {cert.rank_s:.3f} s",
                         {True: "ok", False: "FAIL", None: "-"}[cert.rank.infinitesimally_rigid]))
        elif cert.n > (limit := self.scenario.graph.certify_limit):
            rows.append(("rank of R at target (and conditioning)",
                         f"not run: n = {cert.n} > graph.certify_limit = {limit} (set "
                         f"graph.certify_limit >= {cert.n} to run it)", "-"))
        mir = cert.minimally_infinitesimally_rigid
        rows.append(("minimally infinitesimally rigid", f"decided by {cert.decided_by}",
                     {True: "ok", False: "FAIL", None: "not decided"}[mir]))
        e = prob.edges
        rows.append(("Delta in (r_ij, R_ij)",
                     f"min h_lo {e.h_lo.min():.4g}, min h_hi {e.h_hi.min():.4g}", "ok"))
        rows.append(("scenario build", f"{self.build_s:.3f} s", ""))
        return rows


def check_graph(sc: Scenario, stage: Callable[[str], None] | None = None) -> GraphCheck:
    """Certify a scenario's graph with every rigidity test, whatever its size, timed.

    Parameters
    ----------
    sc : Scenario
        The scenario whose graph is built (every scenario check) and certified.
    stage : callable, optional
        ``stage(name)`` is called as each test starts (for a progress display).

    Returns
    -------
    GraphCheck
        The certificate (edge count, Laman count by the pebble game, the construction or
        peel, the rank of R up to ``graph.certify_limit``), its rows and ``ok``.

    Examples
    --------
    >>> from engine import check_graph, load_scenario
    >>> check = check_graph(load_scenario("random", {"graph.n": 2000}))
    >>> check.ok
    True
    """
    if stage is not None:
        stage("build")
    t0 = time.perf_counter()
    family = sc.graph.family != "explicit"
    prob = build_problem(replace(sc, graph=replace(sc.graph, certify_limit=0)) if family else sc)
    build_s = time.perf_counter() - t0
    cert = prob.certificate
    cert = certify(prob.target, prob.edges.ends, prob.n, full=True,
                   construction_aspect=cert.construction_aspect, tol=cert.tol,
                   rank_limit=sc.graph.certify_limit, runtime=(sc.run.precision, sc.run.threads),
                   every_test=True, stage=stage)
    return GraphCheck(sc, prob, cert, build_s)
