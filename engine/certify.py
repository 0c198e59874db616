"""Certify a scenario's graph in full, whatever its size (`ppc-swarm graph check`).

Building a problem certifies explicit graphs in full, but skips the pebble game and the
eigenvalue for families above ``graph.certify_limit`` (their construction certifies them).
`check_graph` always runs every test, timed, and reports each with its verdict.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

from .config.schema import Scenario
from .graph.certificate import Certificate, certify
from .problem import Problem, build_problem


@dataclass(frozen=True)
class GraphCheck:
    """Every rigidity test of one scenario's graph, with timings (s)."""

    scenario: Scenario
    problem: Problem
    certificate: Certificate  #: the full certificate (pebble game and eigenvalue run)
    build_s: float  #: problem build without the full tests

    @property
    def ok(self) -> bool:
        """Edge count, Laman count and infinitesimal rigidity all hold."""
        c = self.certificate
        return bool(c.edge_count_ok and c.laman.minimally_rigid and c.infinitesimally_rigid)

    def rows(self) -> list[tuple[str, str, str]]:
        """(test, value, verdict) per test, for printing."""
        cert, prob = self.certificate, self.problem
        rows = [
            ("agents n / edges l", f"{cert.n} / {cert.l} (2n-3 = {2 * cert.n - 3})",
             "ok" if cert.edge_count_ok else "FAIL"),
            ("max degree", str(cert.max_degree), ""),
            ("Laman count (pebble game)",
             f"{cert.laman.free_pebbles} free pebbles, {cert.laman_s:.3f} s",
             "ok" if cert.laman.minimally_rigid else f"FAIL: edge {cert.laman.bad_edge}, "
             f"vertices {list(cert.laman.bad_set)[:12]}"),
        ]
        if cert.construction_aspect is not None:
            rows.append(("Henneberg construction",
                         f"min triangle aspect {cert.construction_aspect:.3g}",
                         "ok" if cert.construction_aspect > 0 else "FAIL"))
        if cert.min_eig_rrt is not None:
            rows.append(("min eig(R R^T) at target",
                         f"{cert.min_eig_rrt:.4e} (|R R^T|_1 = {cert.norm_rrt:.3g}), "
                         f"{cert.eig_s:.3f} s",
                         "ok" if cert.infinitesimally_rigid else "FAIL"))
        e = prob.edges
        rows.append(("Delta in (r_ij, R_ij)",
                     f"min h_lo {e.h_lo.min():.4g}, min h_hi {e.h_hi.min():.4g}", "ok"))
        rows.append(("scenario build", f"{self.build_s:.3f} s", ""))
        return rows


def check_graph(sc: Scenario) -> GraphCheck:
    """Build ``sc`` (every scenario check) and certify its graph with every test."""
    t0 = time.perf_counter()
    prob = build_problem(replace(sc, graph=replace(sc.graph, certify_limit=0)))
    build_s = time.perf_counter() - t0
    cert = prob.certificate
    if cert.laman is None:  # built above without the full tests (a family graph)
        cert = certify(prob.target, prob.edges.ends, prob.n, full=True,
                       construction_aspect=cert.construction_aspect)
    return GraphCheck(sc, prob, cert, build_s)
