"""The Plant protocol of Module II: a fully actuated M(q) q̈ + C(q, q̇) q̇ + G(q) = τ + d(t).

A plant is one object per model (docs/model.md §3.1, §8 [D11]): its joint count m, the
width of its per-agent parameter row θ_i, and the equations in numpy form, vectorised
over agents (the reference executor's). Its Taichi form (the engine's) is named by
``taichi_form`` and loaded only by the engine, so a reference run never imports Taichi.

Shapes: n agents, m joints, P parameters per agent; q, q̇, u, τ [n, m]; θ [n, P].
Units: revolute joints in rad, rad/s, rad/s², N·m (a plant's `joint_unit`, `effort_unit`).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ...errors import ScenarioError


class Plant:
    """A fully actuated plant: M(q), C(q, q̇) q̇ and G(q) per agent.

    Subclasses set ``name`` and ``taichi_form`` (and ``default_theta`` where they have one),
    implement `joints_of`, `params`, `check_params`, `inertia`, `coriolis` and `gravity`;
    the generic `solve` and `inertia_times` use the dense M. A subclass with a closed form
    may override them.

    Parameters
    ----------
    joints : int
        m, the joint count.
    gravity_direction : array of shape [3]
        Unit direction of gravity in the base frame (plants that model gravity by vector).
    """

    name: ClassVar[str]
    #: "module:class" of the Taichi form (the engine's), imported only by the engine
    taichi_form: ClassVar[str]
    #: the parameter sets a scenario gets when ``arms.theta`` is empty (none: it must give them)
    default_theta: ClassVar[tuple[tuple[float, ...], ...]] = ()
    #: the unit of a joint coordinate q and of its input τ (revolute joints: rad, N·m)
    joint_unit: ClassVar[str] = "rad"
    effort_unit: ClassVar[str] = "N·m"
    #: what one entry of q is called where a message names it: a revolute joint's angle
    #: ("joint"), a point mass's position along an axis ("axis")
    coordinate: ClassVar[str] = "joint"

    def __init__(self, joints: int, gravity_direction: np.ndarray | None = None) -> None:
        self.joints = joints
        direction = np.array((0.0, -1.0, 0.0) if gravity_direction is None
                             else gravity_direction, dtype=float)
        self.gravity_direction = direction / np.linalg.norm(direction)

    @property
    def models(self) -> tuple[str, ...]:
        """The names of the plants this object stands for, in order (one; several for a
        mixed swarm, `mixed.Mixed`)."""
        return (self.name,)

    @property
    def units(self) -> tuple[str, str]:
        """The units of q and of τ as a table prints them ("rad or m" for a swarm of
        revolute arms and point masses)."""
        return self.joint_unit, self.effort_unit

    @property
    def common_units(self) -> tuple[str, str] | None:
        """The units of q and of τ true of every agent, as a file writes them; None where
        the swarm mixes plants of different units (`mixed.Mixed`)."""
        return self.joint_unit, self.effort_unit

    @property
    def coordinates(self) -> str:
        """What an entry of q is called, as a table names it (a mixed swarm of revolute arms
        and point masses: both, joined by "or")."""
        return self.coordinate

    def coordinate_of(self, theta_row: np.ndarray) -> str:
        """What an entry of q is called for the agent of parameter row ``theta_row`` [P]
        (a mixed swarm's: that agent's plant's `coordinate`)."""
        return self.coordinate

    # -------------------------------------------------------------- parameter rows

    @classmethod
    def joints_of(cls, width: int, key: str) -> int:
        """m from the width P of a parameter row; `ScenarioError` for a width it cannot be."""
        raise NotImplementedError

    @property
    def params(self) -> int:
        """P, the width of one agent's parameter row θ_i."""
        raise NotImplementedError

    def banded(self) -> np.ndarray:
        """[P] bool: the parameters ``arms.theta_band`` spreads (all, unless a subclass
        keeps some, such as a joint axis, exact)."""
        return np.ones(self.params, dtype=bool)

    def check_params(self, theta: np.ndarray, key: str, sets: int) -> None:
        """Refuse (`ScenarioError` naming ``key[set]``) parameters whose M(q) is not
        positive definite for every q; ``sets`` is the number of rows the user gave."""

    # -------------------------------------------------------------- dynamics

    def inertia(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """M(q) [n, m, m] (kg·m²)."""
        raise NotImplementedError

    def coriolis(self, q: np.ndarray, dq: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """C(q, q̇) q̇ [n, m] (N·m)."""
        raise NotImplementedError

    def gravity(self, q: np.ndarray, theta: np.ndarray, g: float) -> np.ndarray:
        """G(q) [n, m] (N·m) for gravity of magnitude g (m/s²)."""
        raise NotImplementedError

    def inertia_times(self, q: np.ndarray, theta: np.ndarray, v: np.ndarray) -> np.ndarray:
        """M(q) v [n, m]."""
        return np.einsum("nij,nj->ni", self.inertia(q, theta), v)

    def solve(self, q: np.ndarray, theta: np.ndarray, b: np.ndarray) -> np.ndarray:
        """M(q)⁻¹ b [n, m]."""
        return np.linalg.solve(self.inertia(q, theta), b[..., None])[..., 0]


def disturbance_phases(m: int) -> tuple[int, ...]:
    """Joint k of agent i sees A sin(ωt + ψ_i + kπ/2) [D5, §8], written as ±sin or ±cos of
    ωt + ψ_i (exact identities, so m = 2 keeps the paper's [sin, cos] bit for bit): the
    code per joint, 0 sin, 1 cos, 2 −sin, 3 −cos."""
    return tuple(k % 4 for k in range(m))


def width_error(key: str, width: int, expected: str) -> ScenarioError:
    """The one-line refusal of a parameter row of the wrong width."""
    return ScenarioError(key, f"<rows of {width} values>", expected)
