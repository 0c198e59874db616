"""Engine against reference: per-quantity differences on the common sample grid.

`validate(prob)` runs the problem on every executor and compares them (`ppc-swarm
validate`); `compare` gives the differences of two frame lists.

For each recorded quantity y: the max absolute difference over every sample, agent and
component, and the scipy-style scaled error ‖(y_ti − y_ref)/(atol + rtol |y_ref|)‖/√N
(root mean square over all N values; < 1 means agreement to the stated tolerance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..executors import executor_class
from ..frames import Frame
from ..problem import Problem
from ..runner import RunResult, simulate

#: The executors `validate` runs: the reference first (the oracle), then the engine.
COMPARED = ("reference", "taichi")
#: Quantities compared, and whether they are held to the absolute tolerance.
QUANTITIES: tuple[tuple[str, bool], ...] = (
    ("phi", True), ("q", True), ("xhat", True), ("dq", False), ("sigma", False),
    ("s", False), ("u", False), ("tau", False), ("x3", False), ("edge_dist", True),
)
#: Quantities reported but not judged: u = −(k/ϱ) r ξ(s/ϱ) − x̂_3 (and τ = M̂ u) amplify the
#: error of s by du/ds ≈ k/ϱ², up to 5.6·10³ at the paper's ϱ_∞; s itself is judged.
REPORTED = frozenset({"u", "tau"})


@dataclass(frozen=True)
class Difference:
    """Difference of one quantity between two runs."""

    name: str
    max_abs: float
    scaled: float  #: RMS of |Δ| / (atol + rtol |y_ref|)
    held: bool  #: whether ``max_abs`` must be ≤ the absolute tolerance
    samples: int

    def passes(self, abs_tol: float) -> bool:
        """Held quantities: max_abs ≤ abs_tol; every judged quantity: scaled ≤ 1."""
        if self.name in REPORTED:
            return True
        ok = bool(np.isfinite(self.scaled) and self.scaled <= 1.0)
        return ok and (not self.held or self.max_abs <= abs_tol)


def compare(ref: list[Frame], other: list[Frame], rtol: float = 1e-6,
            atol: float = 1e-6) -> list[Difference]:
    """Differences per quantity over the samples both runs share, matched by time (to
    1 ns: runs on other sample-grid ticks number their steps differently)."""
    by_time = {_time_key(f): f for f in other}
    pairs = [(a, by_time[_time_key(a)]) for a in ref if _time_key(a) in by_time]
    out = []
    for name, held in QUANTITIES:
        if not pairs:
            out.append(Difference(name, np.nan, np.nan, held, 0))
            continue
        y_ref = np.stack([np.asarray(getattr(a, name)) for a, _ in pairs])
        y = np.stack([np.asarray(getattr(b, name)) for _, b in pairs])
        diff = np.abs(y - y_ref)
        scaled = float(np.sqrt(np.mean((diff / (atol + rtol * np.abs(y_ref))) ** 2)))
        out.append(Difference(name, float(diff.max()), scaled, held, len(pairs)))
    return out


def _time_key(f: Frame) -> int:
    return round(f.time * 1e9)


@dataclass(frozen=True)
class Validation:
    """Both executors' runs of one problem and their differences (`validate`).

    Parameters
    ----------
    results : dict
        Backend name → its `RunResult` (frames kept).
    differences : list of Difference
        Per recorded quantity: the largest absolute difference and the scaled error.
    abs_tol : float
        The absolute tolerance φ, q, x̂ and edge lengths were held to.
    """

    results: dict[str, RunResult]  #: backend name → its run (frames kept)
    differences: list[Difference]
    abs_tol: float

    @property
    def ok(self) -> bool:
        """Every quantity agrees and every run reached t_end."""
        return (all(d.passes(self.abs_tol) for d in self.differences)
                and all(r.ok for r in self.results.values()))


def validate(prob: Problem, rtol: float = 1e-6, atol: float = 1e-6,
             abs_tol: float = 1e-6, progress: bool = False) -> Validation:
    """Run a problem on the reference and on the engine, and compare them sample by sample.

    Each executor checks the problem for itself (the engine's step bound included) before
    either runs.

    Parameters
    ----------
    prob : Problem
        The checked problem.
    rtol, atol : float
        The scaled error's tolerances: the RMS over every sample, agent and component of
        abs(taichi − reference) / (atol + rtol · abs(reference)); ≤ 1 passes.
    abs_tol : float
        The largest absolute difference allowed in φ (m), q (rad), x̂ and edge lengths (m).
    progress : bool
        Draw a progress bar per run on stderr.

    Returns
    -------
    Validation
        ``ok``, the per-quantity ``differences`` and both ``results``.

    Examples
    --------
    >>> from engine import build_problem, load_scenario, validate
    >>> val = validate(build_problem(load_scenario("paper", {"run.t_end": 0.2})))
    >>> val.ok
    True
    """
    for name in COMPARED:  # every check first, before any compute
        executor_class(name).check(prob)
    results = {name: simulate(prob, backend=name, keep_frames=True, progress=progress)
               for name in COMPARED}
    diffs = compare(results["reference"].frames, results["taichi"].frames, rtol=rtol, atol=atol)
    return Validation(results, diffs, abs_tol)
