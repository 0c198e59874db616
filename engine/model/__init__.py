"""The equations of docs/model.md §2–3 in plain numpy, vectorised over agents and edges.

`generator` is Module I; `arm`, `observer` and `controller` are Module II; `performance`
holds the funnels; `closed_loop` puts them together (the reference's right-hand side);
`stiffness` gives the rates that bound an explicit step; `params` the parts they read.
"""

from .closed_loop import ClosedLoop, Held, Latched, closed_loop, control, rhs
from .generator import EdgeSignals, edge_signals, generator_velocity, reference_velocity
from .performance import performance, sig_pow

__all__ = [
    "ClosedLoop",
    "EdgeSignals",
    "Held",
    "Latched",
    "closed_loop",
    "control",
    "edge_signals",
    "generator_velocity",
    "performance",
    "reference_velocity",
    "rhs",
    "sig_pow",
]
