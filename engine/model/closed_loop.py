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
from .generator import EdgeSignals, generator_velocity
from .observer import observer_derivative
from .params import Parameters


@dataclass(frozen=True)
class ClosedLoop:
    """Everything the closed loop computes at one instant."""

    sigma: np.ndarray  #: [n, d] ς = φ̇ = ż (m/s)
    edges: EdgeSignals
    rho: np.ndarray  #: [n, m] tracking funnel ϱ_i(t) per joint
    s: np.ndarray  #: [n, m] surface s = e2 + λ e1
    u: np.ndarray  #: [n, m] virtual control u (rad/s²)
    tau: np.ndarray  #: [n, m] torque τ = M̂ u (+ the feedforward) (N·m)
    ddq: np.ndarray  #: [n, m] joint acceleration q̈ (rad/s²)
    x3: np.ndarray  #: [n, m] true total disturbance x_3 = q̈ − u (rad/s²)
    dxhat: np.ndarray  #: [n, 3, m] observer derivative


#: The output of a digital controller held between its control instants: (u, τ), each [n, m].
Held = tuple[np.ndarray, np.ndarray]


def closed_loop(t: float, phi: np.ndarray, q: np.ndarray, dq: np.ndarray, xhat: np.ndarray,
                prm: Parameters, held: Held | None = None,
                sensed: np.ndarray | None = None) -> ClosedLoop:
    """Evaluate generator, controller, plant and observer at time t (s).

    ``held`` = (u, τ) of the last control instant (a digital controller, docs/model.md §3.4):
    the plant and the observer then take those instead of the tracking law's u(t) and its
    torque; s and ϱ are still those of the instant (the funnel holds at every t). ``sensed``
    = y [n, m] read at the last sensor instant [D13]: the observer's innovation uses it in
    place of q. Actuation is `actuate` [D14]: ``u`` of the result is the input the observer
    is told, ``tau`` the applied torque."""
    sigma, sig_e = generator_velocity(phi, t, prm.edges, prm.generator)
    trk = tracking_law(t, phi, sigma, xhat, prm.controller)
    if held is None:
        u, tau = actuate(q, dq, trk.u, prm.arms, prm.controller.feedforward, prm.actuation)
    else:
        u, tau = held
    ddq = acceleration(t, q, dq, tau, prm.arms)
    dxhat = observer_derivative(q if sensed is None else sensed, xhat, u, prm.observer)
    return ClosedLoop(sigma, sig_e, trk.rho, trk.s, u, tau, ddq, ddq - u, dxhat)


def control(t: float, y: np.ndarray, prm: Parameters) -> Held:
    """The controller's output (u, τ) at the control instant t (s) from the packed state y:
    what a digital controller computes there and holds until its next instant (u: the input
    the observer is told, `actuate`)."""
    x = State.from_flat(y, prm.dims)
    sigma, _ = generator_velocity(x.phi, t, prm.edges, prm.generator)
    u = tracking_law(t, x.phi, sigma, x.xhat, prm.controller).u
    return actuate(x.q, x.dq, u, prm.arms, prm.controller.feedforward, prm.actuation)


def rhs(t: float, y: np.ndarray, prm: Parameters, held: Held | None = None,
        sensed: np.ndarray | None = None) -> np.ndarray:
    """dy/dt of the whole closed loop, y = `State.flat` (``held``, ``sensed``: as
    `closed_loop`)."""
    x = State.from_flat(y, prm.dims)
    cl = closed_loop(t, x.phi, x.q, x.dq, x.xhat, prm, held, sensed)
    return State(cl.sigma, x.dq, cl.ddq, cl.dxhat).flat()
