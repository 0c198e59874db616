"""Imperfect links [D12] (docs/model.md §9.4, §9.5): what each agent holds of its
neighbours' φ_j, and how it changes at a sampling instant. Numpy form; the engine's is in
its kernels (`engine.executors.taichi.blocks`, `links_ti`), checked against this one.

Continuous delayed links see φ_j(t − τ_c) (`delayed_views`) of a past: the reference's is
its solver's dense output; the engine's is each agent's history, its (φ, ς) every T s in
the rings below, read by cubic Hermite interpolation (`history_past`).

The link state is a set of named arrays (`engine.state.LINK_NAMES`), part of `State.held`:
``view_phi``, ``view_sigma`` [2l, d] the newest message held on each directed edge (φ_j and
ς_j at its send time), ``view_time`` [2l] that send time (s), ``view_bad`` [2l] the
Gilbert–Elliott state (1: bad) after the last message, ``ring_phi``, ``ring_sigma``
[K, n, d] each agent's last K sends (message k in slot k mod K), ``msg_lost``, ``msg_cut``
[n] the messages to each agent lost and cut so far. Directed edge 2e is edge e's first
endpoint's view of its second, 2e + 1 the reverse.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..state import LINK_NAMES
from . import rng
from .params import EdgeArrays, LinkParams

__all__ = ["LINK_NAMES", "arrivals_due", "at_instant", "delayed_views", "delivered_at",
           "history_past", "initial_views", "message_lost", "receivers_senders", "senders_at",
           "view_positions"]

#: A past of φ: s (s) → φ [n, d] (m) at s, φ(0) for s ≤ 0.
Past = Callable[[float], np.ndarray]


def initial_views(phi0: np.ndarray, ends: np.ndarray, ring: int, period: float
                  ) -> dict[str, np.ndarray]:
    """The link state at t = 0, before any message arrives: every agent holds its
    neighbours' φ_j(0) with ς_j = 0 (a constant past, as a continuous link's φ_j(s) = φ_j(0)
    for s < 0), as if sent one send ``period`` (s) before 0, message −1, so that message 0,
    sent at 0, is told from it by its send time (`delivered_at`); the rings hold φ(0)."""
    n, d = phi0.shape
    l = len(ends)
    _, senders = receivers_senders(ends)
    return {"view_phi": phi0[senders], "view_sigma": np.zeros((2 * l, d)),
            "view_time": np.full(2 * l, -period), "view_bad": np.zeros(2 * l),
            "ring_phi": np.broadcast_to(phi0, (ring, n, d)).copy(),
            "ring_sigma": np.zeros((ring, n, d)), "msg_lost": np.zeros(n),
            "msg_cut": np.zeros(n)}


def receivers_senders(ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """([2l] the agent holding each directed view, [2l] the agent it views)."""
    return ends.ravel(), np.stack([ends[:, 1], ends[:, 0]], axis=1).ravel()


def view_positions(t: float, state: dict[str, np.ndarray], links: LinkParams,
                   ends: np.ndarray) -> np.ndarray:
    """φ̃ [2l, d] (m) at time t from the link state: the held φ_j, or under
    ``comms.hold = "first"`` extrapolated from its send time with the ς_j sent beside it;
    under continuous links the senders' history at t − τ_c (``ends`` [l, 2]: the edges)."""
    if links.continuous:
        return delayed_views(t, history_past(state, links), links, ends)
    if links.hold == "first":
        return state["view_phi"] + (t - state["view_time"])[:, None] * state["view_sigma"]
    return state["view_phi"]


def delayed_views(t: float, past: Past, links: LinkParams, ends: np.ndarray) -> np.ndarray:
    """φ̃_c = φ_j(t − τ_c) [2l, d] (m) on every directed edge c (j its sender) from
    ``past``, evaluated once per distinct delay (`LinkParams.delay_groups`)."""
    _, senders = receivers_senders(ends)
    out = None
    for delay, rows in links.delay_groups:
        phi = past(t - delay)
        out = np.empty((len(senders), phi.shape[1])) if out is None else out
        out[rows] = phi[senders[rows]]
    return out


def history_past(state: dict[str, np.ndarray], links: LinkParams) -> Past:
    """The engine's past of φ under continuous links: entry k of each agent's history at
    k T (ring slot k mod K) holds (φ, ς); between entries a = ⌊s/T⌋ and a + 1 the cubic
    Hermite interpolant with ς as the slope, φ(0) for s ≤ 0 (as `links_ti`'s form)."""
    period, ring = links.every * links.tick, links.ring
    phis, sigmas = state["ring_phi"], state["ring_sigma"]

    def past(s: float) -> np.ndarray:
        if not s > 0:
            return phis[0]
        u = s / period
        a = int(np.floor(u))
        th = u - a
        c = 1.0 - th
        pa, pb = phis[a % ring], phis[(a + 1) % ring]
        sa, sb = sigmas[a % ring], sigmas[(a + 1) % ring]
        return (((1.0 + 2.0 * th) * c * c) * pa + (th * th * (3.0 - 2.0 * th)) * pb
                + (period * th * c) * (c * sa - th * sb))

    return past


def at_instant(tick: int, dt: float, phi: np.ndarray, sigma: np.ndarray | None,
               state: dict[str, np.ndarray], links: LinkParams, e: EdgeArrays
               ) -> dict[str, np.ndarray]:
    """The link state after sampling instant ``tick`` (time tick · dt): first the sends of
    every agent whose send tick it is (`senders_at`; φ, ς [n, d] of this instant, ς computed
    with the views held before it; ``sigma`` is read only when someone sends), then every
    arrival due at the tick, each lost, cut or delivered."""
    out = {name: value.copy() for name, value in state.items()}
    every, ring = links.every, links.ring
    sending = senders_at(tick, links)
    if sending.any():
        j = np.flatnonzero(sending)
        slot = ((tick - links.phase[j]) // every) % ring
        out["ring_phi"][slot, j] = phi[j]
        out["ring_sigma"][slot, j] = sigma[j]
    recv, send = receivers_senders(e.ends)
    c = arrivals_due(tick, links, e.ends)
    if not len(c):
        return out
    k = (tick - links.delay[c] - links.phase[send[c]]) // every
    lost = message_lost(c, recv[c], send[c], k, out["view_bad"], links)
    cut = np.zeros(len(c), bool)
    if links.range_cut:
        dist = np.linalg.norm(phi[recv[c]] - phi[send[c]], axis=1)
        cut = ~lost & (dist >= e.R[c // 2])
    ok = ~lost & ~cut
    np.add.at(out["msg_lost"], recv[c[lost]], 1.0)
    np.add.at(out["msg_cut"], recv[c[cut]], 1.0)
    slot = k[ok] % ring
    out["view_phi"][c[ok]] = out["ring_phi"][slot, send[c[ok]]]
    out["view_sigma"][c[ok]] = out["ring_sigma"][slot, send[c[ok]]]
    out["view_time"][c[ok]] = (k[ok] * every + links.phase[send[c[ok]]]) * dt
    return out


def arrivals_due(tick: int, links: LinkParams, ends: np.ndarray) -> np.ndarray:
    """The directed edges c on which a message is due at ``tick`` (message k arrives at tick
    k · every + phase[sender] + delay[c], k ≥ 0), whether it is then lost, cut or delivered;
    ``ends`` [l, 2] the edges' endpoints."""
    send = receivers_senders(ends)[1]
    offset = links.delay + links.phase[send]
    return np.flatnonzero((tick >= offset) & ((tick - offset) % links.every == 0))


def delivered_at(tick: int, state: dict[str, np.ndarray], links: LinkParams,
                 ends: np.ndarray) -> np.ndarray:
    """The directed edges c whose message due at ``tick`` (`arrivals_due`) was delivered,
    neither lost nor cut: read from the link state after the instant (`at_instant`), whose
    view of c then holds that message, sent at (tick − delay[c]) ticks of ``links.tick``
    (s); a lost or cut one leaves the view an older message, sent a whole period or more
    before."""
    c = arrivals_due(tick, links, ends)
    sent = (tick - links.delay[c]) * links.tick
    return c[np.abs(state["view_time"][c] - sent) < 0.5 * links.every * links.tick]


def senders_at(tick: int, links: LinkParams) -> np.ndarray:
    """[n] bool: the agents that send at ``tick`` (k · every + their phase, k ≥ 0)."""
    return (tick >= links.phase) & ((tick - links.phase) % links.every == 0)


def message_lost(c: np.ndarray, recv: np.ndarray, send: np.ndarray, k: np.ndarray,
                 bad: np.ndarray, links: LinkParams) -> np.ndarray:
    """[len(c)] bool: whether message k on directed edges c (receiver, sender) is lost;
    under bursts the Gilbert–Elliott state ``bad`` [2l] of those edges is advanced in place.
    Independent losses draw stream "loss", bursts stream "burst", ids (receiver, sender),
    instant k."""
    if links.loss <= 0:
        return np.zeros(len(c), bool)
    if links.burst <= 0:
        return rng.uniform(links.key, rng.STREAMS["loss"], recv, send, k) < links.loss
    u = rng.uniform(links.key, rng.STREAMS["burst"], recv, send, k)
    was = bad[c] > 0
    now = np.where(was, ~(u < links.bad_to_good), u < links.good_to_bad)
    bad[c] = now.astype(float)
    return now
