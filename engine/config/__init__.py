"""Scenarios: the schema (frozen dataclasses), validation, TOML loading and writing, the
built-in scenarios (``scenarios/*.toml``) and ``--set`` overrides."""

from .loading import builtin_names, load_scenario, parse_override
from .schema import SECTIONS, Scenario
from .validation import scenario_from_dict, with_overrides

__all__ = ["SECTIONS", "Scenario", "builtin_names", "load_scenario", "parse_override",
           "scenario_from_dict", "with_overrides"]
