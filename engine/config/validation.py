"""Validation of plain data (as parsed from TOML) against the scenario schema.

Every key has a type, a default and a range (`engine.config.schema`). An unknown key, a
wrong type, a non-finite number or an out-of-range value raises `ScenarioError` naming
the key, the value and what is allowed. Cross-field checks (array lengths against
``graph.n``, distances against the radii, funnels at t = 0) happen later, when the
scenario becomes a `Problem` (`engine.problem`).
"""

from __future__ import annotations

import math
import numbers
import types
import typing
from dataclasses import asdict, fields
from typing import Any, Literal, Union, get_args, get_origin

import numpy as np

from ..errors import ScenarioError
from .schema import SECTIONS, Scenario


def with_overrides(scenario: Scenario, overrides: dict[str, Any]) -> Scenario:
    """A new scenario with ``{"section.key": value}`` applied and re-validated."""
    data = asdict(scenario)
    for dotted, value in overrides.items():
        set_dotted(data, dotted, value)
    return scenario_from_dict(data)


def set_dotted(data: dict[str, Any], dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    if len(parts) == 1 and parts[0] in ("name", "description"):
        data[parts[0]] = value
        return
    if len(parts) != 2 or parts[0] not in SECTIONS:
        raise ScenarioError(
            dotted, value, f"expected section.key with section one of {', '.join(SECTIONS)}"
        )
    section = data.setdefault(parts[0], {})
    if not isinstance(section, dict):
        raise ScenarioError(parts[0], section, "expected a table")
    section[parts[1]] = value


def scenario_from_dict(data: dict[str, Any]) -> Scenario:
    """Validate a plain dict (as from TOML) into a `Scenario`."""
    if not isinstance(data, dict):
        raise ScenarioError("scenario", data, "expected a table")
    known = {f.name for f in fields(Scenario)}
    for key in data:
        if key not in known:
            raise ScenarioError(key, data[key], f"unknown key; allowed: {', '.join(sorted(known))}")
    kwargs: dict[str, Any] = {}
    for key in ("name", "description"):
        if key in data:
            kwargs[key] = _coerce(data[key], str, key, {})
    for section, cls in SECTIONS.items():
        if section in data:
            kwargs[section] = _build_section(section, cls, data[section])
    return Scenario(**kwargs)


def _build_section(section: str, cls: type, table: Any) -> Any:
    if not isinstance(table, dict):
        raise ScenarioError(section, table, "expected a table")
    hints = typing.get_type_hints(cls)
    by_name = {f.name: f for f in fields(cls)}
    for key in table:
        if key not in by_name:
            raise ScenarioError(
                f"{section}.{key}", table[key], f"unknown key; allowed: {', '.join(by_name)}"
            )
    kwargs = {}
    for name, value in table.items():
        path = f"{section}.{name}"
        kwargs[name] = _coerce(value, hints[name], path, by_name[name].metadata)
    return cls(**kwargs)


def _describe(tp: Any) -> str:
    origin = get_origin(tp)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(tp))
    if origin in (Union, types.UnionType):
        return " or ".join(_describe(a) for a in get_args(tp) if a is not type(None))
    if origin is tuple:
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of ({_describe(args[0])})"
        return f"a list of {len(args)} ({_describe(args[0])})"
    return {float: "a finite number", int: "an integer", str: "a string", bool: "true/false"}.get(
        tp, str(tp)
    )


def _coerce(value: Any, tp: Any, path: str, meta: Any) -> Any:
    """Check ``value`` against type ``tp`` and the numeric limits in ``meta``."""
    origin = get_origin(tp)
    if origin is Literal:
        if value not in get_args(tp) or isinstance(value, bool):
            raise ScenarioError(path, value, f"expected {_describe(tp)}")
        return value
    if origin in (Union, types.UnionType):
        options = get_args(tp)
        if value is None and type(None) in options:
            return None
        errors = []
        for option in options:
            if option is type(None):
                continue
            try:
                return _coerce(value, option, path, meta)
            except ScenarioError as exc:
                errors.append(exc)
        # Report the range error of a matching type rather than a type mismatch.
        for exc in errors:
            if not exc.expected.startswith("expected"):
                raise exc
        raise ScenarioError(path, value, f"expected {_describe(tp)}")
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ScenarioError(path, value, f"expected {_describe(tp)}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], f"{path}[{i}]", meta) for i, v in enumerate(value))
        if len(value) != len(args):
            raise ScenarioError(path, value, f"expected {_describe(tp)}, got {len(value)}")
        return tuple(
            _coerce(v, a, f"{path}[{i}]", meta)
            for i, (v, a) in enumerate(zip(value, args, strict=True))
        )
    if tp is float:  # numpy scalars count: they are numbers.Real
        if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
            raise ScenarioError(path, value, "expected a finite number")
        value = float(value)
        if not math.isfinite(value):
            raise ScenarioError(path, value, "expected a finite number")
        if value != 0.0 and not MAGNITUDE[0] <= abs(value) <= MAGNITUDE[1]:
            raise ScenarioError(path, value, f"expected 0 or a magnitude in [{MAGNITUDE[0]:g}, "
                                f"{MAGNITUDE[1]:g}] (the model's squares, cubes and "
                                "reciprocals of it must stay finite in float64)")
        _check_limits(value, path, meta)
        return value
    if tp is int:  # numpy integers count: they are numbers.Integral
        if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
            raise ScenarioError(path, value, "expected an integer")
        value = int(value)
        if not -(2**63) <= value < 2**63:
            raise ScenarioError(path, value, "expected an integer that fits 64 bits (it is "
                                "stored as one)")
        _check_limits(value, path, meta)
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ScenarioError(path, value, "expected a string")
        if any(ord(c) < 32 and c not in "\t\n" for c in value):
            raise ScenarioError(path, value, "expected printable text (no NUL or control "
                                "characters: file attributes and names end at them)")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ScenarioError(path, value, "expected true or false")
        return value
    raise TypeError(f"unsupported field type {tp!r} at {path}")  # programming error


#: The magnitudes a nonzero real key may take: the model squares, cubes and inverts its
#: numbers (ϱ∞⁻², the observer gains' powers of their scale), and every such value must stay
#: a finite float64 (about 1.8e308) for the checks that follow to be about the model.
MAGNITUDE = (1e-60, 1e60)


def _check_limits(value: float, path: str, meta: Any) -> None:
    checks = (
        ("gt", lambda v, b: v > b, ">"),
        ("ge", lambda v, b: v >= b, ">="),
        ("lt", lambda v, b: v < b, "<"),
        ("le", lambda v, b: v <= b, "<="),
    )
    for key, ok, _sym in checks:
        if key in meta and not ok(value, meta[key]):
            bounds = [f"{s} {meta[k]:g}" for k, _, s in checks if k in meta]
            raise ScenarioError(path, value, "must be " + " and ".join(bounds))


