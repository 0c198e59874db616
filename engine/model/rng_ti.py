"""The counter-based generator's Taichi form (the engine's), beside its numpy form `rng`:
the same words hashed by the same finaliser in u64 arithmetic, the same uniform and the same
Box–Muller (`rng` documents the construction; tests/test_rng.py checks the two bit for bit).
"""

import taichi as ti

from .rng import GOLDEN, MIX1, MIX2


@ti.func
def _mix(z):
    z = (z ^ (z >> 30)) * ti.u64(MIX1)
    z = (z ^ (z >> 27)) * ti.u64(MIX2)
    return z ^ (z >> 31)


@ti.func
def bits(key, stream, a, b, k, lane):
    """The 64 hashed bits of the draw (stream, a, b, k, lane) under the run's ``key`` (u64;
    the ids any ints ≥ 0)."""
    h = ti.cast(key, ti.u64)
    words = ti.Vector([stream, a, b, k, lane], ti.u64)
    for r in ti.static(range(5)):
        h = _mix(h ^ (words[r] + ti.u64((GOLDEN * (r + 1)) % 2**64)))
    return h


@ti.func
def uniform(key, stream, a, b, k, lane):
    """A uniform draw in (0, 1) (float64), as `bits`."""
    h = bits(key, stream, a, b, k, lane)
    return (ti.cast(h >> 11, ti.f64) + 0.5) * (2.0**-53)


@ti.func
def normal(key, stream, a, b, k):
    """A standard Gaussian draw: Box–Muller on lanes 0 and 1 (float64)."""
    u0 = uniform(key, stream, a, b, k, 0)
    u1 = uniform(key, stream, a, b, k, 1)
    return ti.sqrt(-2.0 * ti.log(u0)) * ti.cos(2.0 * 3.141592653589793 * u1)
