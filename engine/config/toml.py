"""TOML text of plain values and of a whole scenario (the inverse of loading it)."""

from __future__ import annotations

import json
from dataclasses import asdict, fields, is_dataclass
from typing import Any


def dump_toml(scenario: Any) -> str:
    """Resolved TOML text of a `Scenario` (every key, defaults included).

    Top-level strings first, then one table per section in declaration order; an unset
    optional key (for example ``observer.bandwidth``) is left out, so that loading the
    text gives the same scenario back.
    """
    data = asdict(scenario)
    top = [f.name for f in fields(scenario) if not is_dataclass(getattr(scenario, f.name))]
    lines = [f"{key} = {toml_value(data[key])}" for key in top]
    for f in fields(scenario):
        if f.name in top:
            continue
        lines += ["", f"[{f.name}]"]
        for key, value in data[f.name].items():
            if value is not None:
                lines.append(f"{key} = {toml_value(value)}")
    return "\n".join(lines) + "\n"


def toml_value(value: Any) -> str:
    """One TOML value: string, bool, int, float or (nested) list of those."""
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} as TOML")
