"""The sensor's Taichi forms (the engine's), beside the numpy form `sensing` [D13].

``sample`` reads y = Q(q + n) at a sensor instant from agent i's joint angles ``qq``
(an m-vector): n from the counter-based generator (`rng_ti.normal`, stream "noise", ids
(i, joint), the instant ``index``), Q rounding to ``quantum`` (halves upward). The engine
holds it until the next instant; the exact sensor is never sampled (the observer reads q).
"""

import taichi as ti

from . import rng_ti
from .rng import STREAMS


@ti.data_oriented
class ExactSensorForm:
    """The paper's sensor: the observer reads q itself, continuously."""

    sampled = False


@ti.data_oriented
class SampledSensorForm:
    """A sampled sensor: y = Q(q + n) read at each sensor instant and held."""

    sampled = True

    @ti.func
    def sample(self, key, i, index, qq, noise, quantum):
        y = qq
        if noise > 0.0:
            for k in ti.static(range(qq.n)):
                y[k] = y[k] + noise * rng_ti.normal(key, STREAMS["noise"], i, k, index)
        if quantum > 0.0:
            y = quantum * ti.floor(y / quantum + 0.5)
        return y
