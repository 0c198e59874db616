"""A point mass per agent: a double integrator per coordinate, M = μ I_m, C = G = 0.

For swarm studies without arms: under the paper's output map z = q (docs/model.md §8
[D11]) each agent's m = d coordinates follow φ_i. θ_i = (μ,), the mass (kg).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ...errors import ScenarioError
from .base import Plant, width_error


class PointMass(Plant):
    """M = μ I, no Coriolis and no gravity; m is set by the formation's dimension."""

    name: ClassVar[str] = "point_mass"
    taichi_form: ClassVar[str] = "engine.model.plants.point_mass_ti:PointMassForm"
    joint_unit: ClassVar[str] = "m"
    effort_unit: ClassVar[str] = "N"
    coordinate: ClassVar[str] = "axis"
    default_theta = ((1.0,),)

    @classmethod
    def joints_of(cls, width: int, key: str) -> int:
        if width != 1:
            raise width_error(key, width, "point_mass takes 1 parameter per set, the mass (kg)")
        return 0  # any: the output map sets m = d

    @property
    def params(self) -> int:
        return 1

    def check_params(self, theta: np.ndarray, key: str, sets: int) -> None:
        bad = ~(theta[:, 0] > 0)
        if np.any(bad):
            k = int(np.argmax(bad))
            raise ScenarioError(f"{key}[{k % sets}]", theta[k].tolist(), "the mass must be > 0")

    def inertia(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return theta[:, 0, None, None] * np.eye(self.joints)[None]

    def coriolis(self, q: np.ndarray, dq: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return np.zeros_like(dq)

    def gravity(self, q: np.ndarray, theta: np.ndarray, g: float) -> np.ndarray:
        return np.zeros_like(q)

    def inertia_times(self, q: np.ndarray, theta: np.ndarray, v: np.ndarray) -> np.ndarray:
        return theta[:, :1] * v

    def solve(self, q: np.ndarray, theta: np.ndarray, b: np.ndarray) -> np.ndarray:
        return b / theta[:, :1]
