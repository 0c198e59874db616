"""The counter-based random generator of docs/model.md §9: every draw a pure function of
(seed, stream, two ids, the instant index), in integer arithmetic (numpy form; the engine's
Taichi form is `rng_ti`, checked against this one bit for bit in tests/test_rng.py).

A draw hashes its counter with SplitMix64's finaliser (Stafford's "mix13"), absorbing one
64-bit word at a time::

    h = mix(seed ⊕ C)  ;  h = mix(h ⊕ (w + γ · (r + 1)))  for the words w_r = stream, a, b, k, lane

(γ the golden-ratio increment of SplitMix64, all arithmetic modulo 2⁶⁴). The uniform is the
top 53 bits, ``(h >> 11 + ½) · 2⁻⁵³`` in (0, 1) — never 0 or 1, so a logarithm of it is
finite. A Gaussian is Box–Muller on lanes 0 and 1: ``√(−2 ln u₀) cos(2π u₁)``; its two
transcendental functions are evaluated by the C library (``math.log``, ``math.cos``), as the
engine's CPU kernels do, so both executors see the same bits.

Nothing is stored: a draw at a resumed run's instant is the draw the uninterrupted run made,
for any thread count and in either executor.
"""

from __future__ import annotations

import math

import numpy as np

#: SplitMix64's increment ⌊2⁶⁴/φ⌋ (the golden ratio).
GOLDEN = 0x9E3779B97F4A7C15
#: The finaliser's two multipliers (Stafford's mix13).
MIX1 = 0xBF58476D1CE4E5B9
MIX2 = 0x94D049BB133111EB
#: What a seed is XORed with before its first mix (so that seed 0 does not start at 0).
SEED_SALT = 0x5EED5EED5EED5EED
#: The streams, one per kind of draw (docs/model.md §9): its id is the second word hashed.
STREAMS = {"noise": 1, "loss": 2, "burst": 3, "phase": 4, "delay": 5}

_U64 = np.uint64


def _mix(z: np.ndarray) -> np.ndarray:
    """SplitMix64's finaliser on uint64 arrays (wrapping arithmetic)."""
    z = (z ^ (z >> _U64(30))) * _U64(MIX1)
    z = (z ^ (z >> _U64(27))) * _U64(MIX2)
    return z ^ (z >> _U64(31))


def _words(*words: np.ndarray | int) -> list[np.ndarray]:
    return [np.atleast_1d(np.asarray(w, dtype=np.int64)).astype(_U64) for w in words]


def seed_key(seed: int) -> int:
    """The run's key (a Python int < 2⁶⁴) from ``run.seed`` (any int ≥ 0, taken mod 2⁶⁴)."""
    return int(_mix(np.array([(int(seed) % 2**64) ^ SEED_SALT], dtype=_U64))[0])


def bits(key: int, stream: int, a, b, k, lane=0) -> np.ndarray:
    """The 64 hashed bits [broadcast shape] of the draw (stream, a, b, k, lane) under ``key``
    (`seed_key`); ``a``, ``b``, ``k``, ``lane`` int arrays or ints ≥ 0 (broadcast)."""
    with np.errstate(over="ignore"):
        words = _words(stream, a, b, k, lane)
        shape = np.broadcast_shapes(*(w.shape for w in words))
        h = np.full(shape, key, dtype=_U64)
        for r, w in enumerate(words):
            h = _mix(h ^ (w + _U64((GOLDEN * (r + 1)) % 2**64)))
    return h


def uniform(key: int, stream: int, a, b, k, lane=0) -> np.ndarray:
    """Uniform draws in (0, 1) [broadcast shape] (float64), as `bits`."""
    h = bits(key, stream, a, b, k, lane)
    return ((h >> _U64(11)).astype(np.float64) + 0.5) * 2.0**-53


def normal(key: int, stream: int, a, b, k) -> np.ndarray:
    """Standard Gaussian draws [broadcast shape] (float64): Box–Muller on lanes 0 and 1,
    with the C library's log and cos (`math`), as the engine's kernels."""
    u0 = uniform(key, stream, a, b, k, 0)
    u1 = uniform(key, stream, a, b, k, 1)
    flat = [math.sqrt(-2.0 * math.log(x)) * math.cos(2.0 * math.pi * y)
            for x, y in zip(u0.ravel().tolist(), u1.ravel().tolist(), strict=True)]
    return np.array(flat, dtype=np.float64).reshape(u0.shape)
