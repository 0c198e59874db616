"""Scenario values as numpy arrays, checked against the shapes ``graph.n`` implies.

Each helper raises `ScenarioError` naming the key when a list has the wrong length or
shape; they are the cross-field checks of `engine.problem` and `engine.graph.resolve`.
"""

from __future__ import annotations

import numpy as np

from ..errors import ScenarioError


def per_agent(value: float | tuple[float, ...], n: int, key: str) -> np.ndarray:
    """[n] array of a per-agent key given as a scalar or a list of n."""
    if isinstance(value, tuple):
        if len(value) != n:
            raise ScenarioError(key, list(value), f"expected a number or a list of n = {n}")
        return np.array(value, dtype=float)
    return np.full(n, float(value))


def shaped(rows: tuple, shape: tuple[int, ...], key: str, dtype: type = float) -> np.ndarray:
    """Array of ``rows`` that must have exactly ``shape``."""
    arr = np.array(rows, dtype=dtype)
    if arr.shape != shape:
        raise ScenarioError(key, list(rows) if len(rows) <= 8 else f"<{len(rows)} rows>",
                            f"expected shape {list(shape)}, got {list(arr.shape)}")
    return arr


def cycled(sets: tuple, n: int, key: str) -> np.ndarray:
    """[n, k] array: the parameter sets repeated over the agents (agent i gets i mod len)."""
    if not sets:
        raise ScenarioError(key, [], "expected at least one parameter set")
    base = np.array(sets, dtype=float)
    return base[np.arange(n) % base.shape[0]]
