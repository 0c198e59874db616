"""``ppc-swarm export --to h5md --chunks agent``: the whole run file, re-chunked for
per-agent reads, with every value, attribute, hard link and object reference kept."""

from __future__ import annotations

import h5py
import numpy as np

from engine.io.export import agent_chunks
from engine.io.reader import open_run
from engine.runner import simulate

from .conftest import paper_problem, run_cli


def test_rechunked_export_is_the_same_file_chunked_by_agent(tmp_path):
    src, dst = tmp_path / "run.h5", tmp_path / "by_agent.h5"
    simulate(paper_problem({"record.checkpoint_every": 0.5}, t_end=1.0, sample_dt=0.01),
             "taichi", out=src)
    proc = run_cli("export", str(src), "--to", "h5md", "--chunks", "agent", str(dst),
                   check=True)
    assert str(dst) in proc.stdout
    with open_run(src) as a, open_run(dst) as b:
        assert a.elements() == b.elements() and a.status == b.status == "complete"
        for el in a.elements():
            np.testing.assert_array_equal(a.value(el)[()], b.value(el)[()], err_msg=el)
        assert dict(a.attrs) == dict(b.attrs)
        assert b.verify() > 0
    with h5py.File(src, "r") as f, h5py.File(dst, "r") as g:
        value = g["particles/arms/joint_angle/value"]
        assert value.chunks == (101, 4, 2)  # one chunk holds each agent's whole series
        assert g["observables/edges/distance/value"].chunks == (101, 5)
        # a hard link stays one object; the particles group reference points into the copy
        assert g["observables/edges/lower_bound/step"].id == g["observables/edges/distance/step"].id
        ref = g["connectivity/edges"].attrs["particles_group"]
        assert g[ref].name == "/particles/virtual"
        unit = g["particles/arms/joint_angle/value"].attrs["unit"]
        assert unit == f["particles/arms/joint_angle/value"].attrs["unit"] == b"rad"
    again = run_cli("export", str(src), "--to", "h5md", str(dst))
    assert again.returncode == 2 and "--overwrite" in again.stderr


def test_agent_chunks_hold_about_a_mebibyte():
    assert agent_chunks((101, 4, 2), 8) == (101, 4, 2)
    t, m, k = agent_chunks((2001, 10**6, 2), 8)
    assert (t, k) == (2001, 2) and t * m * k * 8 <= 2**20 and m >= 32
    assert agent_chunks((10**7, 3, 2), 8)[:2] == (65536, 1)
