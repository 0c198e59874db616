"""What the engine's kernels specialise on at compile time: one `Variant` per run shape.

The formation's dimension d, the joint count m, the Module I law's, the plant's, the
sensor's, the actuators' and the links' Taichi forms and whether a digital controller holds u and τ
are fixed for a run and known before its first launch, so the kernels take them as one
template argument: ``ti.static``
loops over d and m, the law's and the plant's ``@ti.func`` methods called directly (no
branch on a law or plant name inside a kernel), and the record columns of these sizes.
`variant` returns one object per combination, so Taichi compiles each kernel once per
variant and process.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from functools import cache

from ...model.laws import law_of
from ...model.plants import Mixed, plant_class
from .params import Table, agent_record


@dataclass(frozen=True, eq=False)
class Variant:
    """The compile-time choices of a run's kernels."""

    d: int  #: the formation's dimension (φ, ς are d-vectors)
    m: int  #: joints per agent (q, q̇, x̂_k, u, τ are m-vectors)
    law: object  #: the Module I law's Taichi form (``Law.taichi_form``)
    plant: object  #: the plant's Taichi form (``Plant.taichi_form``)
    params: int  #: P, the width of the plant's parameter row θ_i
    digital: bool  #: a digital controller's held (u, τ) drives plant and observer
    record: Table  #: the per-agent record columns (`params.agent_record` of d, m, links)
    sensor: object  #: the sensor's Taichi form (`SensingParams.taichi_form`) [D13]
    actuator: object  #: the actuators' Taichi form (`ActuationParams.taichi_form`) [D14]
    links: object  #: the links' Taichi form (`LinkParams.taichi_form`) [D12]
    #: θ̂ = θ for every agent (no ``arms.nominal``): M̂ is M, so a stage computes one mass
    #: matrix, not two (the same bits: M̂ from θ̂'s values is M from θ's)
    exact_nominal: bool = False

    @property
    def latches(self) -> bool:
        """Whether anything is latched at sampling instants (controller, sensor, links)."""
        return self.digital or self.sensor.sampled or self.links.viewed


def _load(path: str) -> type:
    module, name = path.split(":")
    return getattr(importlib.import_module(module), name)


@cache
def variant(d: int, m: int, law: str, plants: tuple[str, ...], digital: bool,
            sensor: str = "engine.model.sensing_ti:ExactSensorForm",
            actuator: str = "engine.model.actuation_ti:IdealActuatorForm",
            links: str = "engine.model.links_ti:ExactLinksForm",
            exact_nominal: bool = False) -> Variant:
    """The one `Variant` of these choices (Taichi must be initialised; ``plants`` the
    ``Plant.models`` of the run, several for a mixed swarm; ``sensor``, ``actuator`` and
    ``links`` the forms' ``module:name``; ``exact_nominal``: θ̂ = θ for every agent)."""
    each = [plant_class(name)(m) for name in plants]
    forms = tuple(_load(p.taichi_form)(m) for p in each)
    if len(each) == 1:
        plant, params = forms[0], each[0].params
    else:
        mixed = Mixed(tuple(each))
        plant = _load(mixed.taichi_form)(m, forms, tuple(p.params for p in each))
        params = mixed.params
    link_form = _load(links)()
    return Variant(d, m, _load(law_of(law).taichi_form)(), plant, params, digital,
                   agent_record(d, m, link_form.viewed), _load(sensor)(), _load(actuator)(),
                   link_form, exact_nominal)
