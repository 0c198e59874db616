"""The integration state of a run: one dataclass of named per-agent arrays.

`State` is the only shape the state has: the initial state of a `Problem`, the reference's
packed vector y (`State.flat` / `State.from_flat`), an engine's `state()` and a checkpoint
(`State.named` / `State.from_named`, by name) are views of it. A field added here is
packed, checkpointed and resumed by the code that walks `State.named`.

Shapes: n agents, formation dimension d, m joints per agent (docs/model.md §8 [D11]).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: The observer's three estimates per joint (x̂_1, x̂_2, x̂_3): the ``3`` of x̂ [n, 3, m].
OBSERVER_ORDER = 3
#: The state's per-agent arrays by name, as checkpoints store them: φ [n, d], q, q̇ [n, m] and
#: x̂_1..x̂_3 [n, m] (docs/model.md §7).
STATE_NAMES = ("phi", "q", "dq", "xh1", "xh2", "xh3")
#: A digital controller's zero-order hold, [n, m] each: the u (rad/s²) and τ (N·m) latched
#: at its last control instant (docs/model.md §3.4). Part of the state of such a run.
HELD_NAMES = ("u_held", "tau_held")
#: A sampled sensor's held reading y [n, m] (rad), latched at its last sensor instant [D13].
SENSED_NAMES = ("y_held",)
#: Sampled links' state [D12] (`engine.model.links`): the newest message held on each
#: directed edge, [2l, d] φ and ς, [2l] its send time and Gilbert–Elliott state; each agent's
#: last K sends, [K, n, d] φ and ς; [n] the messages to each agent lost and cut so far.
LINK_NAMES = ("view_phi", "view_sigma", "view_time", "view_bad", "ring_phi", "ring_sigma",
              "msg_lost", "msg_cut")
#: Everything latched at a sampling instant, as checkpoints store it.
LATCHED_NAMES = HELD_NAMES + SENSED_NAMES + LINK_NAMES


@dataclass(frozen=True)
class Dims:
    """The sizes every per-agent array is made of."""

    n: int  #: agents
    d: int  #: the formation's dimension (Module I runs in R^d)
    m: int  #: joints per agent (from its plant)

    @property
    def flat_size(self) -> int:
        """Length of the packed y: φ, then q, q̇ and x̂."""
        return self.n * (self.d + (2 + OBSERVER_ORDER) * self.m)


@dataclass(frozen=True)
class State:
    """The state at one instant (SI units: m, rad, rad/s, rad/s²)."""

    phi: np.ndarray  #: [n, d] virtual positions φ (m)
    q: np.ndarray  #: [n, m] joint angles (rad)
    dq: np.ndarray  #: [n, m] joint rates (rad/s)
    xhat: np.ndarray  #: [n, 3, m] observer estimates x̂_1, x̂_2, x̂_3
    #: what is latched at sampling instants (`LATCHED_NAMES`: a digital controller's hold,
    #: a sampled sensor's reading), empty when nothing is sampled
    held: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def dims(self) -> Dims:
        """(n, d, m) of this state."""
        return Dims(self.phi.shape[0], self.phi.shape[1], self.q.shape[1])

    def flat(self) -> np.ndarray:
        """y [n (d + 5 m)]: φ, q, q̇ then x̂, each raveled (the reference's ODE vector)."""
        return np.concatenate([self.phi.ravel(), self.q.ravel(), self.dq.ravel(),
                               self.xhat.ravel()])

    @classmethod
    def from_flat(cls, y: np.ndarray, dims: Dims) -> State:
        """Inverse of `flat`: views into y."""
        n, d, m = dims.n, dims.d, dims.m
        a, b = n * d, n * d + n * m
        return cls(y[:a].reshape(n, d), y[a:b].reshape(n, m), y[b : b + n * m].reshape(n, m),
                   y[b + n * m :].reshape(n, OBSERVER_ORDER, m))

    def named(self) -> dict[str, np.ndarray]:
        """Every array by name (`STATE_NAMES`, then the held ones): what a checkpoint stores."""
        out = dict(zip(STATE_NAMES, (self.phi, self.q, self.dq, *self.xhat.swapaxes(0, 1)),
                       strict=True))
        out.update(self.held)
        return out

    @classmethod
    def from_named(cls, arrays: dict[str, np.ndarray]) -> State:
        """Inverse of `named` (held arrays where present)."""
        xhat = np.stack([arrays[name] for name in STATE_NAMES[3:]], axis=1)
        held = {name: arrays[name] for name in LATCHED_NAMES if name in arrays}
        return cls(arrays["phi"], arrays["q"], arrays["dq"], xhat, held)
