"""The closed loop of docs/model.md §2–3 at one instant, and the packed state y.

This is the reference executor's right-hand side: readable, close to the notation of
docs/model.md, and independent of the Taichi kernels (which must agree with it). The
order of evaluation is that of docs/model.md §7: generator, tracking law, actuation and
plant, observer.

Shapes: ``phi`` is [n, d]; ``q``, ``dq`` are [n, m]; the observer estimate ``xhat`` is
[n, 3, m] (x̂_1, x̂_2, x̂_3 per joint); under the output map z = q, m = d [D11]. Units:
positions in m, joint angles in rad, rates per second, torques in N·m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..state import State
from .arm import acceleration, actuate
from .controller import tracking_law
from .generator import EdgeSignals, generator_terms, generator_velocity
from .links import Past, delayed_views, view_positions
from .observer import observer_derivative
from .params import Parameters


@dataclass(frozen=True)
class ClosedLoop:
    """Everything the closed loop computes at one instant."""

    sigma: np.ndarray  #: [n, d] ς = φ̇ = ż (m/s)
    rho: np.ndarray  #: [n, m] tracking funnel ϱ_i(t) per joint
    s: np.ndarray  #: [n, m] surface s = e2 + λ e1
    u: np.ndarray  #: [n, m] virtual control u (rad/s²), as told to the observer
    tau: np.ndarray  #: [n, m] torque τ = M̂ u (+ the feedforward), as applied (N·m)
    ddq: np.ndarray  #: [n, m] joint acceleration q̈ (rad/s²)
    x3: np.ndarray  #: [n, m] true total disturbance x_3 = q̈ − u (rad/s²)
    dxhat: np.ndarray  #: [n, 3, m] observer derivative
    #: each edge's two own views (first endpoint's, second's) under sampled links [D12]
    views: tuple[EdgeSignals, EdgeSignals] | None = None


#: The output of a digital controller held between its control instants: (u, τ), each [n, m].
Held = tuple[np.ndarray, np.ndarray]


@dataclass(frozen=True)
class Latched:
    """What is held between sampling instants (docs/model.md §3.4, §9); None: not sampled."""

    control: Held | None = None  #: a digital controller's (u, τ)
    sensed: np.ndarray | None = None  #: [n, m] the sensor's reading y (rad) [D13]
    links: dict[str, np.ndarray] | None = None  #: the link state (`links.LINK_NAMES`) [D12]
    #: continuous delayed links: the past of φ the views read (`links.Past`) [D12]
    past: Past | None = None


def views_at(t: float, prm: Parameters, latched: Latched | None) -> np.ndarray | None:
    """φ̃ [2l, d] every agent holds of its neighbours at t (s), or None for exact links."""
    if latched is None:
        return None
    if latched.past is not None:
        return delayed_views(t, latched.past, prm.links, prm.edges.ends)
    if latched.links is None:
        return None
    return view_positions(t, latched.links, prm.links, prm.edges.ends)


def closed_loop(t: float, phi: np.ndarray, q: np.ndarray, dq: np.ndarray, xhat: np.ndarray,
                prm: Parameters, latched: Latched | None = None) -> ClosedLoop:
    """Evaluate generator, controller, plant and observer at time t (s).

    ``latched``: what is held since the last sampling instant. A digital controller's (u, τ)
    (docs/model.md §3.4) drives the plant and the observer instead of the tracking law's u(t)
    and its torque; s and ϱ are still those of the instant (the funnel holds at every t). A
    sampled sensor's y [D13] replaces q in the observer's innovation. Sampled links' views
    [D12] replace the neighbours' φ_j in each agent's edge terms. Actuation is `actuate`
    [D14]: ``u`` of the result is the input the observer is told, ``tau`` the applied
    torque."""
    latched = latched or Latched()
    views = views_at(t, prm, latched)
    sigma, _true, own = generator_terms(phi, t, prm.edges, prm.generator, views)
    trk = tracking_law(t, phi, sigma, xhat, prm.controller)
    if latched.control is None:
        u, tau = actuate(q, dq, trk.u, prm.arms, prm.controller.feedforward, prm.actuation)
    else:
        u, tau = latched.control
    ddq = acceleration(t, q, dq, tau, prm.arms)
    y = q if latched.sensed is None else latched.sensed
    dxhat = observer_derivative(y, xhat, u, prm.observer)
    return ClosedLoop(sigma, trk.rho, trk.s, u, tau, ddq, ddq - u, dxhat, own)


def control(t: float, y: np.ndarray, prm: Parameters, latched: Latched | None = None) -> Held:
    """The controller's output (u, τ) at the control instant t (s) from the packed state y
    (and the views held, ``latched``): what a digital controller computes there and holds
    until its next instant (u: the input the observer is told, `actuate`)."""
    x = State.from_flat(y, prm.dims)
    sigma = generator_velocity(x.phi, t, prm.edges, prm.generator, views_at(t, prm, latched))
    u = tracking_law(t, x.phi, sigma, x.xhat, prm.controller).u
    return actuate(x.q, x.dq, u, prm.arms, prm.controller.feedforward, prm.actuation)


def rhs(t: float, y: np.ndarray, prm: Parameters, latched: Latched | None = None) -> np.ndarray:
    """dy/dt of the whole closed loop, y = `State.flat` (``latched``: as `closed_loop`)."""
    x = State.from_flat(y, prm.dims)
    cl = closed_loop(t, x.phi, x.q, x.dq, x.xhat, prm, latched)
    return State(cl.sigma, x.dq, cl.ddq, cl.dxhat).flat()
