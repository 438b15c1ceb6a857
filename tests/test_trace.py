"""The one trace recorder: column names and layout, rows from a Sample and an estimator."""

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_array_equal

from hydrolog.io.log import Log, LogMeta
from hydrolog.step import Sample
from hydrolog.trace import ESTIMATE_BLOCKS, TraceRecorder, block_columns, trace_log


class _Est:
    m_hat, ci95, excitation, events = 2.5, (2.0, 3.0), 0.7, []
    theta_hat = np.arange(3.0)


def test_columns_follow_the_blocks_in_order():
    rec = TraceRecorder(("t", "q", "ucmd", *ESTIMATE_BLOCKS), 2, ("m_t", "m1", "Fc1"), capacity=3)
    assert rec.columns == ["t", "q1", "q2", "ucmd1", "ucmd2", "m_hat", "m_lo", "m_hi",
                           "theta_m_t", "theta_m1", "theta_Fc1", "excitation"]
    assert block_columns("usent", 3) == ["usent1", "usent2", "usent3"]
    with pytest.raises(ValueError, match="unknown trace block"):
        block_columns("speed", 2)


def test_rows_from_a_sample_and_an_estimator():
    rec = TraceRecorder(("t", "q", "pa", "pb", "ps", "qref", *ESTIMATE_BLOCKS), 2, ("a", "b", "c"), capacity=2)
    s = Sample(t=0.5, q=np.array([1.0, 2.0]), pa=np.array([3.0, 4.0]), pb=np.array([5.0, 6.0]),
               qref=np.array([7.0, 8.0]), ps=None)
    rec.put_sample(rec.row(1), s)
    rec.put_estimate(rec.row(1), _Est())
    f = rec.frame()
    assert f["t"].tolist()[1] == 0.5 and np.isnan(f["t"].iloc[0])  # untouched cells stay NaN
    assert np.isnan(f["ps"].iloc[1])  # no supply pressure in the sample: left empty
    assert_array_equal(rec.block("qref")[1], [7.0, 8.0])
    assert (f["m_lo"].iloc[1], f["m_hi"].iloc[1], f["excitation"].iloc[1]) == (2.0, 3.0, 0.7)
    assert_array_equal(rec.block("theta")[1], [0.0, 1.0, 2.0])


def test_growing_recorder_keeps_every_row_across_chunks():
    rec = TraceRecorder(("t", "u"), 1, chunk=3)
    for k in range(7):
        rec.put(rec.new_row(), "t", k)
    rec.put(rec.last_row(), "u", 9.0)
    assert len(rec) == 7
    assert_array_equal(rec.block("t"), np.arange(7.0))
    assert np.isnan(rec.block("u")[:6]).all() and rec.block("u")[6] == 9.0
    with pytest.raises(ValueError, match="fixed capacity"):
        TraceRecorder(("t",), 1, capacity=2).new_row()


def test_trace_log_replaces_columns_of_the_same_name_and_keeps_the_others():
    log = Log(pd.DataFrame({"t": [0.0, 0.1], "q1": [1.0, 2.0], "m_hat": [9.0, 9.0]}), LogMeta(extra={"a": 1}))
    tr = trace_log(log, {"m_hat": np.array([1.0, 2.0]), "ucmd1": np.array([3.0, 4.0])}, {"kind": "trace"})
    assert list(tr.frame.columns) == ["t", "q1", "m_hat", "ucmd1"]
    assert tr.frame["m_hat"].tolist() == [1.0, 2.0]
    assert tr.meta.extra == {"a": 1, "kind": "trace"}
