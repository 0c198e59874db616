"""Run-file building blocks: chunk shapes, recorded ids, lookup3, the format version."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from engine.errors import RunFileError
from engine.io.h5clear import lookup3
from engine.io.layout import FORMAT_VERSION, chunk, recorded_ids
from engine.io.reader import open_run
from engine.runner import simulate

from .conftest import paper_problem


def test_lookup3_matches_bob_jenkins_test_vectors():
    # lookup3.c's driver5(): hashlittle of these strings with initval 0 and 1
    assert lookup3(b"", 0) == 0xDEADBEEF
    assert lookup3(b"", 0xDEADBEEF) == 0xBD5B7DDE
    assert lookup3(b"Four score and seven years ago", 0) == 0x17770551
    assert lookup3(b"Four score and seven years ago", 1) == 0xCD628161


@pytest.mark.parametrize("item", [(), (4, 2), (4, 3, 2), (5,), (10**5, 2), (10**6, 3, 2),
                                  (123_457, 2)])
def test_chunks_stay_between_10_kib_and_1_mib_with_equal_slabs(item):
    c = chunk(item)
    nbytes = int(np.prod(c)) * 8
    per_frame = int(np.prod(item)) * 8 if item else 8
    assert len(c) == len(item) + 1
    if per_frame >= 256 * 1024:  # one frame split into equal slabs of agents
        assert c[0] == 1 and c[2:] == item[1:]
        slabs = -(-item[0] // c[1])
        assert slabs * c[1] - item[0] < slabs  # the last slab is short by < one row per slab
        assert 10 * 1024 <= nbytes <= 2**20
    else:  # whole frames along time
        assert c[1:] == item and c[0] >= 1
        assert nbytes <= 2**20


def test_recorded_ids_are_seeded_sorted_and_bounded():
    assert recorded_ids("all", 5, 0, 11).tolist() == [0, 1, 2, 3, 4]
    assert recorded_ids("none", 5, 0, 11).size == 0
    a, b = recorded_ids(3, 100, 7, 11), recorded_ids(3, 100, 7, 11)
    assert a.tolist() == b.tolist() == sorted(a.tolist()) and a.size == 3
    assert recorded_ids(3, 100, 7, 12).tolist() != a.tolist()  # salt: agents vs edges
    assert recorded_ids(500, 100, 7, 11).size == 100


def test_format_version_is_written_and_a_newer_one_refused(tmp_path):
    path = tmp_path / "run.h5"
    simulate(paper_problem(t_end=0.02, sample_dt=0.01), backend="taichi", out=path)
    with open_run(path) as run:
        assert run.format_version == FORMAT_VERSION
    with h5py.File(path, "r+") as f:
        f["parameters"].attrs["format_version"] = FORMAT_VERSION + 1
    with pytest.raises(RunFileError, match="newer than this"):
        open_run(path)


def test_a_slot_of_the_fixed_layout_takes_named_metrics_and_a_damaged_slot_is_named(
        tmp_path):
    """`checkpoint.write` into a slot of format 2's fixed layout (no ``metrics`` group)
    creates the named one, which `read` then returns (it once raised KeyError at a resumed
    run's first checkpoint); `check_slots` passes such a slot and names a damaged one."""
    from engine.io import checkpoint

    shapes = {"phi": (4, 2), "q": (4, 2), "dq": (4, 2), "xh1": (4, 2), "xh2": (4, 2),
              "xh3": (4, 2)}
    metrics_shapes = {"generator_margin": (), "last_bad_obs": (3, 4)}
    path = tmp_path / "slots.h5"
    with h5py.File(path, "w") as f:
        checkpoint.create_slots(f, shapes, metrics_shapes)
        checkpoint.check_slots(f, shapes, metrics_shapes)
        for slot in ("0", "1"):  # as a file of the fixed layout has them
            del f[f"checkpoint/{slot}/metrics"]
            f[f"checkpoint/{slot}/metrics_scalars"] = np.zeros(64)
            f[f"checkpoint/{slot}/last_bad_obs"] = np.zeros((3, 4))
        checkpoint.check_slots(f, shapes, metrics_shapes)
        state = {name: np.full(shape, 0.5) for name, shape in shapes.items()}
        named = {"generator_margin": np.float64(0.25), "last_bad_obs": np.ones((3, 4))}
        checkpoint.write(f, 10, 2, 0.01, state, named)
        point = checkpoint.read(f)
        assert point["metrics"]["generator_margin"] == 0.25 and point["step"] == 10
        assert np.array_equal(point["metrics"]["last_bad_obs"], np.ones((3, 4)))
        del f["checkpoint/1/q"]
        f["checkpoint/1/q"] = np.bytes_("?")
        shaped = r"/checkpoint/1/q is missing or not numbers shaped \[4, 2\]"
        with pytest.raises(ValueError, match=shaped):
            checkpoint.check_slots(f, shapes, metrics_shapes)
        f["checkpoint/1/metrics"] = np.zeros(3)  # slot 1 is still of the fixed layout
        with pytest.raises(ValueError, match="/checkpoint/1 is missing or its metrics is"):
            checkpoint.check_slots(f, shapes, metrics_shapes)
