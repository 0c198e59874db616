"""The counter-based generator (docs/model.md §9.1): its numpy and Taichi forms agree bit for
bit on every draw, and its draws look like the distributions they claim to be."""

import numpy as np
import pytest
import scipy.stats as st
from hypothesis import given, settings
from hypothesis import strategies as hs

from engine.model import rng
from engine.taichi_runtime import ensure_runtime

I32 = 2**31 - 1


@pytest.fixture(scope="module")
def taichi_draws():
    """The Taichi form's bits, uniform (lane 1) and Gaussian for arrays of ids."""
    ensure_runtime("f64", 0)
    import taichi as ti

    from engine.model import rng_ti

    @ti.kernel
    def draw(key: ti.u64, stream: ti.i32, a: ti.types.ndarray(), b: ti.types.ndarray(),
             k: ti.types.ndarray(), h: ti.types.ndarray(dtype=ti.u64),
             u: ti.types.ndarray(dtype=ti.f64), z: ti.types.ndarray(dtype=ti.f64)):
        for c in range(a.shape[0]):
            h[c] = rng_ti.bits(key, stream, a[c], b[c], k[c], 0)
            u[c] = rng_ti.uniform(key, stream, a[c], b[c], k[c], 1)
            z[c] = rng_ti.normal(key, stream, a[c], b[c], k[c])

    def run(key: int, stream: int, a, b, k):
        a, b, k = (np.ascontiguousarray(x, dtype=np.int32) for x in (a, b, k))
        out = np.zeros(len(a), np.uint64), np.zeros(len(a)), np.zeros(len(a))
        draw(key, stream, a, b, k, *out)
        return out

    return run


def _numpy(key, stream, a, b, k):
    return (rng.bits(key, stream, a, b, k, 0), rng.uniform(key, stream, a, b, k, 1),
            rng.normal(key, stream, a, b, k))


@pytest.mark.parametrize("seed", [0, 1, 2**32 + 7, 2**63, 2**64 - 1])
def test_taichi_and_numpy_forms_agree_bit_for_bit(taichi_draws, seed):
    """50 000 draws over the whole range of ids and instants, per seed (Gaussians too)."""
    r = np.random.default_rng(seed % 2**32)
    a, b, k = (r.integers(0, I32, 50_000) for _ in range(3))
    a[:3], b[:3], k[:3] = [0, I32, 0], [0, 0, I32], [0, I32, I32]  # the corners
    key = rng.seed_key(seed)
    for stream in rng.STREAMS.values():
        got = taichi_draws(key, stream, a, b, k)
        want = _numpy(key, stream, a, b, k)
        for g, w in zip(got, want, strict=True):
            np.testing.assert_array_equal(g, w)


@settings(max_examples=25, deadline=None)
@given(seed=hs.integers(0, 2**64 - 1), stream=hs.sampled_from(sorted(rng.STREAMS.values())),
       ids=hs.lists(hs.tuples(hs.integers(0, I32), hs.integers(0, I32), hs.integers(0, I32)),
                    min_size=1, max_size=20))
def test_generated_draws_agree_bit_for_bit(taichi_draws, seed, stream, ids):
    a, b, k = (np.array(c) for c in zip(*ids, strict=True))
    key = rng.seed_key(seed)
    for g, w in zip(taichi_draws(key, stream, a, b, k), _numpy(key, stream, a, b, k),
                    strict=True):
        np.testing.assert_array_equal(g, w)


def test_a_draw_is_a_pure_function_of_its_counter():
    """The same (seed, stream, ids, instant) gives the same bits in any order or batch;
    changing any one word changes them."""
    key = rng.seed_key(3)
    a, b, k = np.arange(100), np.arange(100) % 7, np.arange(100) // 3
    whole = rng.bits(key, 1, a, b, k)
    perm = np.random.default_rng(0).permutation(100)
    np.testing.assert_array_equal(rng.bits(key, 1, a[perm], b[perm], k[perm]), whole[perm])
    np.testing.assert_array_equal(rng.bits(key, 1, a[5], b[5], k[5]), whole[5:6])
    for changed in (rng.bits(rng.seed_key(4), 1, a, b, k), rng.bits(key, 2, a, b, k),
                    rng.bits(key, 1, a + 1, b, k), rng.bits(key, 1, a, b + 1, k),
                    rng.bits(key, 1, a, b, k + 1), rng.bits(key, 1, a, b, k, 1)):
        assert not np.any(changed == whole)


def test_uniforms_are_uniform_and_independent_of_their_neighbours():
    """χ² over 64 bins, a KS test, and no correlation between consecutive instants, agents
    or lanes (the counter's neighbours)."""
    key = rng.seed_key(11)
    k = np.arange(200_000)
    u = rng.uniform(key, 1, 5, 0, k)
    assert u.min() > 0.0 and u.max() < 1.0
    counts = np.bincount((u * 64).astype(int), minlength=64)
    assert st.chisquare(counts).pvalue > 1e-4
    assert st.kstest(u, "uniform").pvalue > 1e-4
    neighbours = (rng.uniform(key, 1, 5, 0, k + 1), rng.uniform(key, 1, 6, 0, k),
                  rng.uniform(key, 1, 5, 1, k), rng.uniform(key, 1, 5, 0, k, 1))
    for v in neighbours:
        assert abs(np.corrcoef(u, v)[0, 1]) < 5.0 / np.sqrt(len(k))


def test_gaussians_are_standard_normal():
    z = rng.normal(rng.seed_key(5), 1, np.arange(400)[:, None], np.arange(2)[None, :], 17)
    z = np.concatenate([z.ravel(), rng.normal(rng.seed_key(5), 1, 0, 0, np.arange(100_000))])
    assert abs(z.mean()) < 5.0 / np.sqrt(z.size)
    assert abs(z.std() - 1.0) < 0.01
    assert st.kstest(z, "norm").pvalue > 1e-4
