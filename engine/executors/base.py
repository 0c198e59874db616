"""What an executor is: the protocol both the reference and the Taichi engine implement.

An executor takes a `Problem`, yields `Frame`s on its sample grid and raises
`SimulationError` after the last good frame when a guard fails. It never touches files:
`engine.runner` connects it to the writer. The registry in `engine.executors` is the only
place that maps a backend name to an executor.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, fields
from typing import ClassVar, Protocol

import numpy as np

from ..errors import Failure
from ..frames import Frame
from ..model.links import delivered_at, receivers_senders
from ..problem import Problem


@dataclass
class RunStats:
    """Timings and work of one run; each executor extends it with its own fields."""

    def describe(self) -> str:
        """One line for the CLI and reports."""
        raise NotImplementedError

    def as_attrs(self) -> dict[str, float]:
        """Every numeric field (and ``derived`` property) as ``stats_*`` floats, for files."""
        out = {f"stats_{f.name}": float(getattr(self, f.name)) for f in fields(self)
               if isinstance(getattr(self, f.name), int | float)
               and not isinstance(getattr(self, f.name), bool)}
        for name in self.derived:
            out[f"stats_{name}"] = float(getattr(self, name))
        return out

    derived: ClassVar[tuple[str, ...]] = ()


class Executor(Protocol):
    """One run of a `Problem` on one backend."""

    name: ClassVar[str]  #: the backend name (``run.backend``)
    resumable: ClassVar[bool]  #: whether `state` can restart a run bit for bit
    stats: RunStats

    @classmethod
    def check(cls, prob: Problem) -> None:
        """Refuse (`ScenarioError`) what this executor cannot run, before any compute."""

    def __init__(self, prob: Problem, start: tuple[int, dict[str, np.ndarray]] | None = None
                 ) -> None:
        """``start`` = (step, `state`) continues a checkpointed run (resumable only)."""

    def frames(self) -> Iterator[Frame]:
        """Yield a frame at every sample step; raise `SimulationError` on a guard."""

    def state(self) -> dict[str, np.ndarray]:
        """The integration state at sample step `state_step`, for a checkpoint (resumable
        only). A resumable executor's ``state_step`` is the ``Frame.step`` of that state:
        the last frame yielded at every sample where a checkpoint is due."""


def held_hint(prob: Problem) -> str:
    """What a tracking-funnel failure under a digital controller says about its period."""
    return (f"u and τ held for controller.sample_period = {prob.controller.sample_period:g} s "
            "between control instants; a shorter period keeps the funnel longer")


def arrival_hint(prob: Problem, t: float, agent: int, links: dict[str, np.ndarray]) -> str:
    """What a tracking-funnel failure of ``agent`` at time t (s) says when a message to it
    was delivered at t on one of its sampled links and the state failing is the one latched
    there (docs/model.md §9.4): its view jumps, ς with it, and the tracking surface s in one
    jump, which no step size and no IMEX Module II keep inside the funnel. ``links``: the
    link state latched at t (`engine.model.links.LINK_NAMES`), which tells a delivered
    message from one lost or cut (whose view does not jump). Empty otherwise, and for a
    first message that brings back the view it replaces."""
    if not prob.links.sampled:
        return ""
    ticks = t / prob.time.dt
    tick = round(ticks)
    if abs(ticks - tick) > 1e-9 * max(1.0, ticks):
        return ""
    holder, viewed = receivers_senders(prob.edges.ends)
    got = delivered_at(tick, links, prob.links, prob.edges.ends)
    # message 0, sent at 0, replaces the initial view φ_j(0) by φ_j(0) under a zero hold,
    # and under a first-order hold where it arrives at 0: no jump
    same = (links["view_time"][got] == 0.0) & ((prob.links.hold == "zero") | (tick == 0))
    got = got[~same]
    arriving = got[holder[got] == agent]
    if not len(arriving):
        return ""
    return (f"at an arrival instant (agent {int(viewed[arriving[0]])} to agent {agent}), on "
            "the state latched there: its view, ς and s jump, which no step size keeps "
            "inside the funnel")


def clip_hint(prob: Problem) -> str:
    """What a tracking-funnel failure with saturated actuators says about their limit."""
    return (f"τ clipped to ±actuation.tau_max = {prob.actuation.tau_max:g} "
            f"{prob.arms.plant.units[1]}; a larger limit keeps the funnel longer")


#: What an explicit Module II step's tracking failure says (the engine's fixed-step RK4).
#: It does not promise that the IMEX step keeps the funnel: on the paper's case with
#: zero-hold links at 0.1 ms both leave it (the explicit step at 6.90 s, ARS(4,4,3) at
#: 9.17 s), so the hint offers the rerun that tells the step's failure from the model's.
EXPLICIT_HINT = ("explicit step, which can cross the funnel within one step; rerun with "
                 "run.arm_scheme = \"ars443\", which cannot, to see whether the funnel "
                 "itself is lost")


def tracking_hint(prob: Problem, t: float, agent: int, *,
                  latched: dict[str, np.ndarray] | None, explicit: bool) -> str:
    """The detail of a tracking-funnel failure of ``agent`` at time t (s), the first that
    applies: a digital controller's held input (`held_hint`), an arrival's jump where the
    failing state is the one latched at t (``latched``: the link state latched there, None
    where the failing state is not that one or the links are not sampled; `arrival_hint`),
    saturated actuators (`clip_hint`), an explicit step where the executor takes one
    (``explicit``); empty where none does. One function for both executors, so they say the
    same of one failure."""
    if prob.time.control_every > 0:
        return held_hint(prob)
    if latched is not None and (jump := arrival_hint(prob, t, agent, latched)):
        return jump
    if prob.actuation.saturated:
        return clip_hint(prob)
    return EXPLICIT_HINT if explicit else ""


def joint_of(prob: Problem, k: int) -> dict[str, int | str]:
    """Where flat joint id k = m i + j lies: agent i, its coordinate j and what that
    coordinate is (`Plant.coordinate` of agent i's plant), as `Failure` fields."""
    agent, joint = divmod(int(k), prob.dims.m)
    return {"agent": agent, "joint": joint, "coordinate": prob.arms.coordinate(agent)}


def tracking_failure(prob: Problem, t: float, k: int, detail: str) -> Failure:
    """Flat joint k (`joint_of`) left its tracking funnel at time t (s); ``detail`` is the
    hint (`tracking_hint`). One constructor for both executors' tracking stops."""
    return Failure(t, "tracking funnel", **joint_of(prob, k), detail=detail)


def view_ends(prob: Problem, c: int) -> tuple[int, int, int]:
    """Own view c = directed edge 2e + end [D12] (end 0: edge e's first endpoint's view of
    its second): (e, the agent holding the view, the agent viewed)."""
    e, end = divmod(int(c), 2)
    i, j = (int(a) for a in prob.edges.ends[e])
    return (e, i, j) if end == 0 else (e, j, i)


def view_failure(prob: Problem, t: float, c: int, varpi: float) -> Failure:
    """An agent's own view [D12] left its funnel: directed edge c (`view_ends`), at time t
    (s), with the view's ϖ (m²)."""
    e, holder, other = view_ends(prob, c)
    lo, hi = -prob.edges.h_lo[e], prob.edges.h_hi[e]
    return Failure(t, "own view funnel", edge=e, agent=holder,
                   detail=f"agent {holder}'s view of agent {other}: ϖ = {varpi:.6g} m², "
                          f"outside ({lo:.4g} ϱ, {hi:.4g} ϱ)")
