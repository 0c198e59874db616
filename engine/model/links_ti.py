"""Imperfect links' Taichi forms (the engine's), beside the numpy form `links` [D12].

A form says, at compile time, whether agents act on their own views (``viewed``), whether
those are messages sent and received at instants (``sampled``) or a continuous link's past
(``continuous``), and gives the view: from the newest message (``view``: its φ_j, or under
the first-order hold φ_j extrapolated with the ς_j sent at s), or from the sender's
history at t − τ (``past``, a cubic Hermite interpolant). ``message_lost`` is the loss of
message k on one directed edge, with its Gilbert–Elliott state, drawn as
`links.message_lost` draws it.
"""

import taichi as ti

from . import rng_ti
from .rng import STREAMS


@ti.data_oriented
class ExactLinksForm:
    """The paper's links: every agent reads its neighbours' φ_j exactly, at every t."""

    viewed = False
    sampled = False
    continuous = False


@ti.data_oriented
class ZeroHoldLinksForm:
    """Sampled links, the newest message held as it is (``comms.hold = "zero"``)."""

    viewed = True
    sampled = True
    continuous = False

    @ti.func
    def view(self, phi, sigma, s, t):
        return phi


@ti.data_oriented
class FirstHoldLinksForm(ZeroHoldLinksForm):
    """Sampled links, the newest message extrapolated (``comms.hold = "first"``)."""

    @ti.func
    def view(self, phi, sigma, s, t):
        return phi + (t - s) * sigma


@ti.data_oriented
class ContinuousLinksForm:
    """Continuous delayed links (``comms.period = 0``, docs/model.md §9.5): agent i sees
    φ_j(t − τ_ij), φ_j(s) = φ_j(0) for s ≤ 0, from j's history of (φ, ς) every T s."""

    viewed = True
    sampled = False
    continuous = True

    @ti.func
    def past(self, ring_phi: ti.template(), ring_sigma: ti.template(), j, s, period, ring):
        """φ_j(s) (m) from entries a = ⌊s/T⌋ and a + 1 of j's history (entry k at k T in
        ring slot k mod K = ``ring``): the cubic Hermite interpolant with the ς kept beside
        each φ as its slope; φ_j(0) for s ≤ 0."""
        out = ring_phi[0, j]
        if s > 0.0:
            u = s / period
            a = ti.cast(ti.floor(u), ti.i32)
            th = u - a
            c = 1.0 - th
            pa, pb = ring_phi[a % ring, j], ring_phi[(a + 1) % ring, j]
            sa, sb = ring_sigma[a % ring, j], ring_sigma[(a + 1) % ring, j]
            out = ((1.0 + 2.0 * th) * c * c) * pa + (th * th * (3.0 - 2.0 * th)) * pb \
                + (period * th * c) * (c * sa - th * sb)
        return out


@ti.func
def message_lost(key, recv, send, k, bad, loss, burst, good_to_bad, bad_to_good):
    """(1 if message k from ``send`` to ``recv`` is lost else 0, the Gilbert–Elliott state
    after it): independent losses (stream "loss") unless ``burst`` (stream "burst")."""
    lost = 0
    now = bad
    if loss > 0.0:
        if burst == 0:
            if rng_ti.uniform(key, STREAMS["loss"], recv, send, k, 0) < loss:
                lost = 1
        else:
            u = rng_ti.uniform(key, STREAMS["burst"], recv, send, k, 0)
            if bad > 0.0:
                now = 0.0 if u < bad_to_good else 1.0
            else:
                now = 1.0 if u < good_to_bad else 0.0
            lost = 1 if now > 0.0 else 0
    return lost, now
