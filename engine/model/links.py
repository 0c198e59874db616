"""Sampled links [D12] (docs/model.md §9.4): what each agent holds of its neighbours' φ_j,
and how it changes at a sampling instant. Numpy form; the engine's is in its kernels
(`engine.executors.taichi.blocks`), checked against this one.

The link state is a set of named arrays (`engine.state.LINK_NAMES`), part of `State.held`:
``view_phi``, ``view_sigma`` [2l, d] the newest message held on each directed edge (φ_j and
ς_j at its send time), ``view_time`` [2l] that send time (s), ``view_bad`` [2l] the
Gilbert–Elliott state (1: bad) after the last message, ``ring_phi``, ``ring_sigma``
[K, n, d] each agent's last K sends (message k in slot k mod K), ``msg_lost``, ``msg_cut``
[n] the messages to each agent lost and cut so far. Directed edge 2e is edge e's first
endpoint's view of its second, 2e + 1 the reverse.
"""

from __future__ import annotations

import numpy as np

from ..state import LINK_NAMES
from . import rng
from .params import EdgeArrays, LinkParams

__all__ = ["LINK_NAMES", "at_instant", "initial_views", "message_lost", "receivers_senders",
           "view_positions"]


def initial_views(phi0: np.ndarray, ends: np.ndarray, ring: int) -> dict[str, np.ndarray]:
    """The link state at t = 0, before any message arrives: every agent holds its
    neighbours' φ_j(0) with ς_j = 0 (a constant past, as a continuous link's φ_j(s) = φ_j(0)
    for s < 0); the rings hold φ(0)."""
    n, d = phi0.shape
    l = len(ends)
    _, senders = receivers_senders(ends)
    return {"view_phi": phi0[senders], "view_sigma": np.zeros((2 * l, d)),
            "view_time": np.zeros(2 * l), "view_bad": np.zeros(2 * l),
            "ring_phi": np.broadcast_to(phi0, (ring, n, d)).copy(),
            "ring_sigma": np.zeros((ring, n, d)), "msg_lost": np.zeros(n),
            "msg_cut": np.zeros(n)}


def receivers_senders(ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """([2l] the agent holding each directed view, [2l] the agent it views)."""
    return ends.ravel(), np.stack([ends[:, 1], ends[:, 0]], axis=1).ravel()


def view_positions(t: float, state: dict[str, np.ndarray], links: LinkParams) -> np.ndarray:
    """φ̃ [2l, d] (m) at time t: the held φ_j, or under ``comms.hold = "first"`` extrapolated
    from its send time with the ς_j sent beside it."""
    if links.hold == "first":
        return state["view_phi"] + (t - state["view_time"])[:, None] * state["view_sigma"]
    return state["view_phi"]


def at_instant(tick: int, dt: float, phi: np.ndarray, sigma: np.ndarray | None,
               state: dict[str, np.ndarray], links: LinkParams, e: EdgeArrays
               ) -> dict[str, np.ndarray]:
    """The link state after sampling instant ``tick`` (time tick · dt): first every agent's
    send, if the tick is a send tick (φ, ς [n, d] of this instant, ς computed with the views
    held before it; ``sigma`` is read on send ticks only), then every arrival due at the
    tick, each lost, cut or delivered."""
    out = {name: value.copy() for name, value in state.items()}
    every, ring = links.every, links.ring
    if tick % every == 0:
        slot = (tick // every) % ring
        out["ring_phi"][slot] = phi
        out["ring_sigma"][slot] = sigma
    due = (tick >= links.delay) & ((tick - links.delay) % every == 0)
    if not due.any():
        return out
    recv, send = receivers_senders(e.ends)
    c = np.flatnonzero(due)
    k = (tick - links.delay[c]) // every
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
    out["view_time"][c[ok]] = (k[ok] * every) * dt
    return out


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
