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


def _shown(rows: tuple) -> list | str:
    """``rows`` as the scenario file writes them (nested lists), or their count past 8."""
    if len(rows) > 8:
        return f"<{len(rows)} rows>"
    return [list(r) if isinstance(r, tuple) else r for r in rows]


def _rectangular(rows: tuple, key: str, expected: str, dtype: type = float) -> np.ndarray:
    """``rows`` as an array; `ScenarioError` for rows of different lengths (numpy's own
    error names no key)."""
    try:
        return np.array(rows, dtype=dtype)
    except ValueError:
        lengths = sorted({len(r) if isinstance(r, tuple | list) else 1 for r in rows})
        raise ScenarioError(key, _shown(rows), f"{expected}, got rows of lengths "
                            f"{', '.join(map(str, lengths))}") from None


def shaped(rows: tuple, shape: tuple[int, ...], key: str, dtype: type = float) -> np.ndarray:
    """Array of ``rows`` that must have exactly ``shape``."""
    arr = _rectangular(rows, key, f"expected shape {list(shape)}", dtype)
    if arr.shape != shape:
        raise ScenarioError(key, _shown(rows), f"expected shape {list(shape)}, got "
                            f"{list(arr.shape)}")
    return arr


def cycled(sets: tuple, n: int, key: str) -> np.ndarray:
    """[n, k] array: the parameter sets repeated over the agents (agent i gets i mod len)."""
    if not sets:
        raise ScenarioError(key, [], "expected at least one parameter set")
    base = _rectangular(sets, key, "expected parameter sets of one length")
    return base[np.arange(n) % base.shape[0]]
