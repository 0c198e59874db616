"""The engine's named kernel data: tables, codes, and the arrays they describe."""

from __future__ import annotations

import numpy as np
import pytest

from engine.executors.taichi import params as P
from engine.executors.taichi.executor import TaichiExecutor
from engine.executors.taichi.layout import nbytes, scalar_params
from engine.frames import Frame

from .conftest import paper_problem


def test_tables_pack_and_unpack_through_the_same_names():
    t = P.Table("a", ("b", 3), "c")
    assert (t.a, t.b, t.c, t.size) == (0, 1, 4, 5)
    row = t.pack({"a": 1.0, "b": [2.0, 3.0, 4.0], "c": 5.0})
    np.testing.assert_array_equal(row, [1, 2, 3, 4, 5])
    back = t.unpack(np.stack([row, row + 10]))
    np.testing.assert_array_equal(back["b"], [[2, 3, 4], [12, 13, 14]])
    with pytest.raises(KeyError):
        t.pack({"a": 1.0, "b": [2.0, 3.0, 4.0]})
    with pytest.raises(ValueError):
        P.Table("a", "a")


def test_every_table_is_contiguous_and_the_record_names_frame_fields():
    record = P.agent_record(3, 4)
    assert record.widths["phi"] == 3 and record.widths["xhat"] == 12 and record.widths["tau"] == 4
    for table in (P.REAL, P.INT, P.TIME, record, P.EDGE_RECORD, P.STATUS):
        offsets = [getattr(table, n) for n in table.names]
        widths = [table.widths[n] for n in table.names]
        assert offsets == list(np.cumsum([0, *widths[:-1]])) and table.size == sum(widths)
    fields = set(Frame.__dataclass_fields__)
    assert set(record.names) | set(P.EDGE_RECORD.names) <= fields


def test_codes_and_scalars_of_a_problem():
    assert P.FORM.of("finite_time") == P.FORM.finite_time == 1
    assert [P.sig_kind(a) for a in (1.0, 0.75, 0.5, 0.6)] == [
        P.SIG.linear, P.SIG.three_quarter, P.SIG.half, P.SIG.general]
    prob = paper_problem({"observer.beta": 1.0, "disturbance.model": "step"})
    reals, ints = scalar_params(prob)
    assert reals[P.REAL.newton_tol] == 4 * np.finfo(np.float64).eps and reals[P.REAL.k] == 5.0
    assert reals[P.REAL.alpha3] == 10.0 and reals[P.REAL.d_amp] == 0.5
    assert ints[P.INT.sig_kind] == P.SIG.linear and ints[P.INT.d_model] == P.DISTURBANCE.step
    status = P.status_init()
    assert status[P.STATUS.flags] == 0 and status[P.STATUS.step] == -1
    assert status[P.STATUS.edge] == P.NO_CULPRIT


def test_nbytes_counts_every_allocated_array():
    prob = paper_problem(t_end=0.01, sample_dt=0.01)
    arrays = TaichiExecutor(prob).arrays
    total = 0
    for name in arrays.__dataclass_fields__:
        a = getattr(arrays, name).to_numpy()
        total += a.nbytes
    assert total == nbytes(prob.dims, prob.l, prob.arms.plant.params, "f64")
