"""Sampled links' Taichi forms (the engine's), beside the numpy form `links` [D12].

A form says whether links are sampled (``sampled``, compile-time) and gives what agent i
holds of j at time t from the newest message (``view``: its φ_j, or under the first-order
hold φ_j extrapolated with the ς_j sent at s). ``message_lost`` is the loss of message k on
one directed edge, with its Gilbert–Elliott state, drawn as `links.message_lost` draws it.
"""

import taichi as ti

from . import rng_ti
from .rng import STREAMS


@ti.data_oriented
class ExactLinksForm:
    """The paper's links: every agent reads its neighbours' φ_j exactly, at every t."""

    sampled = False


@ti.data_oriented
class ZeroHoldLinksForm:
    """Sampled links, the newest message held as it is (``comms.hold = "zero"``)."""

    sampled = True

    @ti.func
    def view(self, phi, sigma, s, t):
        return phi


@ti.data_oriented
class FirstHoldLinksForm(ZeroHoldLinksForm):
    """Sampled links, the newest message extrapolated (``comms.hold = "first"``)."""

    @ti.func
    def view(self, phi, sigma, s, t):
        return phi + (t - s) * sigma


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
