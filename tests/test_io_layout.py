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
