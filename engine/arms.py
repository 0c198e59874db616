"""The agents' plants from ``[arms]``: the model (or one per agent group), θ and θ̂ rows.

One model (``arms.model = "two_link"``): its parameter sets cycle over the agents (agent i
gets set i mod len). A list of models (docs/model.md §8.3): agent i is in group
``arms.group[i mod len]`` (empty: i mod len(arms.model)), group g has plant
``arms.model[g]`` and parameter set ``arms.theta[g]`` (empty: its model's default sets,
cycled over the group's agents), all groups the same m = d [D11]. Where the groups have
more than one distinct plant the swarm is one `Mixed` plant; otherwise the one plant with
one row per agent.
"""

from __future__ import annotations

import numpy as np

from .config.arrays import cycled
from .config.schema import ArmsConfig
from .errors import ScenarioError
from .model.plants import Mixed, Plant, plant_class
from .model.plants.mixed import either


def plant_models(arms: ArmsConfig) -> tuple[str, ...]:
    """The plants ``arms.model`` names: one, or one per agent group; `ScenarioError` for an
    empty list."""
    models = (arms.model,) if isinstance(arms.model, str) else tuple(arms.model)
    if not models:
        raise ScenarioError("arms.model", [], "expected a plant's name or a list of one per "
                            "agent group")
    return models


def coordinates(arms: ArmsConfig) -> str:
    """What an entry of q is called, as a table names it: "joint", "axis" (point masses), or
    both joined by "or" in the order of ``arms.model`` for a swarm of both
    (`Plant.coordinate`)."""
    return either(plant_class(m).coordinate for m in plant_models(arms))


def plant_rows(arms: ArmsConfig, n: int, d: int,
               rng: np.random.Generator) -> tuple[Plant, np.ndarray, np.ndarray]:
    """(the plant, θ [n, P], θ̂ [n, P]) of n agents in a formation of dimension d; draws
    ``arms.theta_band``'s spread from ``rng`` (first, before anything else)."""
    models = plant_models(arms)
    if "serial" not in models and arms.gravity_direction != ArmsConfig().gravity_direction:
        raise ScenarioError("arms.gravity_direction", list(arms.gravity_direction),
                            "applies to arms.model = 'serial' only")
    if isinstance(arms.model, str):
        if arms.group:
            raise ScenarioError("arms.group", list(arms.group), "needs a list of models in "
                                "arms.model (one per group)")
        return _one_plant(arms, n, d, rng)
    return _groups(arms, models, n, d, rng)


def _joints(model: str, width: int, key: str, d: int, what: str) -> int:
    """m of a ``model`` row of ``width`` values, which the output map z = q needs = d."""
    m = plant_class(model).joints_of(width, key) or d  # 0: the plant takes m from d
    if m != d:
        raise ScenarioError(key, f"<{model}, m = {m} joints>",
                            f"the output map z = q [D11] needs m = d = {d} joints (one per "
                            f"coordinate of the formation){what}")
    return m


def _banded(plant: Plant, rows: np.ndarray, band: float, rng: np.random.Generator) -> np.ndarray:
    """θ_i = row · (1 + U(−band, band)) on the columns the plant spreads."""
    if band <= 0:
        return rows
    spread = 1.0 + rng.uniform(-band, band, rows.shape)
    return np.where(plant.banded(), rows * spread, rows)


def _one_plant(arms: ArmsConfig, n: int, d: int,
               rng: np.random.Generator) -> tuple[Plant, np.ndarray, np.ndarray]:
    cls = plant_class(arms.model)
    sets = arms.theta or cls.default_theta
    if not sets:
        raise ScenarioError("arms.theta", [], f"arms.model = {arms.model!r} has no default "
                            "parameters: give its parameter sets (docs/model.md §3.1)")
    widths = {len(row) for row in sets} | {len(row) for row in arms.nominal}
    if len(widths) != 1:
        raise ScenarioError("arms.nominal" if arms.nominal else "arms.theta",
                            f"<rows of {sorted(widths)} values>",
                            "every parameter set (theta and nominal) needs the same width")
    m = _joints(arms.model, widths.pop(), "arms.theta", d, "")
    plant = cls(m, np.array(arms.gravity_direction))
    theta = _banded(plant, cycled(sets, n, "arms.theta"), arms.theta_band, rng)
    theta_hat = cycled(arms.nominal, n, "arms.nominal") if arms.nominal else theta.copy()
    plant.check_params(theta, "arms.theta", len(sets))
    if arms.nominal:
        plant.check_params(theta_hat, "arms.nominal", len(arms.nominal))
    return plant, theta, theta_hat


def _groups(arms: ArmsConfig, models: tuple[str, ...], n: int, d: int,
            rng: np.random.Generator) -> tuple[Plant, np.ndarray, np.ndarray]:
    count = len(models)
    for key, sets in (("arms.theta", arms.theta), ("arms.nominal", arms.nominal)):
        if sets and len(sets) != count:
            raise ScenarioError(key, f"<{len(sets)} sets>", f"with {count} models in "
                                "arms.model: one parameter set per group, in its model's layout")
    group = np.asarray(arms.group or range(count))[np.arange(n) % len(arms.group or models)]
    if np.any(group >= count):
        raise ScenarioError("arms.group", list(arms.group), f"expected group indices in "
                            f"0..{count - 1} (one per entry of arms.model)")
    empty = sorted(set(range(count)) - set(group.tolist()))
    if empty:
        raise ScenarioError("arms.group", list(arms.group or ()), f"group {empty[0]} "
                            f"(arms.model[{empty[0]}] = {models[empty[0]]!r}) has no agent "
                            f"among the {n}")
    distinct = list(dict.fromkeys(models))
    plants = {name: plant_class(name)(d, np.array(arms.gravity_direction)) for name in distinct}
    theta_rows: list[np.ndarray] = [np.empty(0)] * n
    hat_rows: list[np.ndarray] = [np.empty(0)] * n
    for g, model in enumerate(models):
        agents = np.flatnonzero(group == g)
        plant = plants[model]
        sets = (arms.theta[g],) if arms.theta else plant.default_theta
        if not sets:
            raise ScenarioError("arms.theta", [], f"arms.model[{g}] = {model!r} has no "
                                "default parameters: give one set per group (docs/model.md "
                                "§3.1)")
        key = f"arms.theta[{g}]" if arms.theta else f"arms.model[{g}]"
        _joints(model, len(sets[0]), key, d, " in every group")
        if arms.nominal and len(arms.nominal[g]) != len(sets[0]):
            raise ScenarioError(f"arms.nominal[{g}]", list(arms.nominal[g]),
                                f"expected the {len(sets[0])} values of arms.model[{g}] = "
                                f"{model!r} (the layout of its theta)")
        theta = _banded(plant, cycled(sets, len(agents), key), arms.theta_band, rng)
        hat = cycled((arms.nominal[g],), len(agents), key) if arms.nominal else theta.copy()
        for label, rows in (("arms.theta", theta), ("arms.nominal", hat)):
            try:
                plant.check_params(rows, label, len(sets))
            except ScenarioError as exc:
                raise ScenarioError(f"{label}[{g}]", exc.value, exc.expected) from None
        for k, i in enumerate(agents):
            theta_rows[i], hat_rows[i] = theta[k], hat[k]
    if len(distinct) == 1:
        return plants[distinct[0]], np.array(theta_rows), np.array(hat_rows)
    mixed = Mixed(tuple(plants.values()))
    kind = np.array([distinct.index(models[g]) for g in group], dtype=float)
    return mixed, mixed.pack(kind, theta_rows), mixed.pack(kind, hat_rows)
