"""Agents of different plants in one swarm (``arms.model`` a list, docs/model.md §8.3).

`Mixed` is itself a `Plant`, so neither executor knows that a swarm is mixed: its
parameter row is θ_i = (k_i, θ of agent i's plant, zeros up to the widest plant), where
k_i is the index of agent i's plant in `Mixed.plants` (an exact small integer carried as
a real), and each method hands every plant the rows of its own agents.

Shapes: n agents, m joints (the same for every plant), P = 1 + the widest plant's row.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import ClassVar

import numpy as np

from .base import Plant

#: The column of θ_i that holds the index of agent i's plant.
PLANT_COLUMN = 0


def either(words: Iterable[str]) -> str:
    """The distinct ``words`` in their first order, joined by "or" ("m or rad"): what a
    table says of a quantity whose name or unit differs between a swarm's plants."""
    return " or ".join(dict.fromkeys(words))


class Mixed(Plant):
    """Several plants of one joint count m, each agent one of them (its θ_i[0]).

    Parameters
    ----------
    plants : tuple of Plant
        The distinct plants, in the order of their indices k; each has ``joints`` = m.
    """

    name: ClassVar[str] = "mixed"
    taichi_form: ClassVar[str] = "engine.model.plants.mixed_ti:MixedForm"

    def __init__(self, plants: tuple[Plant, ...]) -> None:
        super().__init__(plants[0].joints, plants[0].gravity_direction)
        self.plants = plants

    @property
    def models(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.plants)

    @property
    def units(self) -> tuple[str, str]:
        return (either(p.joint_unit for p in self.plants),
                either(p.effort_unit for p in self.plants))

    @property
    def common_units(self) -> tuple[str, str] | None:
        units = {p.common_units for p in self.plants}
        return units.pop() if len(units) == 1 else None

    @property
    def coordinates(self) -> str:
        return either(p.coordinate for p in self.plants)

    def coordinate_of(self, theta_row: np.ndarray) -> str:
        return self.plants[int(theta_row[PLANT_COLUMN])].coordinate

    @property
    def params(self) -> int:
        """P: the plant's index, then the widest plant's row."""
        return 1 + max(p.params for p in self.plants)

    def pack(self, kind: np.ndarray, rows: list[np.ndarray]) -> np.ndarray:
        """θ [n, P] from each agent's plant index ``kind`` [n] and its own row ``rows[i]``."""
        out = np.zeros((len(kind), self.params))
        out[:, PLANT_COLUMN] = kind
        for i, row in enumerate(rows):
            out[i, 1:1 + len(row)] = row
        return out

    def _parts(self, theta: np.ndarray):
        """(plant, the agents [k] that have it, their own rows [k, P_plant]) per plant."""
        kind = theta[:, PLANT_COLUMN]
        for index, plant in enumerate(self.plants):
            agents = np.flatnonzero(kind == index)
            if agents.size:
                yield plant, agents, theta[agents, 1:1 + plant.params]

    def _gather(self, theta: np.ndarray, shape: tuple[int, ...], each) -> np.ndarray:
        out = np.empty((theta.shape[0], *shape))
        for plant, agents, rows in self._parts(theta):
            out[agents] = each(plant, agents, rows)
        return out

    def inertia(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        m = self.joints
        return self._gather(theta, (m, m), lambda p, a, th: p.inertia(q[a], th))

    def coriolis(self, q: np.ndarray, dq: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return self._gather(theta, (self.joints,), lambda p, a, th: p.coriolis(q[a], dq[a], th))

    def gravity(self, q: np.ndarray, theta: np.ndarray, g: float) -> np.ndarray:
        return self._gather(theta, (self.joints,), lambda p, a, th: p.gravity(q[a], th, g))

    def inertia_times(self, q: np.ndarray, theta: np.ndarray, v: np.ndarray) -> np.ndarray:
        return self._gather(theta, (self.joints,),
                            lambda p, a, th: p.inertia_times(q[a], th, v[a]))

    def solve(self, q: np.ndarray, theta: np.ndarray, b: np.ndarray) -> np.ndarray:
        return self._gather(theta, (self.joints,), lambda p, a, th: p.solve(q[a], th, b[a]))
