"""Time alignment: exact copies, bounded interpolation, and every irregularity reported."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hydrolog.io.align import Stream, assemble, clean_stream, onto_clock


def reference_onto_clock(ts, vs, tr, max_gap):
    """Textbook per-point version of :func:`onto_clock` (the test's independent reference)."""
    out = []
    for t in tr:
        hits = np.flatnonzero(ts == t)
        if len(hits):
            out.append(vs[hits[0]])
            continue
        before = np.flatnonzero(ts < t)
        after = np.flatnonzero(ts > t)
        if len(before) and len(after):
            i, j = before[-1], after[0]
            out.append(vs[i] + (t - ts[i]) / (ts[j] - ts[i]) * (vs[j] - vs[i])
                       if ts[j] - ts[i] <= max_gap else np.nan)
        elif len(after):
            out.append(vs[after[0]] if ts[after[0]] - t <= max_gap else np.nan)
        else:
            out.append(vs[before[-1]] if t - ts[before[-1]] <= max_gap else np.nan)
    return np.array(out)


@given(st.lists(st.integers(0, 2000), min_size=1, max_size=40, unique=True),
       st.lists(st.integers(-100, 2100), min_size=1, max_size=40, unique=True),
       st.integers(1, 300))
def test_onto_clock_matches_the_textbook_version(ts, tr, gap):
    ts = np.array(sorted(ts), dtype=np.int64)
    tr = np.array(sorted(tr), dtype=np.int64)
    vs = np.sin(ts / 100.0)
    got, n_bad = onto_clock(ts, vs, tr, gap)
    want = reference_onto_clock(ts, vs, tr, gap)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)
    assert n_bad == int(np.isnan(want).sum())


@pytest.mark.parametrize("block", [1, 3, 64])
def test_onto_clock_in_blocks_into_a_table_column_is_bit_identical(block, monkeypatch):
    from hydrolog.io import align

    rng = np.random.default_rng(block)
    ts = np.sort(rng.choice(10_000, 300, replace=False)).astype(float)
    tr = np.sort(rng.choice(np.arange(-50, 10_050), 400, replace=False)).astype(float)
    vs = rng.normal(size=len(ts))
    want, n_want = onto_clock(ts, vs, tr, 40.0)
    monkeypatch.setattr(align, "CLOCK_BLOCK", block)
    table = np.zeros((len(tr), 3))
    got, n_got = onto_clock(ts, vs, tr, 40.0, out=table[:, 1])
    assert n_got == n_want and np.shares_memory(got, table)
    assert want.tobytes() == np.ascontiguousarray(table[:, 1]).tobytes()
    assert not table[:, [0, 2]].any()


def test_exact_stamps_copy_bit_for_bit():
    ts = np.arange(10) * 25_000_000 + 1_700_000_000_000_000_000
    vs = np.random.default_rng(1).normal(size=10)
    got, n = onto_clock(ts, vs, ts, 10**8)
    assert n == 0 and np.array_equal(got, vs)


def test_clean_stream_reports_and_fixes():
    issues = []
    s = Stream("pa1", np.array([0.0, 2.0, 1.0, 1.0, 3.0]), np.array([1.0, 2.0, 3.0, 4.0, 1e12]),
               lo=0.0, hi=1e8)
    c = clean_stream(s, issues)
    np.testing.assert_array_equal(c.t, [0.0, 1.0, 2.0, 3.0])
    np.testing.assert_array_equal(c.v[:3], [1.0, 3.0, 2.0])
    assert np.isnan(c.v[3])
    text = " | ".join(issues)
    assert "1 out-of-order" in text and "1 repeated" in text and "outside [0, 1e+08]" in text


def test_assemble_reports_gaps_and_unbridged_rows():
    t = np.r_[np.arange(10), np.arange(15, 20)] * 0.025
    p_t = np.r_[np.arange(0, 4), np.arange(12, 20)] * 0.025
    issues = []
    frame, t0 = assemble({"q1": Stream("q1", t, np.ones_like(t)),
                          "pa1": Stream("pa1", p_t, np.arange(len(p_t), dtype=float))},
                         "q1", 0.05, ns=False, issues=issues, rebase=False)
    text = " | ".join(issues)
    assert "clock q1: 1 gap(s)" in text and "longest 0.15 s" in text
    assert int(np.isnan(frame["pa1"]).sum()) == 6     # rows 4..9 sit in the pressure gap
    assert "pa1: 6 row(s) further than 0.05 s" in text
    np.testing.assert_array_equal(frame["t"], t)


def test_reference_without_samples():
    from hydrolog.errors import LogReadError

    with pytest.raises(LogReadError, match="holds no samples"):
        assemble({"q1": Stream("q1", np.array([]), np.array([]))}, "q1", 0.1, ns=False, issues=[])
