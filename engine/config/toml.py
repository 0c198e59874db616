"""TOML text of plain values and of a whole scenario (the inverse of loading it)."""

from __future__ import annotations

import json
import textwrap
import typing
from dataclasses import asdict, fields, is_dataclass
from typing import Any


def dump_toml(scenario: Any, documented: bool = False) -> str:
    """Resolved TOML text of a `Scenario` (every key, defaults included).

    Top-level strings first, then one table per section in declaration order; an unset
    optional key (for example ``observer.bandwidth``) is left out, so that loading the
    text gives the same scenario back. ``documented``: each section and key is preceded by
    its documentation as a comment (the schema's docstrings and ``doc`` metadata, with the
    allowed range), and an unset optional key appears as a comment, for a file a user edits
    (``ppc-swarm scenario new``).
    """
    data = asdict(scenario)
    top = [f.name for f in fields(scenario) if not is_dataclass(getattr(scenario, f.name))]
    lines = [f"{key} = {toml_value(data[key])}" for key in top]
    for f in fields(scenario):
        if f.name in top:
            continue
        section = getattr(scenario, f.name)
        lines += [""]
        if documented:
            lines += _comment(" ".join((type(section).__doc__ or "").split()))
        lines += [f"[{f.name}]"]
        hints = typing.get_type_hints(type(section))
        for key_field in fields(section):
            key, value = key_field.name, data[f.name][key_field.name]
            if documented:
                lines += _comment(_describe(key_field, hints[key]))
            if value is not None:
                lines.append(f"{key} = {toml_value(value)}")
            elif documented:
                lines.append(f"# {key} = (unset)")
    return "\n".join(lines) + "\n"


_LIMITS = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}


def _describe(f: Any, hint: Any) -> str:
    """A key's documentation line: its ``doc``, its numeric limits or its choices."""
    limits = [f"{_LIMITS[k]} {v:g}" for k, v in f.metadata.items() if k in _LIMITS]
    if typing.get_origin(hint) is typing.Literal:
        limits.append("one of " + ", ".join(json.dumps(v) for v in typing.get_args(hint)))
    doc = f.metadata.get("doc", "")
    return doc + (f" ({'; '.join(limits)})" if limits else "")


def _comment(text: str, width: int = 92) -> list[str]:
    """``text`` as ``# `` comment lines of at most ``width`` characters (none if empty)."""
    return [f"# {line}" for line in textwrap.wrap(text, width - 2)] if text else []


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
