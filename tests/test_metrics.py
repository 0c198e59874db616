"""The metrics accumulator: a checkpointed state restores bit for bit; settling rules."""

from __future__ import annotations

import numpy as np
import pytest

from engine.metrics import (
    MetricsAccumulator,
    describe_settle,
    settle_time,
    settle_times,
)

from .conftest import cached_run, paper_problem


def test_state_and_restore_continue_exactly_like_an_uninterrupted_run():
    res = cached_run("leader-fteso", "taichi")
    frames = res.frames
    prob = paper_problem()
    whole = MetricsAccumulator(prob)
    for f in frames:
        whole.add(f)
    cut = len(frames) // 3
    first = MetricsAccumulator(prob)
    for f in frames[:cut]:
        first.add(f)
    state = {k: v.copy() for k, v in first.state().items()}
    resumed = MetricsAccumulator(prob)
    resumed.restore(state, np.array([f.time for f in frames[:cut]]))
    for f in frames[cut:]:
        resumed.add(f)
    a, b = whole.result().as_dict(), resumed.result().as_dict()
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(np.asarray(a[key], float), np.asarray(b[key], float),
                                      err_msg=key)


def _fixed_layout(state: dict[str, np.ndarray], later: bool) -> dict[str, np.ndarray]:
    """``state`` as a checkpoint of format 2 held it: the scalars in their fixed order in
    64 places padded with NaN (without the later fields in the oldest files)."""
    from engine import metrics

    names = [*metrics._STATE_FIELDS, "last_bad_form", "last_bad_track"]
    if later:
        names += [*metrics._LATER_FIELDS, "last_bad_est"]
    flat = np.concatenate([np.asarray(state[name], float).ravel() for name in names])
    scalars = np.full(64, np.nan)
    scalars[: flat.size] = flat
    return {"scalars": scalars, "last_bad_obs": state["last_bad_obs"]}


def test_a_checkpoint_of_the_fixed_layout_restores_as_the_named_one():
    """Files of format 2 keep resuming: their fixed layout decodes to the same state by
    name; without the later fields those restart from the checkpoint."""
    frames = cached_run("leader-fteso", "taichi").frames
    prob = paper_problem()
    acc = MetricsAccumulator(prob)
    for f in frames[:50]:
        acc.add(f)
    named = acc.state()
    times = np.array([f.time for f in frames[:50]])
    restored = MetricsAccumulator(prob)
    restored.restore(_fixed_layout(named, later=True), times)
    for key, value in named.items():
        np.testing.assert_array_equal(restored.state()[key], value, err_msg=key)
    oldest = MetricsAccumulator(prob)
    oldest.restore(_fixed_layout(named, later=False), times)
    assert oldest.m.true_tracking_margin == np.inf
    assert oldest._last_bad_est == times[-1]
    assert oldest.m.tracking_margin == acc.m.tracking_margin


def test_a_checkpoint_stores_the_accumulator_by_name(tmp_path):
    import h5py

    from engine.io import checkpoint
    from engine.metrics import state_shapes

    prob = paper_problem()
    acc = MetricsAccumulator(prob)
    for f in cached_run("leader-fteso", "taichi").frames[:20]:
        acc.add(f)
    named = {name: a for name, a in prob.initial.named().items()}
    with h5py.File(tmp_path / "c.h5", "w") as f:
        checkpoint.create_slots(f, {k: a.shape for k, a in named.items()},
                                state_shapes(prob.n))
        checkpoint.write(f, 7, 20, 0.5, named, acc.state())
        point = checkpoint.read(f)
        assert sorted(f["checkpoint/0/metrics"]) == sorted(state_shapes(prob.n))
    assert point["metrics"].keys() == acc.state().keys()
    for key, value in acc.state().items():
        np.testing.assert_array_equal(point["metrics"][key], value, err_msg=key)


def test_settling_rules():
    times = np.array([0.0, 1.0, 2.0, 3.0])
    np.testing.assert_array_equal(settle_times(np.array([-np.inf, 1.0, 3.0]), times),
                                  [0.0, 2.0, np.nan])  # never above, after 1 s, at the end
    assert settle_time(times, np.array([5.0, 0.5, 0.1, 0.1]), 1.0) == 1.0
    assert settle_time(times, np.array([0.1, 0.1, np.nan, 0.1]), 1.0) == 3.0  # NaN is not below
    assert np.isnan(settle_time(times, np.array([0.1, 0.1, 0.1, 2.0]), 1.0))
    assert describe_settle(np.array([0.5, 1.25])) == "1.25 s"
    assert describe_settle(np.array([0.5, np.nan])) == "never (1 of 2 agents)"


def test_pair_clearance_of_a_batch_is_each_frames():
    """The clearance vectorised over a batch of frames (n ≤ PAIRS_BATCHED) finds what the
    per-frame search finds, pair and value, and so does the per-frame path above it."""
    from engine import metrics

    acc = MetricsAccumulator(paper_problem())
    rng = np.random.default_rng(5)
    for n in (4, metrics.PAIRS_BATCHED + 4):
        acc._r_i = rng.uniform(0.1, 0.3, n)
        phi = rng.uniform(-3.0, 3.0, size=(7, n, 2))
        clear, i, j = acc._pair_clearances(phi)
        for b in range(7):
            c, ii, jj = acc._pair_clearance(phi[b])
            assert (clear[b], i[b], j[b]) == (c, ii, jj)
            assert ii < jj


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("equal", [True, False])
def test_pair_clearance_by_the_tree_is_the_all_pairs_minimum(d, equal):
    """Above 512 agents the clearance comes from a k-d tree: the all-pairs minimum of
    ‖φ_i − φ_j‖ − (r_i + r_j), value and pair, also where the radii differ. There the nearest
    neighbour need not be the pair with the least clearance: A and C (r = 1, 1 m apart)
    each have a small agent nearer (B, D: r = 0, 0.4 m away)."""
    acc = MetricsAccumulator(paper_problem())
    rng = np.random.default_rng(11 + d)
    n = 900
    for trial in range(3):
        phi = rng.uniform(0.0, 10.0, size=(n, d))
        r = np.full(n, 0.05)
        if not equal:
            r[:4] = (1.0, 0.0, 1.0, 0.0)  # A, B, C, D on a line far from the others
            phi[:4] = 0.0
            phi[:4, 0] = 20.0 + np.array([0.0, 0.4, 1.0, 1.4])
        acc._r_i = r
        diff = phi[:, None, :] - phi[None, :, :]
        gap = np.sqrt((diff**2).sum(-1)) - (r[:, None] + r[None, :])
        gap[np.arange(n), np.arange(n)] = np.inf
        k = int(np.argmin(gap))
        c, i, j = acc._pair_clearance(phi)
        assert c == pytest.approx(gap.flat[k], abs=1e-12), trial
        assert (i, j) == tuple(sorted((k // n, k % n))), trial
        if not equal:
            assert (i, j) == (0, 2) and c == pytest.approx(-1.0)


def test_batches_account_like_single_frames():
    """Frames added in batches of any size give the metrics and summaries of one at a time."""
    frames = cached_run("leader-fteso", "taichi").frames
    prob = paper_problem()
    one, many = MetricsAccumulator(prob), MetricsAccumulator(prob)
    singles = [one.add(f) for f in frames]
    batched = [s for k in range(0, len(frames), 7) for s in many.add_batch(frames[k:k + 7])]
    a, b = one.result().as_dict(), many.result().as_dict()
    for key in a:
        np.testing.assert_array_equal(np.asarray(a[key], float), np.asarray(b[key], float),
                                      err_msg=key)
    for x, y in zip(singles, batched, strict=True):
        for key in x:
            np.testing.assert_array_equal(x[key], y[key], err_msg=key)
