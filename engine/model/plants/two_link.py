"""The paper's two-link arm (docs/model.md §3.1, eq. 45–47), θ_i = (a1, …, a5), in numpy.

Its 2×2 symmetric inertia is carried as its entries (M11, M12, M22), each [n], and solved
in closed form: the arithmetic the reference has always done, bit for bit.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ...errors import ScenarioError
from .base import Plant, width_error

Sym2 = tuple[np.ndarray, np.ndarray, np.ndarray]

#: The four arm parameter sets of the paper (docs/model.md §3.1), a1..a5.
PAPER_THETA: tuple[tuple[float, ...], ...] = (
    (0.64, 1.10, 0.08, 0.64, 0.32),
    (0.76, 1.17, 0.14, 0.96, 0.44),
    (0.91, 1.26, 0.22, 1.27, 0.58),
    (1.10, 1.36, 0.32, 1.67, 0.73),
)
#: Joints of the two-link arm, and the width of its parameter row.
JOINTS = 2
PARAMS = 5


def pair(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """[n, 2] array with columns a and b (np.stack is slow for the tiny arrays of n = 4)."""
    out = np.empty((np.shape(a)[0], 2))
    out[:, 0] = a
    out[:, 1] = b
    return out


def sym_inertia(q: np.ndarray, theta: np.ndarray) -> Sym2:
    """M(q) as (M11, M12 = M21, M22), each [n]; q [n, 2] (rad), θ [n, 5]."""
    c2 = np.cos(q[:, 1])
    m12 = theta[:, 1] + theta[:, 2] * c2
    return theta[:, 0] + theta[:, 1] + 2.0 * theta[:, 2] * c2, m12, theta[:, 1]


def sym_matvec(m: Sym2, v: np.ndarray) -> np.ndarray:
    """M v [n, 2] for symmetric 2×2 matrices given as (M11, M12, M22)."""
    m11, m12, m22 = m
    return pair(m11 * v[:, 0] + m12 * v[:, 1], m12 * v[:, 0] + m22 * v[:, 1])


def sym_solve(m: Sym2, b: np.ndarray) -> np.ndarray:
    """M⁻¹ b [n, 2] for symmetric 2×2 matrices given as (M11, M12, M22)."""
    m11, m12, m22 = m
    det = m11 * m22 - m12 * m12
    return pair(m22 * b[:, 0] - m12 * b[:, 1], m11 * b[:, 1] - m12 * b[:, 0]) / det[:, None]


class TwoLink(Plant):
    """M = [[a1 + a2 + 2 a3 c2, a2 + a3 c2], [a2 + a3 c2, a2]], C q̇ with h = a3 sin q2,
    G = [a4 g c1 + a5 g c12, a5 g c12] (a4 in G1 [D3])."""

    name: ClassVar[str] = "two_link"
    taichi_form: ClassVar[str] = "engine.model.plants.two_link_ti:TwoLinkForm"
    default_theta = PAPER_THETA

    @classmethod
    def joints_of(cls, width: int, key: str) -> int:
        if width != PARAMS:
            raise width_error(key, width, f"two_link takes {PARAMS} parameters a1..a5 per set")
        return JOINTS

    @property
    def params(self) -> int:
        return PARAMS

    def check_params(self, theta: np.ndarray, key: str, sets: int) -> None:
        bad = ~(theta > 0).all(axis=1)
        if np.any(bad):
            k = int(np.argmax(bad))
            raise ScenarioError(f"{key}[{k % sets}]", theta[k].tolist(),
                                "expected two_link parameters a1..a5 > 0")
        # M is positive definite iff a2 > 0 and det = a1 a2 + a2² − a3² cos² q2 > 0 for all q2.
        bad = theta[:, 0] * theta[:, 1] + theta[:, 1] ** 2 - theta[:, 2] ** 2 <= 0
        if np.any(bad):
            k = int(np.argmax(bad))
            raise ScenarioError(f"{key}[{k % sets}]", theta[k].tolist(),
                                "inertia M(q) must be positive definite: a1 a2 + a2^2 > a3^2")

    def inertia(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        m11, m12, m22 = sym_inertia(q, theta)
        return np.stack([np.stack([m11, m12], -1), np.stack([m12, m22], -1)], -2)

    def coriolis(self, q: np.ndarray, dq: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """C q̇, C = [[−h q̇2, −h (q̇1 + q̇2)], [h q̇1, 0]], h = a3 sin q2."""
        h = theta[:, 2] * np.sin(q[:, 1])
        w1, w2 = dq[:, 0], dq[:, 1]
        return pair(-h * w2 * w1 - h * (w1 + w2) * w2, h * w1 * w1)

    def gravity(self, q: np.ndarray, theta: np.ndarray, g: float) -> np.ndarray:
        c12 = np.cos(q[:, 0] + q[:, 1])
        g2 = theta[:, 4] * g * c12
        return pair(theta[:, 3] * g * np.cos(q[:, 0]) + g2, g2)

    def inertia_times(self, q: np.ndarray, theta: np.ndarray, v: np.ndarray) -> np.ndarray:
        return sym_matvec(sym_inertia(q, theta), v)

    def solve(self, q: np.ndarray, theta: np.ndarray, b: np.ndarray) -> np.ndarray:
        return sym_solve(sym_inertia(q, theta), b)
