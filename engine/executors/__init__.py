"""The executors of one model, and the registry that names them.

`executor_class("taichi")` gives `TaichiExecutor` (importing Taichi only then), and
`executor_class("reference")` gives `ReferenceExecutor`. This registry is the only place
that maps a backend name to code; every other module asks it.
"""

from __future__ import annotations

import importlib

from ..errors import ScenarioError
from .base import Executor, RunStats

#: backend name → "module:class" of its executor (imported on first use).
EXECUTORS: dict[str, str] = {
    "taichi": "engine.executors.taichi.executor:TaichiExecutor",
    "reference": "engine.executors.reference:ReferenceExecutor",
}


def executor_class(name: str) -> type[Executor]:
    """The executor registered as ``name``; `ScenarioError` for an unknown name."""
    if name not in EXECUTORS:
        raise ScenarioError("backend", name, f"expected one of {', '.join(EXECUTORS)}")
    module, cls = EXECUTORS[name].split(":")
    return getattr(importlib.import_module(module), cls)


__all__ = ["EXECUTORS", "Executor", "RunStats", "executor_class"]
