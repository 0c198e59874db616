"""Scenarios by name or path: the built-ins shipped as package data, users' TOML files,
and ``--set section.key=value`` overrides. Agent and edge indices are 0-based."""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from ..errors import ScenarioError
from .schema import Scenario
from .validation import scenario_from_dict, set_dotted

#: The package folder that holds the built-in scenarios (``<name>.toml``).
_BUILTIN = resources.files("engine.config") / "scenarios"


def builtin_names() -> list[str]:
    """Names of the scenarios shipped as package data."""
    root = _BUILTIN
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def load_scenario(name_or_path: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """Load a built-in scenario by name, or a TOML file by path, with overrides.

    Parameters
    ----------
    name_or_path : str or Path
        A built-in name (``ppc-swarm scenario list``) or the path of a TOML file
        (``ppc-swarm scenario new`` writes one with every key documented).
    overrides : dict, optional
        ``"section.key"`` → value (already parsed), applied before validation, so an
        override is checked like a key in the file.

    Returns
    -------
    Scenario
        The frozen, validated scenario.

    Raises
    ------
    ScenarioError
        Names the key, its value and what was expected (an unknown key, a value out of
        range, a file that is not TOML).

    Examples
    --------
    >>> from engine import load_scenario
    >>> sc = load_scenario("sheet", {"graph.n": 10000, "run.t_end": 1.0})
    >>> sc.graph.n, sc.run.t_end
    (10000, 1.0)
    """
    text, source = _read_source(name_or_path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(str(source), "<file>", f"is not valid TOML: {exc}") from None
    if not data:
        raise ScenarioError(str(source), "<file>", "holds no keys: a scenario needs at least "
                            "[graph] (see `ppc-swarm scenario show paper`)")
    for dotted, value in (overrides or {}).items():
        set_dotted(data, dotted, value)
    return scenario_from_dict(data)


def _read_source(name_or_path: str | Path) -> tuple[str, str]:
    path = Path(name_or_path)
    if str(name_or_path) in builtin_names() and not path.suffix:
        res = _BUILTIN / f"{name_or_path}.toml"
        return res.read_text(encoding="utf-8"), f"scenario {name_or_path!s}"
    if path.is_file():
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise ScenarioError("scenario", str(path), f"cannot be read ({exc.strerror})"
                                ) from None
        try:
            return raw.decode("utf-8"), str(path)
        except UnicodeDecodeError as exc:
            raise ScenarioError("scenario", str(path),
                                f"is not a UTF-8 text (TOML) file (byte 0x{raw[exc.start]:02x} "
                                f"at offset {exc.start})") from None
    if path.exists():
        raise ScenarioError("scenario", str(path), "is not a file (a TOML scenario expected)")
    raise ScenarioError(
        "scenario",
        str(name_or_path),
        f"is neither a built-in scenario ({', '.join(builtin_names())}) nor a TOML file",
    )


def parse_override(text: str) -> tuple[str, Any]:
    """Parse one ``--set section.key=value``; the value is TOML, else a bare string."""
    if "=" not in text:
        raise ScenarioError("--set", text, "expected section.key=value")
    key, raw = (part.strip() for part in text.split("=", 1))
    if not key:
        raise ScenarioError("--set", text, "expected section.key=value")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


