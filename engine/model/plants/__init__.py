"""Module II plants as objects, registered by name (``arms.model``, docs/model.md §3.1, §8).

A new plant is one module with a `Plant` subclass (numpy form), one with its Taichi form,
and one line in `PLANTS`. A swarm of several plants (``arms.model`` a list) is one
`Mixed` plant made of them.
"""

from __future__ import annotations

from ...errors import ScenarioError
from .base import Plant, disturbance_phases
from .mixed import Mixed
from .point_mass import PointMass
from .serial import Serial
from .two_link import PAPER_THETA, TwoLink

#: ``arms.model`` → its plant class.
PLANTS: dict[str, type[Plant]] = {cls.name: cls for cls in (TwoLink, Serial, PointMass)}


def plant_class(name: str) -> type[Plant]:
    """The plant registered as ``name``; `ScenarioError` for an unknown name."""
    if name not in PLANTS:
        raise ScenarioError("arms.model", name, f"expected one of {', '.join(PLANTS)}")
    return PLANTS[name]


__all__ = ["PAPER_THETA", "PLANTS", "Mixed", "Plant", "PointMass", "Serial", "TwoLink",
           "disturbance_phases", "plant_class"]
